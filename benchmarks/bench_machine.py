"""This machine's ceilings for the engine's step: how a compute-bound and a memory-bound loop
scale from one thread to more, in the thread pool the engine uses.

    python benchmarks/bench_machine.py [--threads 1 2] [--repeat 2] [--json out.json]

compute: 64 independent chains of multiply-adds and square roots, no memory traffic (how much
the cores themselves give; 2.0 on two cores means two real cores, not two hyperthreads of one).
stream: b = 1.5 a + b over two 64 MB arrays, 20 passes (the memory bandwidth; bytes counted as
two reads and one write per element). Each thread count runs --repeat times, alternating.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import numba
    import numpy as np
    from numba import njit, prange

    import ricedem.engine.kernels  # noqa: F401  (the engine's choice of thread pool)

    @njit(parallel=True)
    def compute(n, out):
        for c in prange(out.shape[0]):
            x = 1.0 + c
            for _ in range(n):
                x = np.sqrt(x * 1.0000001 * x + 1.0)
            out[c] = x

    @njit(parallel=True)
    def stream(x, y, reps):
        for _ in range(reps):
            for i in prange(x.shape[0]):
                y[i] = x[i] * 1.5 + y[i]

    out = np.zeros(64)
    x = np.ones(8_000_000)
    y = np.zeros_like(x)
    rows = []
    for _ in range(a.repeat):
        for t in a.threads:
            numba.set_num_threads(t)
            compute(10, out)
            stream(x, y, 1)
            t0 = time.perf_counter()
            compute(2_000_000, out)
            tc = time.perf_counter() - t0
            t0 = time.perf_counter()
            stream(x, y, 20)
            ts = time.perf_counter() - t0
            rows.append({"threads": t, "compute_s": tc, "stream_s": ts, "stream_GB_s": 20 * 3 * 8 * x.size / ts / 1e9})
    print(f"CPU {cpu_name()}")
    print(f"{'threads':>8}{'compute s':>12}{'stream s':>12}{'stream GB/s':>14}")
    for r in rows:
        print(f"{r['threads']:>8}{r['compute_s']:>12.3f}{r['stream_s']:>12.3f}{r['stream_GB_s']:>14.1f}")
    base = [r for r in rows if r["threads"] == a.threads[0]]
    for t in a.threads[1:]:
        mine = [r for r in rows if r["threads"] == t]
        print(f"{t} threads / {a.threads[0]}: compute " + ", ".join(
            f"{b['compute_s'] / m['compute_s']:.2f}" for b, m in zip(base, mine)) + "; stream " + ", ".join(
            f"{b['stream_s'] / m['stream_s']:.2f}" for b, m in zip(base, mine)))
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
