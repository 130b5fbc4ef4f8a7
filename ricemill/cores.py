"""Sharing the machine's cores between simultaneous runs.

Numba's threads wait for each other at every parallel region (a DEM step starts a dozen). When
two processes each run two threads on two cores, a thread that the scheduler has parked makes
the other one wait for a whole time slice at every region: a run measured 18 times slower
beside a two-job sweep than alone (docs/performance.md, "Simultaneous runs"). So every run
that did not get an explicit thread count registers itself in a folder shared by all
processes of the user (one marker file per process, named by its pid) and, every half second
of wall time, sets its threads to cores // (runs registered and alive), at least 1. Two runs
then take one core each, and the one that is left takes both when the other ends. The kernels
give bitwise the same results for any thread count, so a change mid-run changes no number.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

ENV = "RICEMILL_CORE_SHARE"          # folder of the markers (default: a per-user temp folder)


def share_dir() -> Path:
    d = os.environ.get(ENV)
    if d:
        return Path(d)
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"ricemill-{uid}-running"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class CoreShare:
    """Registration of one run; `threads()` is its fair share of `cores` right now."""

    def __init__(self, cores: int | None = None, folder: Path | None = None, every_s: float = 0.5):
        self.cores = int(cores or os.cpu_count() or 1)
        self.dir = Path(folder) if folder else share_dir()
        self.every_s = float(every_s)
        self.marker: Path | None = None
        self._last = -1e300
        self._share = self.cores

    def __enter__(self):
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            self.marker = self.dir / f"{os.getpid()}.run"
            self.marker.write_text("")
        except OSError:                # no shared folder: run as if alone
            self.marker = None
        return self

    def __exit__(self, *exc):
        if self.marker is not None:
            try:
                self.marker.unlink()
            except OSError:
                pass
        return False

    def running(self) -> int:
        """Runs registered and alive (this one included); stale markers are removed."""
        n = 0
        try:
            for f in self.dir.glob("*.run"):
                try:
                    pid = int(f.stem)
                except ValueError:
                    continue
                if _alive(pid):
                    n += 1
                else:
                    try:
                        f.unlink()
                    except OSError:
                        pass
        except OSError:
            return 1
        return max(1, n)

    def threads(self) -> int:
        """cores // running runs (at least 1), re-read at most every `every_s` seconds."""
        now = time.monotonic()
        if now - self._last >= self.every_s:
            self._last = now
            self._share = max(1, self.cores // self.running()) if self.marker is not None else self.cores
        return self._share
