"""How well the circulation model extends the per-grain wear spread past the DEM window.

For a finished mill run (best a long one: ``ricedem simulate --fidelity warm-fast --rpm 1400
--duration 3.0 --out long3``), the model of ``ricedem/stats/circulation.py`` is built from
the first ``--fit-s`` seconds of the averaging window only (as the default 0.6 s run would
see it) and compared with the spread measured directly on the whole run, for window
lengths up to the run's length; then both models are evaluated at the milling time.

    python benchmarks/bench_grain_wear_spread.py long3 --fit-s 0.6 --json spread.json

Prints one table (window, CV measured on the whole run, CV of the model from the first
``--fit-s`` s, CV of the model from the whole run) and the circulation figures.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from ricedem.mill import state as state_file
from ricedem.stats import circulation as C


def chunk_series(run: Path):
    """Per-grain wear per full chunk (m3) and chamber presence, from the observer's saved state."""
    state = state_file.load(run / state_file.STATE_FILE)["stats"]
    summ = json.loads((run / "summary.json").read_text())
    t_from = summ["averaging"]["t_from_s"]
    chunks = [c for c in state["_chunks"] if c["t0"] >= t_from - 1e-12]
    size = max(c.get("n", 0) for c in chunks)
    full = [c for c in chunks if c.get("n", size) == size]
    dt_s = float(np.median(np.diff(state["t"])))
    w = np.stack([c["grain"] for c in full]) * dt_s
    pres = np.stack([c["presence"] for c in full]) / size if "presence" in full[0] else None
    return w, pres, size * dt_s, summ


def table(run: Path, fit_s: float, milling_s: float) -> dict:
    w, pres, delta, summ = chunk_series(run)
    n_fit = int(round(fit_s / delta))
    if n_fit < 4 or n_fit > w.shape[0]:
        raise SystemExit(f"--fit-s {fit_s}: {n_fit} chunks of {delta:.3g} s, the run has {w.shape[0]}")
    grain_mass = summ["grain_volume_m3"] * summ["archard"]["rho_kg_m3"]
    fit, _ = C.analyse(w[:n_fit], delta, None if pres is None else pres[:n_fit], grain_mass)
    whole, _ = C.analyse(w, delta, pres, grain_mass)
    rows = []
    lengths = sorted({int(round(x)) for x in np.geomspace(1, w.shape[0], 14)})
    for n in lengths:
        cv, zero = C.cv_measured(w, n)
        rows.append({"window_s": n * delta, "cv_measured": cv, "zero_share": zero,
                     "cv_model_fit": C.cv_model(n * delta, fit), "cv_model_whole": C.cv_model(n * delta, whole)})
    out = {"run": str(run), "chunk_s": delta, "n_chunks": int(w.shape[0]), "fit_s": n_fit * delta,
           "rows": rows, "milling_s": milling_s,
           "cv_at_milling_fit": C.cv_model(milling_s, fit), "cv_at_milling_whole": C.cv_model(milling_s, whole),
           "tail_time_fit_s": fit["tail_time_s"], "tail_time_whole_s": whole["tail_time_s"],
           "circulation_whole": {k: whole.get(k) for k in ("chamber_fraction", "exits_per_s",
                                                           "mean_chamber_time_per_pass_s",
                                                           "passes_per_grain_per_s", "mass_flow_g_s")}}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a finished ricedem mill run folder")
    ap.add_argument("--fit-s", type=float, default=0.6, help="seconds of the window the model is built from")
    ap.add_argument("--milling-s", type=float, default=60.0)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    if not (a.run / state_file.STATE_FILE).is_file():
        print(f"{a.run}: no {state_file.STATE_FILE}; pass a finished ricedem mill run folder", file=sys.stderr)
        return 2
    res = table(a.run, a.fit_s, a.milling_s)
    print(f"{res['run']}: {res['n_chunks']} chunks of {res['chunk_s'] * 1e3:.3g} ms; model fitted on the first "
          f"{res['fit_s']:.3g} s")
    print(f"{'window s':>9} {'CV measured':>12} {'zero share':>11} {'model (fit)':>12} {'model (whole)':>14}")
    for r in res["rows"]:
        print(f"{r['window_s']:9.3f} {r['cv_measured']:12.4f} {r['zero_share']:11.3f} {r['cv_model_fit']:12.4f} "
              f"{r['cv_model_whole']:14.4f}")
    tf, tw = res["tail_time_fit_s"], res["tail_time_whole_s"]
    print(f"tail time: {tf if tf is None else round(tf, 3)} s (fit), {tw if tw is None else round(tw, 3)} s (whole)")
    print(f"CV at {res['milling_s']:g} s: {res['cv_at_milling_fit']:.4f} (fit), {res['cv_at_milling_whole']:.4f} (whole)")
    for k, v in res["circulation_whole"].items():
        if v is not None:
            print(f"{k}: {v:.4g}" if isinstance(v, float) and math.isfinite(v) else f"{k}: {v}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
