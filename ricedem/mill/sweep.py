"""Speed sweep and the seed's Eq. (7) fit (``ricedem sweep``).

Each speed is one ``ricedem simulate`` run in its own process (so several
can run at once, each with its share of the cores); the fit reads their
summary.json files.  The run itself and the fit are separate functions so
the fit can be redone on existing outputs (``collect`` + ``fit_sweep``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ricedem.stats import fit_line

# the seed's Eq. (7) and its experiment (section 2.2: 8 % of 120 g in 60 s)
SEED_P1, SEED_P2, SEED_R2 = 2.147e-4, -0.1077, 0.973
SEED_EXPERIMENT_1400_G_S = 0.08 * 120.0 / 60.0


def run_one(rpm: float, out_dir: Path, scene: str | None, fidelity: str | None, sets: list[str],
            threads: int, duration: float | None = None, log=None) -> dict:
    """Run ``ricedem simulate`` for one speed in a child process; returns
    its summary.json (raises with the tail of its log on failure)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-c", "from ricedem.cli import main; main()", "simulate"]
    if scene:
        cmd.append(scene)
    cmd += ["--rpm", repr(float(rpm)), "--out", str(out_dir)]
    if fidelity:
        cmd += ["--fidelity", fidelity]
    if duration is not None:
        cmd += ["--duration", repr(float(duration))]
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(1, threads)), OMP_NUM_THREADS="1")
    logf = out_dir / "simulate.log"
    t0 = time.time()
    with open(logf, "w") as fh:
        rc = subprocess.call(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
    if rc != 0:
        tail = "".join(logf.read_text().splitlines(keepends=True)[-15:])
        raise RuntimeError(f"ricedem simulate at {rpm} rpm failed (exit {rc}); see {logf}:\n{tail}")
    if log:
        log(f"{rpm:g} rpm done in {time.time() - t0:.0f} s -> {out_dir}")
    return read_summary(out_dir)


def read_summary(out_dir: Path) -> dict:
    p = Path(out_dir) / "summary.json"
    if not p.exists():
        raise FileNotFoundError(f"{p}: no summary.json; was this folder written by `ricedem simulate`?")
    d = json.loads(p.read_text())
    if "abrasion_rate_g_s" not in d:
        raise ValueError(f"{p}: no abrasion_rate_g_s; the scene is not a mill scene (no mill observer)")
    return d


def fit_sweep(rpms, summaries: list[dict]) -> dict:
    """sweep.json content: rates per speed, the Eq. (7) fit and the seed beside it."""
    rpms = np.asarray(rpms, dtype=np.float64)
    tot = np.array([s["abrasion_rate_g_s"]["total"] for s in summaries], dtype=np.float64)
    err = np.array([(s.get("abrasion_rate_err_g_s") or {}).get("total", np.nan) or np.nan
                    for s in summaries], dtype=np.float64)
    out = {
        "format_version": 1,
        "rpm": rpms.tolist(),
        "abrasion_rate_g_s": tot.tolist(),
        "abrasion_rate_err_g_s": [None if not np.isfinite(e) else float(e) for e in err],
        "by_type_g_s": [{k: s["abrasion_rate_g_s"][k] for k in ("pp", "pr", "ps")} for s in summaries],
        "steady_state_s": [s.get("steady_state_s") for s in summaries],
        "rises_with_speed": bool(np.all(np.diff(tot[np.argsort(rpms)]) > 0)),
    }
    if len(np.unique(rpms)) >= 2:
        f = fit_line(rpms, tot, sigma=err if np.all(np.isfinite(err) & (err > 0)) else None)
        out.update({"p1": f.p1, "p2": f.p2, "r2": f.r2, "p1_err": f.p1_err, "p2_err": f.p2_err,
                    "fit_error_source": f.error_source})
    seed = SEED_P1 * rpms + SEED_P2
    with np.errstate(invalid="ignore", divide="ignore"):
        out["seed"] = {
            "p1": SEED_P1, "p2": SEED_P2, "r2": SEED_R2,
            "abrasion_rate_g_s": seed.tolist(),
            "ours_minus_seed_g_s": (tot - seed).tolist(),
            "ours_over_seed": (tot / seed).tolist(),
            "difference_in_sigma": [None if not np.isfinite(x) else float(x) for x in (tot - seed) / err],
            "experiment_1400_g_s": SEED_EXPERIMENT_1400_G_S,
        }
    return out


def run_sweep(rpms, out: Path, *, scene=None, fidelity=None, sets=(), jobs=None,
              duration=None, log=print) -> dict:
    """One simulation per speed (``jobs`` at once), then the fit; writes
    ``out/sweep.json`` and returns it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    jobs = max(1, min(int(jobs or cores), len(rpms), cores))
    threads = max(1, cores // jobs)
    dirs = [out / f"rpm{float(r):g}" for r in rpms]
    with ThreadPoolExecutor(max_workers=jobs) as ex:
        futs = [ex.submit(run_one, r, d, scene, fidelity, list(sets), threads, duration, log)
                for r, d in zip(rpms, dirs)]
        summaries = [f.result() for f in futs]
    res = fit_sweep(rpms, summaries)
    res["runs"] = [str(d) for d in dirs]
    res["fidelity"] = fidelity
    (out / "sweep.json").write_text(json.dumps(res, indent=2))
    return res
