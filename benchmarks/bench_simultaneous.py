"""Two simulations at once on one machine: each one's wall time against the same run alone.

Runs `ricedem simulate --fidelity smoke` (400 grains; or --fidelity NAME --duration S) alone,
then two copies at the same time, with the cores shared between runs (ricemill.cores, the
default) and without (each run in its own share folder, so each takes every core). Prints
each run's wall time divided by the solo wall time of the same run.

    python benchmarks/bench_simultaneous.py [--fidelity smoke] [--duration S] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402


def _cmd(out, fidelity, duration):
    c = [sys.executable, "-c", "from ricedem.cli import main; main()", "simulate", "--fidelity", fidelity,
         "--out", str(out), "--no-progress"]
    if duration is not None:
        c += ["--duration", repr(duration)]
    return c


def run_together(n, fidelity, duration, shared, tmp):
    procs = []
    t0 = time.perf_counter()
    for k in range(n):
        env = dict(os.environ)
        env["RICEMILL_CORE_SHARE"] = str(Path(tmp) / ("shared" if shared else f"alone{k}"))
        procs.append(subprocess.Popen(_cmd(Path(tmp) / f"run{k}-{time.time_ns()}", fidelity, duration),
                                      env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    walls = [None] * n
    while any(w is None for w in walls):
        for k, p in enumerate(procs):
            if walls[k] is None and p.poll() is not None:
                if p.returncode != 0:
                    raise RuntimeError(f"run {k} failed (exit {p.returncode})")
                walls[k] = time.perf_counter() - t0
        time.sleep(0.05)
    return walls


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="smoke")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run_together(1, a.fidelity, a.duration, True, tmp)            # compile once, untimed
        solo = run_together(1, a.fidelity, a.duration, True, tmp)[0]
        rows.append({"case": "alone", "walls_s": [solo], "vs_solo": [1.0]})
        for shared in (True, False):
            w = run_together(2, a.fidelity, a.duration, shared, tmp)
            rows.append({"case": "two at once, " + ("cores shared" if shared else "each on every core"),
                         "walls_s": w, "vs_solo": [x / solo for x in w]})
    print(f"CPU: {cpu_name()}, {os.cpu_count()} cores; ricedem simulate --fidelity {a.fidelity}"
          + (f" --duration {a.duration:g}" if a.duration else ""))
    print(f"{'case':34} {'wall s':>16} {'x solo':>12}")
    for r in rows:
        print(f"{r['case']:34} {' / '.join(f'{x:.1f}' for x in r['walls_s']):>16} "
              f"{' / '.join(f'{x:.2f}' for x in r['vs_solo']):>12}")
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
