"""Cross-check: the same small mill chamber in ricedem and in LIGGGHTS-PUBLIC (docs/liggghts.md).

    .venv/bin/python benchmarks/bench_liggghts_crosscheck.py [--n 400] [--steps 6000] [--np 1]
                                                              [--rpm 1400] [--out DIR]

Writes the scene (ricedem.liggghts.crosscheck: shaft + 2 ribs turning, octagonal screen, floor,
lid, N spheres from the same start positions), runs `ricedem simulate` and the exported deck
(`liggghts -in in.ricemill`, under mpirun for --np > 1), analyses the dumps with
`ricedem analyze liggghts` and prints one table: contact numbers, mean normal force and sliding
distance per contact type, abrasion rates (with ricedem's and with LIGGGHTS' wall contact point),
porosity, speeds, and each engine's wall time. The JSON lands in OUT/crosscheck.json.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

from ricedem.liggghts import analyze_dir, crosscheck, find_liggghts


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--np", type=int, default=1, help="LIGGGHTS MPI ranks")
    ap.add_argument("--rpm", type=float, default=1400.0)
    ap.add_argument("--threads", type=int, default=None, help="ricedem Numba threads")
    ap.add_argument("--out", default="/tmp/ricedem_liggghts_crosscheck")
    a = ap.parse_args(argv)
    binary = find_liggghts()
    if binary is None:
        print("LIGGGHTS not found on PATH: apt-get install -y liggghts", file=sys.stderr)
        return 2
    out = Path(a.out)
    scene = crosscheck.write_scene(out / "scene", n=a.n, steps=a.steps, rpm=a.rpm)
    t0 = time.perf_counter()
    rd = crosscheck.run_ricedem(scene, out / "ricedem", threads=a.threads)
    t_rd = time.perf_counter() - t0
    lg = crosscheck.run_liggghts(scene, out / "liggghts", nproc=a.np, binary=binary)
    surf = analyze_dir(out / "liggghts", out / "liggghts_surface", contact_point="surface")
    cmp_ = crosscheck.compare(out / "ricedem", out / "liggghts")
    res = {"n": a.n, "steps": a.steps, "dt": rd["dt"], "rpm": a.rpm, "liggghts_np": a.np,
           "machine": platform.platform(), "ricedem_wall_s": rd["wall_s"], "ricedem_total_s": t_rd,
           "ricedem_psps": rd["particle_steps_per_s"], "liggghts_loop_s": lg["wall_s"],
           "liggghts_psps": lg["particle_steps_per_s"], "liggghts_total_s": lg["_elapsed_s"],
           "compare": cmp_,
           "liggghts_surface_point_abrasion_g_s": surf["abrasion_rate_g_s"],
           "steady_state_s": (rd.get("steady_state_s"), lg.get("steady_state_s"))}
    (out / "crosscheck.json").write_text(json.dumps(res, indent=2))
    print(f"cross-check: {a.n} spheres, {a.steps} steps of {rd['dt']:g} s, {a.rpm:g} rpm, LIGGGHTS np={a.np}")
    print(f"{'quantity':<26}{'ricedem':>13}{'liggghts':>13}{'diff %':>9}")
    for k, (x, y) in cmp_.items():
        if x is None or y is None:
            continue
        d = 100.0 * (y - x) / x if x else float("nan")
        print(f"{k:<26}{x:>13.5g}{y:>13.5g}{d:>9.1f}")
    s = surf["abrasion_rate_g_s"]
    print(f"liggghts, wall-surface contact point: total {s['total']:.5g}  pp {s['pp']:.5g}  "
          f"pr {s['pr']:.5g}  ps {s['ps']:.5g} g/s")
    print(f"ricedem  {rd['wall_s']:.2f} s run ({rd['particle_steps_per_s']:.3g} particle-steps/s)")
    print(f"liggghts {lg['wall_s']:.2f} s loop ({lg['particle_steps_per_s']:.3g} particle-steps/s), "
          f"{lg['_elapsed_s']:.2f} s with export + dumps + analysis")
    return 0


if __name__ == "__main__":
    sys.exit(main())
