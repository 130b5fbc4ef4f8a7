"""Progress on stderr: a tqdm bar on a terminal, plain lines in a log.

A tqdm bar written to a file or pipe is one endless line of carriage returns.
When the stream is not a terminal these helpers print one plain line every
``every`` seconds and one at the end instead (the pattern of a single
``ricedem`` run, ``ricedem/engine/progress.py``):

* :func:`make_progress` / :func:`track`: a loop of ``total`` items
  (the benchmarks' long loops);
* :class:`JobsProgress`: a batch of independent jobs run a few at a time
  (``ricedem sweep``): jobs done, running and left, and the ETA.
"""
from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager


def is_terminal(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


def duration(s: float) -> str:
    """``45 s``, ``12 min 05 s``, ``2 h 03 min``; ``?`` when unknown."""
    if s != s or s in (float("inf"), float("-inf")):
        return "?"
    s = max(0, int(round(s)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class LineProgress:
    """tqdm's ``update``/``set_postfix_str``/``write``/``close`` as plain lines, at most one per ``every`` s."""

    def __init__(self, total: int | None, *, desc: str = "", unit: str = "it", every: float = 10.0, stream=None,
                 clock: Callable[[], float] = time.monotonic):
        self.total = None if total is None else int(total)
        self.n = 0
        self.desc, self.unit, self.every = desc, unit, float(every)
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.t0 = self._last = clock()
        self._postfix = ""
        self._closed = False

    def update(self, n: int = 1) -> None:
        self.n += int(n)
        now = self.clock()
        if now - self._last >= self.every:
            self._last = now
            self._line(now)

    def set_postfix_str(self, s: str, refresh: bool = False) -> None:
        self._postfix = s

    def write(self, msg: str) -> None:
        print(msg, file=self.stream, flush=True)

    def exclude(self, seconds: float) -> None:
        """Leave `seconds` just spent out of the elapsed time and the ETA; the next line comes
        `every` seconds of the rest after the last one."""
        self.t0 += seconds
        self._last += seconds

    def _line(self, now: float) -> None:
        el = now - self.t0
        if self.total:
            eta = el / self.n * (self.total - self.n) if self.n else float("nan")
            head = (f"{100.0 * self.n / self.total:5.1f} % {self.n}/{self.total} {self.unit}, "
                    f"{duration(el)} elapsed, ETA {duration(eta)}")
        else:
            head = f"{self.n} {self.unit}, {duration(el)} elapsed"
        tail = f", {self._postfix}" if self._postfix else ""
        self.write(f"{self.desc + ': ' if self.desc else ''}{head}{tail}")

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._line(self.clock())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def exclude_time(bar, seconds: float) -> None:
    """Leave `seconds` just spent (a pause: compiling, waiting) out of the bar's elapsed time,
    rate and ETA, on a tqdm bar as on a :class:`LineProgress`."""
    if isinstance(bar, LineProgress):
        bar.exclude(seconds)
    elif hasattr(bar, "start_t") and hasattr(bar, "last_print_t"):   # tqdm's clock and last refresh
        bar.start_t += seconds
        bar.last_print_t += seconds


def say_on(bar, msg: str) -> None:
    """One line on the bar's own stream, the bar kept intact (tqdm's `write` goes to stdout
    unless it is told the bar's file)."""
    if isinstance(bar, LineProgress):
        bar.write(msg)
    else:
        bar.write(msg, file=getattr(bar, "fp", None))


def make_progress(total: int | None, *, desc: str = "", unit: str = "it", every: float = 10.0, stream=None):
    """A tqdm bar if ``stream`` (default stderr) is a terminal, else a :class:`LineProgress`."""
    stream = stream if stream is not None else sys.stderr
    if is_terminal(stream):
        from tqdm import tqdm
        return tqdm(total=total, desc=desc or None, unit=unit, dynamic_ncols=True, mininterval=0.5, file=stream)
    return LineProgress(total, desc=desc, unit=unit, every=every, stream=stream)


def track(items: Iterable, *, total: int | None = None, desc: str = "", unit: str = "it", every: float = 10.0,
          stream=None) -> Iterator:
    """``for x in track(items, desc=...)``: the items, with a bar or plain lines on stderr.

    Messages printed while the loop runs should go through :func:`say` so
    that they do not break the bar.
    """
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = None
    bar = make_progress(total, desc=desc, unit=unit, every=every, stream=stream)
    _ACTIVE.append(bar)
    try:
        for x in items:
            yield x
            bar.update(1)
    finally:
        _ACTIVE.remove(bar)
        bar.close()


_ACTIVE: list = []


def say(*args, file=None, **kw) -> None:
    """``print`` that keeps a running :func:`track` bar intact (drawn again below the message)."""
    bar = _ACTIVE[-1] if _ACTIVE else None
    if bar is not None and not isinstance(bar, LineProgress):
        with bar.external_write_mode(file=file):
            print(*args, file=file, **kw)
    else:
        print(*args, file=file, **kw)


_BAR = "{desc}: {percentage:3.0f}%|{bar}| "


class JobsProgress:
    """Progress of ``total`` independent jobs, ``workers`` at a time: done, running, left, ETA.

    The caller reports each job as it ends (:meth:`finished`) and jobs whose
    result already existed (:meth:`reused`, not counted in the ETA).
    ``fraction(i)``, if given, tells how far job ``i`` has come: ``None`` when
    it has not started (or cannot be seen), else 0..1; it makes the count of
    running jobs exact and the ETA move before the first job ends.  Without
    it, ``min(workers, unfinished)`` jobs count as running.

    The ETA is the elapsed time scaled by the work left over the work done
    (finished jobs plus the running jobs' fractions), so it assumes the jobs
    left cost what the jobs so far cost.

    On a terminal a tqdm bar is redrawn every second; otherwise a line is
    printed when a job ends, every ``every`` seconds and at the end.
    :meth:`start` runs those refreshes on a background thread; a caller (or a
    test, with a fake ``clock``) may call :meth:`tick` itself instead.
    """

    def __init__(self, total: int, *, workers: int = 1, desc: str = "jobs", unit: str = "runs",
                 every: float = 30.0, stream=None, fraction: Callable[[int], float | None] | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.total = int(total)
        self.workers = max(1, int(workers))
        self.desc, self.unit, self.every = desc, unit, float(every)
        self.stream = stream if stream is not None else sys.stderr
        self.fraction = fraction
        self.clock = clock
        self.t0 = clock()
        self._last_line = self.t0
        self._done: dict[int, str] = {}     # index -> "ok" | "failed" | "reused"
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._bar = None
        if is_terminal(self.stream):
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, desc=desc, file=self.stream, dynamic_ncols=True, bar_format=_BAR)

    # -- what the caller reports
    def reused(self, indices: Iterable[int]) -> None:
        with self._lock:
            for i in indices:
                self._done.setdefault(int(i), "reused")

    def finished(self, i: int, ok: bool = True) -> None:
        with self._lock:
            if int(i) in self._done:
                return
            self._done[int(i)] = "ok" if ok else "failed"
            self._show(self.clock(), line=True)

    # -- the state
    def counts(self, now: float | None = None) -> dict:
        """``done`` (of which ``reused``, ``failed``), ``running``, ``left``, ``elapsed_s``, ``eta_s``."""
        now = self.clock() if now is None else now
        with self._lock:
            done = len(self._done)
            reused = sum(1 for v in self._done.values() if v == "reused")
            failed = sum(1 for v in self._done.values() if v == "failed")
            unfinished = [i for i in range(self.total) if i not in self._done]
        fr = {}
        if self.fraction is not None:
            for i in unfinished:
                try:
                    f = self.fraction(i)
                except Exception:  # noqa: BLE001 - progress must never stop the work
                    f = None
                if f is not None:
                    fr[i] = min(max(float(f), 0.0), 0.999)
        running = min(len(fr), len(unfinished)) if fr else min(self.workers, len(unfinished))
        el = now - self.t0
        work = (done - reused) + sum(fr.values())
        todo = self.total - reused
        eta = el * (todo - work) / work if work > 0 else float("nan")
        return {"done": done, "reused": reused, "failed": failed, "running": running,
                "left": len(unfinished) - running, "elapsed_s": el, "eta_s": 0.0 if not unfinished else eta,
                "progress": done + sum(fr.values())}

    def text(self, now: float | None = None, final: bool = False) -> str:
        c = self.counts(now)
        extra = ", ".join(s for s in (f"{c['reused']} reused" if c["reused"] else "",
                                      f"{c['failed']} failed" if c["failed"] else "") if s)
        extra = f" ({extra})" if extra else ""
        if final:
            return f"{c['done']}/{self.total} {self.unit} done{extra} in {duration(c['elapsed_s'])}"
        return (f"{c['done']}/{self.total} {self.unit} done{extra}, {c['running']} running, {c['left']} left, "
                f"{duration(c['elapsed_s'])} elapsed, ETA {duration(c['eta_s'])}")

    # -- output
    def _show(self, now: float, line: bool = False) -> None:
        with self._lock:
            if self._closed:
                return
            if self._bar is not None:
                self._redraw(now, self.text(now))
            elif line or now - self._last_line >= self.every:
                self._last_line = now
                print(f"{self.desc}: {self.text(now)}", file=self.stream, flush=True)

    def _redraw(self, now: float, text: str) -> None:
        # the counts after the bar (tqdm's own postfix would start with ", ")
        self._bar.bar_format = _BAR + text.replace("{", "{{").replace("}", "}}")
        self._bar.n = self.counts(now)["progress"]
        self._bar.refresh()

    def tick(self) -> None:
        """Redraw the bar, or print a line if ``every`` seconds have passed since the last."""
        self._show(self.clock())

    def start(self, background: bool = True) -> "JobsProgress":
        """A first line, then :meth:`tick` on a background thread (every second on a terminal)."""
        self._show(self.clock(), line=True)
        if not background:
            return self
        period = 1.0 if self._bar is not None else min(self.every, 5.0)

        def loop():
            while not self._stop.wait(period):
                self.tick()

        self._thread = threading.Thread(target=loop, name="ricemill-progress", daemon=True)
        self._thread.start()
        return self

    @contextmanager
    def external_write(self):
        """Print messages inside this block without breaking the bar."""
        if self._bar is not None:
            with self._lock, self._bar.external_write_mode(file=self.stream):
                yield
        else:
            yield

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self._lock:
            if self._closed:
                return
            now = self.clock()
            if self._bar is not None:
                self._redraw(now, self.text(now, final=True))
                self._bar.close()
            else:
                print(f"{self.desc}: {self.text(now, final=True)}", file=self.stream, flush=True)
            self._closed = True

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
