"""Speed sweep and the seed's Eq. (7) fit (``ricedem sweep``).

Each speed is one ``ricedem simulate`` run in its own process (so several
can run at once, each with its share of the cores); the fit reads their
summary.json files.  The run itself and the fit are separate functions so
the fit can be redone on existing outputs (``collect`` + ``fit_sweep``).
"""
from __future__ import annotations

import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ricedem.stats import fit_line

# the seed's Eq. (7) and its experiment (section 2.2: 8 % of 120 g in 60 s)
SEED_P1, SEED_P2, SEED_R2 = 2.147e-4, -0.1077, 0.973
SEED_EXPERIMENT_1400_G_S = 0.08 * 120.0 / 60.0


def run_one(rpm: float | None, out_dir: Path, scene: str | None, fidelity: str | None, sets: list[str],
            threads: int, duration: float | None = None, log=None) -> dict:
    """Run ``ricedem simulate`` for one setting in a child process; returns its summary.json.

    The run writes into a fresh ``<out_dir>.partial-*`` folder and is renamed
    to ``out_dir`` only when it has finished, so a folder named like a run is
    always a complete run: a job killed half-way leaves only its partial
    folder behind, and a folder that already holds a summary.json is reused
    without simulating again.
    """
    out_dir = Path(out_dir)
    if (out_dir / "summary.json").exists():
        if log:
            log(f"{out_dir}: finished earlier, reused")
        return read_summary(out_dir, require_mill=False)
    # a fresh folder per attempt: a retried job never shares it with a lost one still running
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    part = Path(tempfile.mkdtemp(prefix=out_dir.name + ".partial-", dir=out_dir.parent))
    cmd = [sys.executable, "-c", "from ricedem.cli import main; main()", "simulate"]
    if scene:
        cmd.append(scene)
    if rpm is not None:
        cmd += ["--rpm", repr(float(rpm))]
    cmd += ["--out", str(part)]
    if fidelity:
        cmd += ["--fidelity", fidelity]
    if duration is not None:
        cmd += ["--duration", repr(float(duration))]
    for s_ in sets:
        cmd += ["--set", s_]
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(1, threads)), OMP_NUM_THREADS="1")
    logf = part / "simulate.log"
    t0 = time.time()
    with open(logf, "w") as fh:
        rc = subprocess.call(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
    if rc != 0:
        tail = "".join(logf.read_text().splitlines(keepends=True)[-15:])
        raise RuntimeError(f"ricedem simulate ({_label(rpm, sets)}) failed (exit {rc}); see {logf}:\n{tail}")
    if (out_dir / "summary.json").exists():  # another attempt finished first: keep that one
        shutil.rmtree(part, ignore_errors=True)
        return read_summary(out_dir, require_mill=False)
    if out_dir.exists():  # a folder without summary.json is not a finished run
        shutil.rmtree(out_dir)
    os.replace(part, out_dir)
    if log:
        log(f"{_label(rpm, sets)} done in {time.time() - t0:.0f} s -> {out_dir}")
    return read_summary(out_dir, require_mill=False)


_STEPS = re.compile(rb"(\d+)/(\d+) steps")


def run_fraction(out_dir: Path, since: float) -> float | None:
    """How far the run that will land in ``out_dir`` has come, from its log; None if none is running.

    A run in progress writes ``<out_dir>.partial-*/simulate.log`` (:func:`run_one`),
    with a ``N/M steps`` line every 30 s (the run's progress lines, its stderr
    being a file).  Logs older than ``since`` (a time.time()) are those of runs
    stopped earlier.  0.0 for a run that has started but not yet stepped.
    """
    out_dir = Path(out_dir)
    best = None
    for log in out_dir.parent.glob(f"{glob.escape(out_dir.name)}.partial-*/simulate.log"):
        try:
            st = log.stat()
        except OSError:
            continue
        if st.st_mtime >= since and (best is None or st.st_mtime > best[0]):
            best = (st.st_mtime, log)
    if best is None:
        return None
    try:
        with open(best[1], "rb") as fh:
            fh.seek(max(0, os.fstat(fh.fileno()).st_size - 4096))
            tail = fh.read()
    except OSError:
        return 0.0
    got = _STEPS.findall(tail)
    if not got:
        return 0.0
    n, m = (int(x) for x in got[-1])
    return n / m if m > 0 else 0.0


def _label(rpm, sets) -> str:
    parts = ([] if rpm is None else [f"rpm={float(rpm):g}"]) + list(sets)
    return ", ".join(parts) or "base scene"


def read_summary(out_dir: Path, require_mill: bool = True) -> dict:
    p = Path(out_dir) / "summary.json"
    if not p.exists():
        raise FileNotFoundError(f"{p}: no summary.json; was this folder written by `ricedem simulate`?")
    d = json.loads(p.read_text())
    if require_mill and "abrasion_rate_g_s" not in d:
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
        "steady_state_reached": [s.get("steady_state_reached") for s in summaries],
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


def write_comparison(out: Path, run_dirs: list[Path], rpms: list[float], fit: dict | None,
                     figures: bool = True) -> dict:
    """The seed's findings against the sweep (ricedem/mill/compare.py): sweep_regions.csv (Figs.
    8, 10, 11, 13 against speed), sweep_mill.csv (per speed: rates, shaft power, flow, impacts),
    scorecard.csv (every claim of the seed's sections 5.1-5.2) and one figure per quantity.
    Returns {"scorecard": rows, "files": [...]} for sweep.json."""
    import pandas as pd

    from .compare import SpeedRun, mill_table, scorecard, speed_table
    runs = []
    missing = [str(Path(d) / "regions.csv") for d in run_dirs if not (Path(d) / "regions.csv").is_file()]
    if missing:
        return {"scorecard": [], "files": [], "note": f"not compared: no {', '.join(missing)}"}
    for d, r in zip(run_dirs, rpms):
        d = Path(d)
        opt = {n: pd.read_csv(d / n) if (d / n).is_file() else None for n in ("regions_err.csv", "porosity.csv")}
        runs.append(SpeedRun(float(r), pd.read_csv(d / "regions.csv"), opt["regions_err.csv"],
                             opt["porosity.csv"], read_summary(d, require_mill=False)))
    tab, mill = speed_table(runs), mill_table(runs)
    card = scorecard(tab, mill, fit)
    tab.to_csv(out / "sweep_regions.csv", index=False)
    mill.to_csv(out / "sweep_mill.csv", index=False)
    pd.DataFrame(card).to_csv(out / "scorecard.csv", index=False)
    files = ["sweep_regions.csv", "sweep_mill.csv", "scorecard.csv"]
    if figures:
        from .plots import speed_pngs
        files += [p.name for p in speed_pngs(tab, out)]
    return {"scorecard": card, "files": files}


def parse_grid(items) -> dict[str, list]:
    """``["rpm=700,1050", "walls.ribs.params.rib_angle_deg=45,60"]`` -> ordered dict of value lists."""
    grid: dict[str, list] = {}
    for it in items:
        if "=" not in it:
            raise ValueError(f"--grid {it!r}: expected KEY=V1,V2,... (e.g. rpm=700,1050,1400)")
        k, v = it.split("=", 1)
        k = k.strip()
        vals = [x.strip() for x in v.split(",") if x.strip()]
        if not k or not vals:
            raise ValueError(f"--grid {it!r}: expected KEY=V1,V2,... (e.g. rpm=700,1050,1400)")
        if k in grid:
            raise ValueError(f"--grid {k} given twice")
        grid[k] = [float(x) for x in vals] if k == "rpm" else vals
    return grid


def _slug(settings: dict) -> str:
    if list(settings) == ["rpm"]:
        return f"rpm{float(settings['rpm']):g}"
    txt = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in settings.items())
    return "".join(c if c.isalnum() or c in "=,.-_" else "_" for c in txt)


def _job(a):
    settings, out_dir, scene, fidelity, sets, threads, duration = a
    extra = [f"{k}={v}" for k, v in settings.items() if k != "rpm"]
    return run_one(settings.get("rpm"), out_dir, scene, fidelity, list(sets) + extra, threads, duration)


def submission_order(points: list[dict]) -> list[int]:
    """The order in which the grid's runs are handed to the pool: the fastest shaft first
    (stable otherwise). A faster mill costs more per step (more rebuilds and contacts), and
    with more runs than cores the run left alone at the end gets every core, where the second
    core adds about half a core (docs/performance.md, "Where a mill step goes"): so the
    cheapest run should be that one (longest-first scheduling). Without `rpm`, grid order."""
    return sorted(range(len(points)), key=lambda i: -float(points[i].get("rpm", 0.0)))


def run_grid(grid: dict[str, list], out: Path, *, scene=None, fidelity=None, sets=(), jobs=None,
             duration=None, backend="auto", scheduler=None, log=print, progress=False,
             progress_stream=None) -> dict:
    """One simulation per point of the grid (the Cartesian product of its values).

    Runs go through :func:`ricemill.jobs.run_jobs` (a process pool, or Dask
    with ``backend="dask"`` / ``scheduler=ADDRESS``); each lands in its own
    folder as it finishes, finished folders are reused, and a failed run is
    reported without stopping the others.  ``rpm`` is the shaft speed; any
    other key is a scene override (``--set`` syntax).  Where ``rpm`` varies,
    each group of equal other settings gets the Eq. (7) fit.

    ``progress``: the sweep's progress on ``progress_stream`` (default
    stderr): runs done, running and left, and the ETA, as a bar on a terminal
    and as plain lines otherwise (:class:`ricemill.progress.JobsProgress`).
    """
    import itertools

    from ricemill.jobs import run_jobs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(grid)
    points = [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]
    if not points:
        raise ValueError("the grid is empty")
    cores = os.cpu_count() or 1
    jobs = max(1, min(int(jobs or cores), len(points), cores))
    # each local run may use every core: runs share them (ricemill.cores), so the last run
    # left takes all of them; on a Dask cluster a worker is one core
    threads = 1 if scheduler else cores
    dirs = [out / _slug(p_) for p_ in points]
    args = [(p_, d, scene, fidelity, list(sets), threads, duration) for p_, d in zip(points, dirs)]
    summaries: list = [None] * len(points)
    errors = []
    be = backend if (backend != "auto" or scheduler) else ("process" if jobs > 1 else "serial")
    bar = None
    if progress:
        from ricemill.progress import JobsProgress
        since = time.time()
        bar = JobsProgress(len(points), workers=jobs, desc="ricedem sweep", unit="runs", stream=progress_stream,
                           fraction=lambda i: run_fraction(dirs[i], since))
        bar.reused(i for i, d in enumerate(dirs) if (d / "summary.json").exists())
        bar.start()

    def say(msg):
        if not log:
            return
        if bar is None:
            log(msg)
        else:
            with bar.external_write():
                log(msg)

    order = submission_order(points)
    try:
        for pos, res, exc in run_jobs(_job, [args[i] for i in order], backend=be, jobs=jobs, scheduler=scheduler):
            i = order[pos]
            if exc is not None:
                errors.append(f"{_label(points[i].get('rpm'), [f'{k}={v}' for k, v in points[i].items() if k != 'rpm'])}: {exc}")
                say(f"failed: {errors[-1]}")
            else:
                summaries[i] = res
                say(f"{dirs[i]}: done")
            if bar is not None:
                bar.finished(i, ok=exc is None)
    finally:
        if bar is not None:
            bar.close()
    res: dict = {"format_version": 1, "grid": {k: list(v) for k, v in grid.items()},
                 "runs": [{"settings": p_, "dir": str(d), "ok": s_ is not None,
                           "abrasion_rate_g_s": (s_ or {}).get("abrasion_rate_g_s")}
                          for p_, d, s_ in zip(points, dirs, summaries)],
                 "errors": errors, "fidelity": fidelity}
    if "rpm" in grid:
        others = [k for k in keys if k != "rpm"]
        groups: dict = {}
        for p_, s_ in zip(points, summaries):
            if s_ is not None and "abrasion_rate_g_s" in s_:
                groups.setdefault(tuple(p_[k] for k in others), []).append((p_["rpm"], s_))
        fits = []
        for g, members in groups.items():
            members.sort(key=lambda t: t[0])
            f = fit_sweep([m[0] for m in members], [m[1] for m in members])
            f["settings"] = dict(zip(others, g))
            fits.append(f)
        if len(fits) == 1 and not others:
            res.update(fits[0])  # the plain speed sweep: rpm, abrasion_rate_g_s, p1, p2, r2 at top level
            res["runs_dirs"] = [str(d) for d in dirs]
            done = [(d, p_["rpm"]) for d, p_, s_ in zip(dirs, points, summaries) if s_ is not None]
            if done:
                res["comparison"] = write_comparison(out, [d for d, _ in done], [r for _, r in done], fits[0])
        res["fits"] = fits
    (out / "sweep.json").write_text(json.dumps(res, indent=2))
    if errors and not any(summaries):
        raise RuntimeError("every run failed:\n" + "\n".join(errors))
    return res


def run_sweep(rpms, out: Path, *, scene=None, fidelity=None, sets=(), jobs=None,
              duration=None, log=print, backend="auto", scheduler=None, progress=False,
              progress_stream=None) -> dict:
    """The speed sweep: :func:`run_grid` over ``rpm`` alone; writes ``out/sweep.json``."""
    return run_grid({"rpm": [float(r) for r in rpms]}, out, scene=scene, fidelity=fidelity, sets=sets,
                    jobs=jobs, duration=duration, backend=backend, scheduler=scheduler, log=log,
                    progress=progress, progress_stream=progress_stream)
