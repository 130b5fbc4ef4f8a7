"""Progress of a run: a tqdm bar on a terminal, plain lines in a log.

A tqdm bar written to a file or pipe is one endless line of carriage returns (50 kB for a
3-minute run). When stderr is not a terminal, `make_progress` returns `LineProgress`
instead: one line every `every` seconds (default 30) and one at the end, each with the
step count, simulated time, elapsed time, ETA and particle-steps per second.
"""
from __future__ import annotations

import sys
import time


class LineProgress:
    """The part of tqdm's interface the run loop uses (update, set_postfix_str, close)."""

    def __init__(self, total: int, every: float = 30.0, stream=None, prefix: str = "ricedem"):
        self.total = int(total)
        self.n = 0
        self.every = float(every)
        self.stream = stream if stream is not None else sys.stderr
        self.prefix = prefix
        self.t0 = time.perf_counter()
        self._last = self.t0
        self._postfix = ""
        self._closed = False

    def update(self, n: int) -> None:
        self.n += int(n)
        now = time.perf_counter()
        if now - self._last >= self.every:
            self._last = now
            self._line(now)

    def set_postfix_str(self, s: str) -> None:
        self._postfix = s

    def _line(self, now: float) -> None:
        el = now - self.t0
        pct = 100.0 * self.n / self.total if self.total else 100.0
        eta = el / self.n * (self.total - self.n) if self.n else float("nan")
        print(f"{self.prefix}: {pct:5.1f} % {self.n}/{self.total} steps, {el:.0f} s elapsed, "
              f"ETA {eta:.0f} s, {self._postfix}".rstrip(", "), file=self.stream, flush=True)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._line(time.perf_counter())


def make_progress(total: int, stream=None):
    """A tqdm bar if `stream` (default stderr) is a terminal, else `LineProgress`."""
    stream = stream if stream is not None else sys.stderr
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        from tqdm import tqdm
        return tqdm(total=total, unit="step", dynamic_ncols=True, mininterval=0.5, file=stream,
                    bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}] {postfix}")
    return LineProgress(total, stream=stream)
