"""What the mill's first step costs in compilation, kernel by kernel, with an empty and a filled
Numba cache.

    python benchmarks/bench_mill_compile.py [--fidelity warm-fast] [--threads 2] [--steps 20]
        [--json out.json]

Runs three child processes: on a fresh NUMBA_CACHE_DIR one compiles every kernel of the
scene's first --steps steps and of one contact sample, with the force kernels compiled beside it
by the engine's helper process (ricedem/engine/warmup.py; "empty, helper"); on another fresh
cache one does the same with the helper off (RICEDEM_PARALLEL_COMPILE=0; "empty, none"); then
one loads the first cache ("filled"). Each prints the time to import ricedem, to build the
`vertical-mill` Simulation, to run its first step and the other steps with the sample, and per
kernel the time Numba spent in it (its "numba:compile" events, which cover loading from the
cache as well; a kernel's time includes the functions inlined into it, and the first kernel
compiled also pays Numba's one-time start-up).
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


def child(fidelity: str, threads: int, steps: int) -> dict:
    t0 = time.perf_counter()
    from numba.core import event

    from ricedem import Simulation
    from ricedem.scene import load_scene
    t_import = time.perf_counter() - t0

    class Listener(event.Listener):
        def __init__(self):
            self.spent, self.start = {}, {}

        def on_start(self, ev):
            self.start[id(ev.data["dispatcher"])] = time.perf_counter()

        def on_end(self, ev):
            d = ev.data["dispatcher"]
            t = time.perf_counter() - self.start.pop(id(d), time.perf_counter())
            name = d.py_func.__module__.rsplit(".", 1)[-1] + "." + d.py_func.__name__
            self.spent[name] = self.spent.get(name, 0.0) + t

    lis = Listener()
    event.register("numba:compile", lis)
    t0 = time.perf_counter()
    sim = Simulation(load_scene("vertical-mill", fidelity=fidelity), threads=threads)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step(1)
    t_step = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step(steps - 1)               # the rebuild test's bounds compile when its quick test fails
    sim.contacts()                    # the contact sample's kernels
    t_rest = time.perf_counter() - t0
    return {"import_s": t_import, "build_s": t_build, "first_step_s": t_step,
            "next_steps_and_a_sample_s": t_rest, "kernels_s": lis.spent}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="warm-fast")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=20, help="steps in all (then one contact sample)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.fidelity, a.threads, a.steps)))
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as c1, tempfile.TemporaryDirectory() as c2:
        for label, cache, helper in (("empty, helper", c1, "1"), ("empty, none", c2, "0"),
                                     ("filled", c1, "1")):
            env = dict(os.environ, NUMBA_CACHE_DIR=cache, RICEDEM_PARALLEL_COMPILE=helper)
            r = subprocess.run([sys.executable, __file__, "--child", "--fidelity", a.fidelity,
                                "--threads", str(a.threads), "--steps", str(a.steps)], env=env,
                               capture_output=True, text=True, check=True)
            rows.append(dict(json.loads(r.stdout.strip().splitlines()[-1]), label=label))
    print(f"vertical-mill {a.fidelity}, first step, {a.threads} thread(s); CPU {cpu_name()}")
    print(f"{'cache, compile helper':<32}" + "".join(f"{r['label']:>15}" for r in rows))
    for k in ("import_s", "build_s", "first_step_s", "next_steps_and_a_sample_s"):
        print(f"{k:<32}" + "".join(f"{r[k]:>15.2f}" for r in rows))
    names = sorted(rows[1]["kernels_s"], key=lambda n: -rows[1]["kernels_s"][n])
    print("per kernel, s")
    for n in names:
        print(f"  {n:<30}" + "".join(f"{r['kernels_s'].get(n, 0.0):>15.2f}" for r in rows))
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
