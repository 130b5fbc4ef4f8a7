"""The whole vertical mill in LIGGGHTS-PUBLIC and in ricedem, on the same sphere charge (docs/liggghts.md).

    .venv/bin/python benchmarks/bench_liggghts_mill.py [--rpm 1400] [--duration 3.0] [--np 2]
        [--dump-every 100] [--threads 2] [--out /tmp/ricedem_liggghts_mill] [--reuse] [--json FILE]

LIGGGHTS-PUBLIC has no clumps, so both engines run the built-in `vertical-mill` with its 5-sphere
grain replaced by ONE sphere of the grain's volume (and mass): the same scene file, the same
`fast-dt` preset (dt = 3e-5 s), a cold fill (6000 grains generated above the shaft, shaft start at
0.6 s), contacts sampled every `--dump-every` steps in both (LIGGGHTS dumps on those steps). The
insertion draws different random positions in the two engines, so only time averages can agree.

Stages (each skipped with --reuse when its output exists): export the deck, run LIGGGHTS under
mpirun (--np ranks), `ricedem analyze liggghts`, run ricedem (--threads Numba threads), compare.
The two runs go one after the other: two simulations on two cores slow each other down.
Prints the totals (abrasion, torque, power, porosity, residence, flow) and a per-region summary
with block-average errors and z = difference / combined sigma; writes OUT/liggghts_mill.json.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
from machine import cpu_name

from ricedem.engine.bodies import scene_template
from ricedem.liggghts import analyze_dir, export_scene, find_liggghts, read_dump_frames
from ricedem.liggghts.crosscheck import compare_with_errors, run_deck
from ricedem.run import simulate_scene
from ricedem.scene import load_scene


def sphere_overrides(duration: float, dump_every: int) -> tuple[dict, float]:
    """(--set overrides that turn the built-in mill's grain into one sphere of the grain's volume,
    that sphere's radius in m)."""
    base = load_scene("vertical-mill")
    tpl = scene_template(base.data["templates"][0])
    radius = (3.0 * tpl.volume / (4.0 * math.pi)) ** (1.0 / 3.0)
    return {"templates.0": f'{{name = "rice", type = "sphere", radius = {radius!r}}}',
            "observers.0.sample_every": str(int(dump_every)),
            "simulation.duration": repr(float(duration))}, radius


def liggghts_finished(work: Path) -> bool:
    """True when the deck in `work` ran to its end: one 'Loop time' line in log.liggghts per
    `run` command of in.ricemill."""
    deck, log = work / "in.ricemill", work / "log.liggghts"
    if not (deck.exists() and log.exists()):
        return False
    runs = sum(1 for line in deck.read_text().splitlines() if line.split()[:1] == ["run"])
    return runs > 0 and log.read_text(errors="replace").count("Loop time of") == runs


def wall_contact_checks(work: Path, t_from: float, mu: float) -> dict:
    """What LIGGGHTS' wall contacts hold, per mesh, from dump.wall at t >= t_from: contacts per
    dumped step, the share of entries that are a further triangle of the same mesh touching the
    same sphere, the share with |F_t| > mu |F_n| (and the median and 90th percentile of
    |F_t| / |F_n|), and the torque about +z of the normal and the tangential parts of the force
    on the wall (N m, mean over the dumped steps)."""
    meta = json.loads((work / "ricemill_export.json").read_text())
    names = {w["mesh_index"]: w["name"] for w in meta["walls"] if "mesh_index" in w}
    dt = float(meta["dt"])
    acc = {m: {"n": 0, "dup": 0, "tn": 0.0, "tt": 0.0, "ratio": []} for m in names}
    frames = 0
    for step, _cols, a in read_dump_frames(work / "dump.wall"):
        if step * dt < t_from:
            continue
        frames += 1
        mesh, atom = a[:, 12].astype(np.int64), a[:, 14].astype(np.int64)
        c, x, f = a[:, 0:3], a[:, 3:6], a[:, 15:18]
        n = (c - x) / np.linalg.norm(c - x, axis=1)[:, None]
        fn = np.einsum("ij,ij->i", f, n)[:, None] * n
        ft = f - fn
        for m, d in acc.items():
            s = mesh == m
            d["n"] += int(s.sum())
            d["dup"] += int(s.sum() - len(np.unique(atom[s])))
            d["tn"] += float(np.cross(c[s], -fn[s])[:, 2].sum())
            d["tt"] += float(np.cross(c[s], -ft[s])[:, 2].sum())
            d["ratio"].append(np.linalg.norm(ft[s], axis=1) / np.maximum(np.linalg.norm(fn[s], axis=1), 1e-30))
    out = {}
    for m, d in acc.items():
        r = np.concatenate(d["ratio"]) if d["ratio"] else np.zeros(0)
        out[names[m]] = {"contacts_per_step": d["n"] / max(frames, 1),
                         "second_triangle_share": d["dup"] / max(d["n"], 1),
                         "ft_over_mu_fn_share": float(np.mean(r > mu * (1 + 1e-3))) if len(r) else float("nan"),
                         "ft_over_fn_median": float(np.median(r)) if len(r) else float("nan"),
                         "ft_over_fn_p90": float(np.percentile(r, 90)) if len(r) else float("nan"),
                         "torque_normal_N_m": d["tn"] / max(frames, 1),
                         "torque_tangential_N_m": d["tt"] / max(frames, 1)}
    return out


def _fmt(x):
    return "" if x is None else f"{x:.4g}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rpm", type=float, default=1400.0)
    ap.add_argument("--duration", type=float, default=3.0, help="simulated s, fill (0.6 s) included")
    ap.add_argument("--np", type=int, default=2, help="LIGGGHTS MPI ranks")
    ap.add_argument("--threads", type=int, default=None, help="ricedem Numba threads")
    ap.add_argument("--dump-every", type=int, default=100, help="steps between samples in both engines")
    ap.add_argument("--out", default="/tmp/ricedem_liggghts_mill")
    ap.add_argument("--reuse", action="store_true", help="keep finished stages found in --out")
    ap.add_argument("--json", default=None, help="also write the result here")
    a = ap.parse_args(argv)
    out = Path(a.out)
    lig, rd = out / "liggghts", out / "ricedem"
    overrides, radius = sphere_overrides(a.duration, a.dump_every)
    res = {"machine": platform.platform(), "cpu": cpu_name(), "rpm": a.rpm, "duration_s": a.duration,
           "dump_every": a.dump_every, "sphere_radius_m": radius, "liggghts_np": a.np, "overrides": overrides}

    if not (a.reuse and liggghts_finished(lig)):
        binary = find_liggghts()
        if binary is None:
            print("LIGGGHTS not found on PATH: apt-get install -y liggghts", file=sys.stderr)
            return 2
        export_scene(load_scene("vertical-mill", overrides=overrides, fidelity="fast-dt"), lig, rpm=a.rpm)
        print(f"LIGGGHTS: {lig} on {a.np} ranks ...", flush=True)
        res["liggghts_elapsed_s"] = run_deck(lig, a.np, binary)
    if not (a.reuse and (out / "liggghts_results" / "summary.json").exists()):
        t0 = time.perf_counter()
        analyze_dir(lig, out / "liggghts_results")
        res["analyze_s"] = time.perf_counter() - t0
    if not (a.reuse and (rd / "summary.json").exists()):
        print(f"ricedem: {rd} ...", flush=True)
        t0 = time.perf_counter()
        simulate_scene(load_scene("vertical-mill", overrides=overrides, fidelity="fast-dt"), rd,
                       rpm=a.rpm, progress=True, threads=a.threads)
        res["ricedem_elapsed_s"] = time.perf_counter() - t0
    srd = json.loads((rd / "summary.json").read_text())
    slg = json.loads((out / "liggghts_results" / "summary.json").read_text())
    res["ricedem_wall_s"], res["liggghts_loop_s"] = srd["wall_s"], slg["wall_s"]
    res["ricedem_threads"] = srd.get("threads")
    cmp_ = compare_with_errors(rd, out / "liggghts_results")
    res["compare"] = cmp_

    print(f"vertical mill, 6000 equal-volume spheres (R = {radius * 1e3:.3f} mm), {a.rpm:g} rpm, "
          f"{a.duration:g} s, sample every {a.dump_every} steps; CPU {res['cpu']}")
    print(f"{'quantity':<32}{'ricedem':>11}{'+-':>10}{'LIGGGHTS':>11}{'+-':>10}{'diff %':>8}{'z':>6}")
    for r in cmp_["totals"]:
        print(f"{r['quantity']:<32}{_fmt(r['a']):>11}{_fmt(r['a_err']):>10}{_fmt(r['b']):>11}"
              f"{_fmt(r['b_err']):>10}{100 * r['rel_diff']:>8.1f}{r['z']:>6.1f}")
    print("\nper region (8 regions each): regions with |z| < 2, median diff %, median |z|")
    for q in ("contact_number", "mean_normal_force_N", "mean_sliding_distance_m", "abrasion_rate_g_s"):
        for ct in ("pp", "pr", "ps"):
            rows = [r for r in cmp_["regions"] if r["quantity"] == q and r["contact_type"] == ct]
            z = np.array([r["z"] for r in rows], float)
            d = np.array([r["rel_diff"] for r in rows], float)
            print(f"  {q:<26}{ct:>4}  {int(np.sum(np.abs(z) < 2)):>2}/{len(rows)}  "
                  f"{100 * np.nanmedian(d):>7.1f} %  {np.nanmedian(np.abs(z)):>5.1f}")
    mu = next(it["static_friction"] for it in load_scene("vertical-mill").data["interactions"]
              if sorted(it["pair"]) == ["rice", "steel"])
    checks = wall_contact_checks(lig, float(slg["steady_state_s"]), mu)
    res["liggghts_wall_contacts"] = checks
    print(f"\nLIGGGHTS wall contacts at steady state (mu = {mu:g}): per mesh, contacts per dumped step, "
          "share that is a second triangle of the mesh on the same sphere, share with |F_t| > mu |F_n|, "
          "|F_t|/|F_n| median and p90, torque of the normal and tangential forces (N m)")
    for name, c in checks.items():
        print(f"  {name:<10}{c['contacts_per_step']:>8.1f}{100 * c['second_triangle_share']:>7.1f} %"
              f"{100 * c['ft_over_mu_fn_share']:>7.1f} %{c['ft_over_fn_median']:>8.3f}{c['ft_over_fn_p90']:>8.3f}"
              f"{c['torque_normal_N_m']:>11.4g}{c['torque_tangential_N_m']:>11.4g}")
    print(f"\nwall: ricedem {srd['wall_s']:.0f} s ({srd.get('threads')} threads), "
          f"LIGGGHTS loop {slg['wall_s']:.0f} s ({a.np} ranks)")
    text = json.dumps(res, indent=2, default=float)
    (out / "liggghts_mill.json").write_text(text)
    if a.json:
        Path(a.json).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
