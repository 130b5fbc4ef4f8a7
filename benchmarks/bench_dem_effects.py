"""Cost of each force term: the same scene run with more and fewer `effects`, and the cost of
the first (compiling) call against a cached one.

Scene: a bed of N rice spheres (default 8000) on a floor inside a cylinder, settled for a few
hundred steps and then timed. Each row adds one term to the previous row, so the difference in
time per step is that term's cost. The compile column runs a fresh Python process per effect set
twice with a private empty NUMBA_CACHE_DIR: first "cold" (compiles: what a first run costs),
then "warm" (loads the on-disk cache).

    python benchmarks/bench_dem_effects.py [--n 8000] [--steps 400] [--compile] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ricemill.progress import say, track

SETS = [
    ("hertz", ["hertz", "gravity"]),
    ("+ tangential (hertz_mindlin)", ["hertz_mindlin", "gravity"]),
    ("+ coulomb_friction", ["hertz_mindlin", "coulomb_friction", "gravity"]),
    ("+ rolling_friction (EDEM A)", ["hertz_mindlin", "coulomb_friction", "rolling_friction", "gravity"]),
    ("+ wear bookkeeping", ["hertz_mindlin", "coulomb_friction", "rolling_friction", "gravity", "wear"]),
]


def bed_scene(n, effects):
    from ricedem.scene import scene_from_dict
    r = 1.1e-3
    a = 2.35e-3
    R = 0.03
    pts = []
    k = 0
    while len(pts) < n:
        for i in range(-14, 15):
            for j in range(-14, 15):
                x, y = i * a + (k % 2) * a / 2, j * a + (k % 2) * a / 2
                if x * x + y * y < (R - r - 1e-4) ** 2:
                    pts.append([x, y, r + 1e-4 + k * a * 0.9])
        k += 1
    pts = np.array(pts[:n])
    rng = np.random.default_rng(2)
    vel = rng.normal(0, 0.05, pts.shape)
    mats = [{"name": "rice", "density": 1550.0, "shear_modulus": 1.0e6, "poisson": 0.25},
            {"name": "steel", "density": 7800.0, "shear_modulus": 7e8, "poisson": 0.3}]
    inter = [{"pair": ["rice", "rice"], "restitution": 0.68, "static_friction": 0.15, "rolling_friction": 0.01},
             {"pair": ["rice", "steel"], "restitution": 0.68, "static_friction": 0.1, "rolling_friction": 0.01}]
    walls = [{"type": "plane", "name": "floor", "material": "steel", "point": [0, 0, 0], "normal": [0, 0, 1]},
             {"type": "cylinder", "name": "drum", "material": "steel", "radius": R, "side": "inside",
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 300}}]
    raw = {"simulation": {"dt": 1.5e-5, "effects": effects, "gravity": [0, 0, -9.81]},
           "materials": mats, "interactions": inter, "walls": walls,
           "particles": [{"material": "rice", "radius": r, "position": p.tolist(), "velocity": v.tolist()}
                         for p, v in zip(pts, vel)]}
    return scene_from_dict(raw, name="effects-bed")


def time_effects(n, steps, threads, settle=1500, reps=3):
    """Per effect set: (a) whole steps from the same settled state, (b) the force kernels alone
    on one frozen configuration (same contacts for every set: the clean cost of each term)."""
    from ricedem import Simulation
    rows = []
    state = None
    for label, eff in track(SETS, desc="effect sets", unit="sets"):
        sim = Simulation(bed_scene(n, eff), threads=threads)
        if state is None:
            sim.step(settle)
            state = sim.snapshot()
        sim.restore(state)
        sim.step(2)                         # compile / warm, lists built
        frozen = sim.snapshot()
        best_f = best_s = float("inf")
        for _ in range(reps):
            sim.restore(frozen)
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.compute_forces()
            best_f = min(best_f, (time.perf_counter() - t0) / steps)
            sim.restore(frozen)
            t0 = time.perf_counter()
            sim.step(steps)
            best_s = min(best_s, (time.perf_counter() - t0) / steps)
        dt = best_s
        rows.append({"effects": label, "list": eff, "us_per_step": dt * 1e6,
                     "force_kernels_us": best_f * 1e6,
                     "ns_per_particle_step": dt / n * 1e9, "contacts": sim.n_contacts()})
    base = None
    for r in rows:
        r["delta_us_per_step"] = None if base is None else r["force_kernels_us"] - base
        base = r["force_kernels_us"]
    return rows


_PROBE = """
import time, sys
t0 = time.perf_counter()
sys.path.insert(0, {bench!r})
from bench_dem_effects import bed_scene
from ricedem import Simulation
sim = Simulation(bed_scene(200, {eff!r}), threads=1)
t1 = time.perf_counter()
sim.step(2)
print(time.perf_counter() - t1)
"""


def compile_cost(effects):
    """Seconds of the first two steps in a fresh process: cold (cache emptied) then warm."""
    import os
    import tempfile
    out = []
    with tempfile.TemporaryDirectory() as cache:       # a private, empty numba cache
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", _PROBE.format(bench=str(Path(__file__).parent), eff=effects)],
                               capture_output=True, text=True, check=True, env=env)
            out.append(float(r.stdout.strip().splitlines()[-1]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=8000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--compile", action="store_true", help="also measure cold/warm compile cost (slow)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = time_effects(a.n, a.steps, a.threads)
    print(f"N = {a.n} spheres, {a.steps} timed steps, {a.threads} thread(s)")
    print("(best of 3; 'forces' = the two contact kernels alone on one frozen configuration, "
          "'+term' = its increase over the row above)")
    print(f"{'effects':32s} {'step us':>8s} {'forces us':>10s} {'+term us':>9s} {'ns/particle-step':>17s} {'contacts':>8s}")
    for r in rows:
        d = "-" if r["delta_us_per_step"] is None else f"{r['delta_us_per_step']:+.0f}"
        print(f"{r['effects']:32s} {r['us_per_step']:8.0f} {r['force_kernels_us']:10.0f} {d:>9s} "
              f"{r['ns_per_particle_step']:17.1f} {r['contacts']:8d}")
    comp = []
    if a.compile:
        for label, eff in track((SETS[0], SETS[-1]), desc="compile cost", unit="sets"):
            cold, warm = compile_cost(eff)
            comp.append({"effects": label, "first_call_cold_s": cold, "first_call_cached_s": warm})
            say(f"compile {label:28s} cold {cold:6.1f} s   cached {warm:5.2f} s")
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "compile": comp}, indent=2))


if __name__ == "__main__":
    main()
