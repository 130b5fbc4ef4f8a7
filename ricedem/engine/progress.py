"""Progress of a run: a tqdm bar on a terminal, plain lines in a log (ricemill.progress).

A tqdm bar written to a file or pipe is one endless line of carriage returns (50 kB for a
3-minute run). When stderr is not a terminal, `make_progress` gives a `LineProgress`
instead: one line every 30 s and one at the end, each with the step count, elapsed time, ETA
and what the run loop puts after them (simulated time, particle-steps per second). The
`N/M steps` of those lines is what `ricedem sweep` reads for its ETA.
"""
from __future__ import annotations

from ricemill.progress import LineProgress, exclude_time, say_on
from ricemill.progress import make_progress as _shared_progress

__all__ = ["LineProgress", "exclude_time", "make_progress", "say_on"]


def make_progress(total: int, stream=None):
    """A tqdm bar if `stream` (default stderr) is a terminal, else a `LineProgress`."""
    return _shared_progress(total, desc="ricedem", unit="steps", every=30.0, stream=stream)
