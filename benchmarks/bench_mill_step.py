"""Where a mill step goes: the `warm-fast` mill's step split into its parts, per thread count.

    python benchmarks/bench_mill_step.py [--threads 1 2] [--steps 1000] [--spinup 300]
        [--chunksize N] [--skin-test touch relative largest] [--json out.json]

Wraps the engine's parts with timers (the kernels through `ricedem.engine.kernels.call`, the
wall placement, the neighbour-list rebuild and the observer's contact sampling) and runs the
shipped 1400 rpm steady state for --steps steps after --spinup untimed ones, each thread count
in its own process (Numba's pool is fixed once it started). Prints ms per step of each part,
its scaling from the first thread count to the others and the share of the step; the
untimed rest (Python of the step loop, insertion test, guards) is the row "other".
--chunksize N sets Numba's parallel chunk size for the whole run (0: Numba's default, equal
static blocks; N > 0: chunks of N iterations handed out as threads come free).
Also printed: the rebuild's own parts in ms per rebuild (timers around the functions of
`ricedem.engine.neighbors`), and what called the rebuilds (the sphere pairs or the walls: under
`--skin-test largest` 2 x the largest displacement beyond the skin or not, under `relative` the
pair bound of `ricedem.engine.skin` beyond it or not, under `touch` a wall element that touched
or else the pairs: one that touched, the search budget or the cube bound), with the mean
displacements at the rebuild and the sphere speeds at the end. The row "rebuild_test" is the
rule's own time (`lists.need_rebuild`). `--skin-test relative touch` runs both rules (the
relative bound and the engine's default, docs/engine_api.md) at each thread count.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402

import numpy as np  # noqa: E402

NB_PARTS = ("scan_pairs", "wall_candidates", "scatter_plan", "row_work", "transpose", "transfer_pairs",
            "transfer_walls", "bin_triangles", "merge_bins", "cell_sort", "gather_sorted", "compact_rows",
            "compact_rows2", "chunk_bounds")
RULE_PARTS = ("cube_map", "cube_members", "bounds", "cube_pass", "pair_pass", "mesh_frames")
PARTS = ("first_half", "walls", "rebuild_test", "rebuild", "pair_forces", "sphere_forces", "second_half",
         "sampling")


def timed_into(spent: dict, name: str, fn, on: list):
    """`fn` with its time added to spent[name] while on[0] is set."""
    def wrapper(*args, **kw):
        if not on[0]:
            return fn(*args, **kw)
        t0 = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            spent[name] += time.perf_counter() - t0
    return wrapper


def profile(threads: int, steps: int, spinup: int, chunksize: int = 0, skin_test: str = "relative") -> dict:
    import numba

    from ricedem import Simulation
    from ricedem.engine import kernels as K
    from ricedem.engine import lists
    from ricedem.engine import neighbors as NB
    from ricedem.engine.walls import wall_disp
    from ricedem.engine import simulation as engine_sim
    from ricedem.plugins import load_callable
    from ricedem.scene import load_scene

    spent = dict.fromkeys(PARTS, 0.0)
    on = [False]

    def timed(name, fn):
        return timed_into(spent, name, fn, on)

    call = K.call

    def timed_call(kernel, nflags, *args):
        name = kernel.py_func.__name__
        if not on[0] or name not in spent:
            return call(kernel, nflags, *args)
        t0 = time.perf_counter()
        try:
            return call(kernel, nflags, *args)
        finally:
            spent[name] += time.perf_counter() - t0

    K.call = timed_call
    nb_spent = dict.fromkeys(NB_PARTS, 0.0)
    for name in NB_PARTS:
        setattr(NB, name, timed_into(nb_spent, name, getattr(NB, name), on))
    from ricedem.engine import skin as SK
    from ricedem.engine import touch as TC
    rule_spent = dict.fromkeys(RULE_PARTS, 0.0)
    for mod, name in ((TC, "cube_pass"), (TC, "pair_pass"), (TC, "cube_members"), (SK, "cube_map"),
                      (SK, "bounds"), (lists, "mesh_frames")):
        setattr(mod, name, timed_into(rule_spent, name, getattr(mod, name), on))
    touch_codes = {}
    # what called a rebuild under the rule "touch" (st.touch_result)
    touch_names = {lists.TOUCH_FAR: "cube side", TC.PAIR: "a touching pair", TC.WALL: "a touching wall element",
                   TC.NOT_FINITE: "not finite", TC.BUDGET: "search budget"}
    triggers = []
    need = lists.need_rebuild

    attribution = [0.0]

    def need_rebuild(st):
        t0 = time.perf_counter()
        r = need(st)
        if on[0]:
            spent["rebuild_test"] += time.perf_counter() - t0
        if r and on[0] and not st.force_rebuild:
            t0 = time.perf_counter()
            d = math.sqrt(st.dmax2)
            if st.skin_test == "relative":        # which bound used up the skin (time not counted)
                by_spheres = lists.relative_bound(st, d, pairs=True, walls=False) > st.skin
            elif st.skin_test == "touch":         # a wall element touched, or else the pairs
                by_spheres = st.touch_result != TC.WALL
                name = touch_names.get(st.touch_result, str(st.touch_result))
                touch_codes[name] = touch_codes.get(name, 0) + 1
            else:
                by_spheres = 2.0 * d > st.skin
            triggers.append((by_spheres, d, wall_disp(st) if st.moving_walls else 0.0))
            attribution[0] += time.perf_counter() - t0
        return r
    lists.need_rebuild = need_rebuild
    numba.set_parallel_chunksize(int(chunksize))
    engine_sim.update_walls = timed("walls", engine_sim.update_walls)
    lists.rebuild = timed("rebuild", lists.rebuild)
    sc = load_scene("vertical-mill", fidelity="warm-fast")
    sim = Simulation(sc, threads=threads)
    sim.skin_test = skin_test
    o = sc.data["observers"][0]
    with tempfile.TemporaryDirectory() as tmp:
        ob = load_callable(o["factory"], "observer")(sim, sc, o["params"], Path(tmp))

        class Timed:
            def on_sample(self, s, c):
                ob.on_sample(s, c)
        Timed.on_sample = timed("sampling", Timed.on_sample)
        every = int(o["sample_every"])
        sim.run(spinup * sim.dt, observers=[Timed()], sample_every=every)
        r0, w0 = sim.n_rebuilds, sim.wall_clock
        on[0] = True
        sim.run(steps * sim.dt, observers=[Timed()], sample_every=every)
        on[0] = False
    wall = sim.wall_clock - w0 - attribution[0]
    nr = max(1, sim.n_rebuilds - r0)
    speed = np.linalg.norm(sim.svel, axis=1)
    trig = np.array(triggers, float).reshape(-1, 3)
    rebuild = {"ms_per_rebuild": {k: 1e3 * v / nr for k, v in nb_spent.items()},
               "rule_ms_per_step": {k: 1e3 * v / steps for k, v in rule_spent.items()},
               "touch_results": touch_codes,
               "by_spheres": int(trig[:, 0].sum()), "by_walls": int(len(trig) - trig[:, 0].sum()),
               "sphere_disp_mean_m": float(trig[:, 1].mean()) if len(trig) else None,
               "wall_disp_mean_m": float(trig[:, 2].mean()) if len(trig) else None,
               "speed_p50_p99_max_m_s": [float(x) for x in np.percentile(speed, [50, 99, 100])]}
    ms = {k: 1e3 * v / steps for k, v in spent.items()}
    ms["other"] = 1e3 * wall / steps - sum(ms.values())
    ms["step"] = 1e3 * wall / steps
    return {"threads": threads, "skin_test": skin_test, "steps": steps, "chunksize": chunksize, "ms_per_step": ms, "n_spheres": sim.n_spheres_active,
            "steps_per_rebuild": steps / max(1, sim.n_rebuilds - r0),
            "sphere_steps_per_s": sim.n_spheres_active * steps / wall, "rebuild": rebuild}


def label(r: dict) -> str:
    return f"{r['threads']}T {r['skin_test'][:3]}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--spinup", type=int, default=300)
    ap.add_argument("--chunksize", type=int, default=0)
    ap.add_argument("--skin-test", nargs="+", default=["touch"], choices=["touch", "relative", "largest"],
                    help="rebuild tests to run (each with every thread count)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child is not None:
        print(json.dumps(profile(a.child, a.steps, a.spinup, a.chunksize, a.skin_test[0])))
        return 0
    rows = []
    for t in a.threads:
        for sk in a.skin_test:
            r = subprocess.run([sys.executable, __file__, "--child", str(t), "--steps", str(a.steps),
                                "--spinup", str(a.spinup), "--chunksize", str(a.chunksize), "--skin-test", sk],
                               capture_output=True, text=True, check=True)
            rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
    base = rows[0]
    print(f"warm-fast mill, {base['n_spheres']} spheres, {a.steps} steps; CPU {cpu_name()}; "
          f"parallel chunk size {a.chunksize}; columns: threads, rebuild test (skin.py)")
    print("steps per rebuild: " + ", ".join(f"{label(r)} {r['steps_per_rebuild']:.2f}" for r in rows))
    head = "".join(f"{label(r) + ' ms':>12}" for r in rows)
    scal = "".join(f"{'x ' + label(r):>10}" for r in rows[1:])
    print(f"{'part':<15}{head}{scal}{'share':>8}")
    for k in PARTS + ("other", "step"):
        vals = "".join(f"{r['ms_per_step'][k]:>12.3f}" for r in rows)
        sc = "".join(f"{base['ms_per_step'][k] / r['ms_per_step'][k]:>10.2f}" if r["ms_per_step"][k] > 0
                     else f"{'':>10}" for r in rows[1:])
        share = rows[-1]["ms_per_step"][k] / rows[-1]["ms_per_step"]["step"]
        print(f"{k:<15}{vals}{sc}{100 * share:>7.1f}%")
    print(f"\nrebuild parts, ms per rebuild")
    print(f"{'part':<15}" + "".join(f"{label(r) + ' ms':>12}" for r in rows))
    for k in NB_PARTS:
        print(f"{k:<15}" + "".join(f"{r['rebuild']['ms_per_rebuild'][k]:>12.3f}" for r in rows))
    print(f"\nthe rebuild rule's parts, ms per step")
    print(f"{'part':<15}" + "".join(f"{label(r) + ' ms':>12}" for r in rows))
    for k in RULE_PARTS:
        print(f"{k:<15}" + "".join(f"{r['rebuild']['rule_ms_per_step'][k]:>12.3f}" for r in rows))
    for r in rows:
        if r["rebuild"]["touch_results"]:
            print(f"{label(r)}: rebuilds called by " + ", ".join(f"{k} {v}" for k, v in
                                                                r["rebuild"]["touch_results"].items()))
    for r in rows:
        b = r["rebuild"]
        sd, wd = b["sphere_disp_mean_m"], b["wall_disp_mean_m"]
        print(f"{label(r)}: rebuilds called by the spheres {b['by_spheres']}, by the walls "
              f"{b['by_walls']}; mean displacement at the call: spheres "
              f"{1e3 * sd if sd is not None else float('nan'):.3f} mm, walls "
              f"{1e3 * wd if wd is not None else float('nan'):.3f} mm; sphere speed p50 / p99 / max "
              + " / ".join(f"{v:.2f}" for v in b["speed_p50_p99_max_m_s"]) + " m/s")
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
