"""The mill against the drum, per sphere, in one process: what a mill step costs and why.

Runs the `warm-fast` mill (6000 five-sphere grains from the shipped steady state at 1400 rpm,
dt = 3e-5 s, with the mill observer as `ricedem simulate` attaches it) and the 30 000-sphere
LIGGGHTS drum of bench_dem_throughput.py, on the same threads, one after the other, and prints
sphere-steps/s of both and their ratio; per mill variant also the steps per neighbour-list
rebuild and the share of the wall time spent in contact sampling (the observer's on_sample).
Variants: --skin (m, the scene's simulation.skin) and --sample-every (steps between samples).

    python benchmarks/bench_mill_speed.py --threads 2 [--skin 0.8e-3 1.2e-3] [--sample-every 10 40]
        [--steps 2000] [--repeat N] [--no-drum] [--json out.json]

--repeat N runs the whole sequence (mill variants, then the drum) N times in the process and
prints each repeat's mill / drum ratio and their median: the machine's speed drifts from
minute to minute, and a ratio of neighbouring runs is what can be quoted.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402


def mill_variant(threads, steps, spinup, skin=None, sample_every=None, workdir="."):
    """Sphere-steps/s of the warm-fast mill with its observer; steps per rebuild; sampling share."""
    from ricedem import Simulation
    from ricedem.plugins import load_callable
    from ricedem.scene import load_scene
    over = {}
    if skin is not None:
        over["simulation.skin"] = repr(float(skin))
    if sample_every is not None:
        over["observers.0.sample_every"] = str(int(sample_every))
    sc = load_scene("vertical-mill", fidelity="warm-fast", overrides=over)
    sim = Simulation(sc, threads=threads)
    o = sc.data["observers"][0]
    ob = load_callable(o["factory"], "observer")(sim, sc, o["params"], Path(workdir))
    spent = [0.0]

    class Timed:                       # the observer's sampling, timed; its end-of-run work left out
        def on_sample(self, s, c):
            t0 = time.perf_counter()
            ob.on_sample(s, c)
            spent[0] += time.perf_counter() - t0
    every = int(o["sample_every"])
    sim.run(spinup * sim.dt, observers=[Timed()], sample_every=every)      # compile, lists, caches
    r0, w0, spent[0] = sim.n_rebuilds, sim.wall_clock, 0.0
    sim.run(steps * sim.dt, observers=[Timed()], sample_every=every)
    wall = sim.wall_clock - w0
    return {"scene": "mill warm-fast", "threads": threads, "steps": steps, "wall_s": wall,
            "skin_m": sim.skin, "sample_every": every, "n_spheres": sim.n_spheres_active,
            "sphere_steps_per_s": sim.n_spheres_active * steps / wall,
            "steps_per_rebuild": steps / max(1, sim.n_rebuilds - r0),
            "sampling_share": spent[0] / wall}


def drum(threads, steps, spinup, settle, workdir):
    from bench_dem_throughput import bench_spheres
    r = bench_spheres(30000, [threads], steps, spinup, settle, Path(workdir))[0]
    return {"scene": "drum 30000 spheres", "threads": threads, "steps": steps, "wall_s": r["wall_s"],
            "sphere_steps_per_s": r["particle_steps_per_s"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2000, help="timed mill steps per variant")
    ap.add_argument("--spinup", type=int, default=300)
    ap.add_argument("--skin", type=float, nargs="*", default=[None], help="simulation.skin values (m)")
    ap.add_argument("--sample-every", type=int, nargs="*", default=[None])
    ap.add_argument("--drum-steps", type=int, default=1000)
    ap.add_argument("--drum-settle", type=int, default=4000)
    ap.add_argument("--no-drum", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="times to run the whole sequence")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(a.repeat):
            for skin in a.skin:
                for se in a.sample_every:
                    rows.append(mill_variant(a.threads, a.steps, a.spinup, skin, se, tmp) | {"repeat": rep})
                    print(json.dumps(rows[-1]), file=sys.stderr)
            if not a.no_drum:
                rows.append(drum(a.threads, a.drum_steps, 1000, a.drum_settle, tmp) | {"repeat": rep})
    drums = {r["repeat"]: r for r in rows if r["scene"].startswith("drum")}
    print(f"CPU: {cpu_name()}, {a.threads} thread(s)")
    print(f"{'scene':22} {'repeat':>6} {'skin mm':>8} {'sample':>6} {'sphere-steps/s':>15} "
          f"{'steps/rebuild':>13} {'sampling':>8} {'vs drum':>7}")
    ratios = []
    for r in rows:
        d = drums.get(r["repeat"])
        skin = f"{r['skin_m'] * 1e3:.2f}" if "skin_m" in r else ""
        se = str(r.get("sample_every", ""))
        spr = f"{r['steps_per_rebuild']:.1f}" if "steps_per_rebuild" in r else ""
        sh = f"{100 * r['sampling_share']:.1f} %" if "sampling_share" in r else ""
        vs = f"{r['sphere_steps_per_s'] / d['sphere_steps_per_s']:.2f}" if d else ""
        if d and r is not d:
            r["vs_drum"] = r["sphere_steps_per_s"] / d["sphere_steps_per_s"]
            ratios.append(r["vs_drum"])
        print(f"{r['scene']:22} {r['repeat']:>6} {skin:>8} {se:>6} {r['sphere_steps_per_s']:15.3g} "
              f"{spr:>13} {sh:>8} {vs:>7}")
    if len(ratios) > 1:
        print("mill / drum: " + ", ".join(f"{x:.2f}" for x in ratios) +
              f"; median {statistics.median(ratios):.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
