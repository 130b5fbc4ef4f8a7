"""Cost and accuracy of the vertical mill's fidelity presets.

Runs ``ricedem simulate vertical-mill --fidelity P --rpm N`` for each preset
(one at a time, all cores each), and prints, per preset: the wall time on
this machine (first-run compilation included if the numba cache is cold),
the abrasion rate with its block-average uncertainty, and its deviation from
the ``paper`` preset (in % and in combined standard errors).

    python benchmarks/bench_mill_presets.py --rpm 1400 --out bench-presets
    python benchmarks/bench_mill_presets.py --presets quick paper --json presets.json
    python benchmarks/bench_mill_presets.py --reuse bench-presets   # table from earlier runs

A preset whose folder already holds a summary.json is not rerun with
``--reuse``.

    python benchmarks/bench_mill_presets.py --sampling RUN_DIR

prints, for an existing mill run, the abrasion rate and its block-average
uncertainty when only every k-th of its contact samples is used (k = 1, 2,
4, 8, 16): the effect of the sampling interval on the uncertainty.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from ricedem.mill.sweep import read_summary, run_one
from ricemill.progress import say, track

PRESETS = ["warm-fast", "quick", "warm", "small-hopper", "fast-dt", "paper"]


def sampling_table(run_dir: Path, n_blocks: int = 10, ks=(1, 2, 4, 8, 16)) -> list[dict]:
    """Abrasion rate and block error from every k-th contact sample of a run."""
    import numpy as np

    from ricedem.mill import state
    from ricedem.stats import block_mean

    run_dir = Path(run_dir)
    state_file = run_dir / state.STATE_FILE
    if not state_file.exists():
        raise FileNotFoundError(f"{state_file}: not found; run with simulation.checkpoint_every > 0")
    st = state.load(state_file)["stats"]
    summ = json.loads((run_dir / "summary.json").read_text())
    t = np.asarray(st["t"])
    i0 = int(np.searchsorted(t, summ["averaging"]["t_from_s"] - 1e-12))
    tot = np.array([w.sum() for w in st["_wear"]])[i0:] * summ["archard"]["rho_kg_m3"] * 1e3
    dt_s = float(np.median(np.diff(t))) if len(t) > 1 else float("nan")
    rows = []
    for k in ks:
        x = tot[::k]
        if len(x) < n_blocks:
            break
        m, e = block_mean(x, n_blocks)
        rows.append({"every_k_samples": k, "interval_s": k * dt_s, "n_samples": len(x),
                     "ar_total_g_s": float(m), "ar_err_g_s": float(e)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sampling", default=None, metavar="RUN_DIR",
                    help="only the sampling-interval table for an existing run")
    ap.add_argument("--rpm", type=float, default=1400.0)
    ap.add_argument("--presets", nargs="+", default=PRESETS)
    ap.add_argument("--scene", default=None, help="scene file or built-in (default vertical-mill)")
    ap.add_argument("--out", default="bench-mill-presets")
    ap.add_argument("--reuse", action="store_true", help="reuse runs already in --out")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="extra scene override")
    ap.add_argument("--json", default=None, help="write the table as JSON here")
    a = ap.parse_args(argv)
    if a.sampling:
        rows = sampling_table(Path(a.sampling))
        print(f"{'k':>3s} {'interval s':>11s} {'samples':>8s} {'Ar g/s':>11s} {'+- g/s':>10s}")
        for r in rows:
            print(f"{r['every_k_samples']:3d} {r['interval_s']:11.2e} {r['n_samples']:8d} "
                  f"{r['ar_total_g_s']:11.5g} {r['ar_err_g_s']:10.2g}")
        if a.json:
            Path(a.json).write_text(json.dumps({"run": a.sampling, "rows": rows}, indent=2))
        return 0
    out = Path(a.out)
    rows = []
    for p in track(a.presets, desc="presets", unit="runs"):
        d = out / p
        if a.reuse and (d / "summary.json").exists():
            s = read_summary(d)
            wall = s.get("wall_s_total", s.get("wall_s"))
        else:
            t0 = time.time()
            s = run_one(a.rpm, d, a.scene, p, a.sets, threads=os.cpu_count() or 1,
                        log=lambda m: say(m, file=sys.stderr))
            wall = time.time() - t0
            s["wall_s_total"] = wall
            (d / "summary.json").write_text(json.dumps(s, indent=2))
        ar = s["abrasion_rate_g_s"]
        err = (s.get("abrasion_rate_err_g_s") or {}).get("total")
        rows.append({"preset": p, "wall_s": wall, "simulated_s": s.get("simulated_s"),
                     "n_particles": s.get("n_particles"), "dt": s.get("dt"),
                     "steady_state_s": s.get("steady_state_s"),
                     "steady_state_reached": s.get("steady_state_reached"),
                     "ar_total_g_s": ar["total"], "ar_err_g_s": err,
                     "ar_pp": ar["pp"], "ar_pr": ar["pr"], "ar_ps": ar["ps"]})
    ref = next((r for r in rows if r["preset"] == "paper"), None)
    for r in rows:
        if ref is not None:
            r["deviation_pct"] = 100.0 * (r["ar_total_g_s"] / ref["ar_total_g_s"] - 1.0)
            e = math.hypot(r["ar_err_g_s"] or 0.0, ref["ar_err_g_s"] or 0.0) if r is not ref else float("nan")
            r["deviation_sigma"] = (r["ar_total_g_s"] - ref["ar_total_g_s"]) / e if e and e > 0 else None
    hdr = f"{'preset':14s} {'wall s':>8s} {'grains':>6s} {'dt':>8s} {'t_ss s':>7s} {'Ar g/s':>10s} {'+-':>9s} {'dev %':>7s} {'dev/sig':>7s}"
    print(f"vertical-mill at {a.rpm:g} rpm, {os.cpu_count()} cores")
    print(hdr)
    for r in rows:
        dev = r.get("deviation_pct")
        ds = r.get("deviation_sigma")
        print(f"{r['preset']:14s} {r['wall_s']:8.0f} {r['n_particles'] or 0:6d} {r['dt'] or 0:8.1e} "
              f"{r['steady_state_s'] or float('nan'):7.2f} {r['ar_total_g_s']:10.4g} {r['ar_err_g_s'] or float('nan'):9.2g} "
              f"{'' if dev is None else f'{dev:7.1f}'} {'' if ds is None else f'{ds:7.1f}'}")
    if ref is None:
        print("(no `paper` run in this table: deviations not computed)")
    if a.json:
        Path(a.json).write_text(json.dumps({"rpm": a.rpm, "cores": os.cpu_count(), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
