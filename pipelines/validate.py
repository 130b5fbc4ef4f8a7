"""``ricemill validate`` as a plain function: check inputs, measure, judge, report.

The outer layer: it knows about folders and files and calls the pure parts
(:mod:`pipelines.evidence`, :mod:`pipelines.verdict`) in between.
:func:`check` does every fast check (options, folders, DEM files) so that bad
input fails in well under a second, before any photo is measured or any
simulation starts.
"""
from __future__ import annotations

import json
import math
import platform
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from . import dem as dem_mod
from . import evidence as ev_mod
from . import experiment as exp_mod
from . import photos as photo_mod
from . import verdict as verdict_mod
from . import wear as wear_mod
from .errors import InputError


@dataclass
class Options:
    before: Path = Path("sample_images/before")
    after: Path = Path("sample_images/after")
    dem: list = field(default_factory=list)
    out: Path = Path("report")
    sample_mass: float = exp_mod.DEFAULT_SAMPLE_MASS_G
    milling_time: float = exp_mod.DEFAULT_MILLING_TIME_S
    mass_after: float | None = None
    milling_degree: float | None = None
    mass_sd: float = exp_mod.DEFAULT_MASS_SD_G
    rpm: float = exp_mod.DEFAULT_RPM
    mm_per_px: float | None = None
    ref_mm: float = 15.0
    metric: str = "major"
    bin_mm: float = 0.25
    jobs: int = 1
    wear_geometry: str | None = None     # None: "dem" when the DEM gives a wear profile, else "uniform"
    n_boot: int = 1000
    seed: int = 0
    no_dem: bool = False
    cache_dir: Path | None = None
    dem_timeout: float = dem_mod.DEFAULT_TIMEOUT_S
    fidelity: str | None = dem_mod.DEFAULT_FIDELITY


@dataclass
class Plan:
    before_kind: str
    after_kind: str
    dem_dirs: list
    experiment: exp_mod.Experiment


def check(o: Options) -> Plan:
    """Every check that needs no long work; raises InputError (one line)."""
    try:
        exp = exp_mod.experiment(o.sample_mass, o.milling_time, o.mass_after, o.milling_degree, o.mass_sd, o.rpm)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if o.mm_per_px is not None and not (o.mm_per_px > 0 and math.isfinite(o.mm_per_px)):
        raise InputError(f"--mm-per-px must be a positive number of mm per pixel, got {o.mm_per_px}")
    if not (o.ref_mm > 0 and math.isfinite(o.ref_mm)):
        raise InputError(f"--ref-mm must be the positive side length of the reference square, got {o.ref_mm}")
    if not (o.bin_mm > 0 and math.isfinite(o.bin_mm)):
        raise InputError(f"--bin-mm must be a positive bin width in mm, got {o.bin_mm}")
    if o.metric not in photo_mod.METRIC_COLUMN:
        raise InputError(f"--metric must be one of {', '.join(photo_mod.METRIC_COLUMN)}, got {o.metric!r}")
    if o.wear_geometry is not None and o.wear_geometry not in wear_mod.GEOMETRIES:
        raise InputError(f"--wear-geometry must be one of {', '.join(wear_mod.GEOMETRIES)}, got {o.wear_geometry!r}")
    if o.n_boot < 100:
        raise InputError(f"--bootstrap must be at least 100 resamples, got {o.n_boot}")
    if o.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {o.jobs}")
    if o.dem and o.no_dem:
        raise InputError("--dem and --no-dem contradict each other: give one of them")
    bk = photo_mod.check_photo_dir(Path(o.before), "--before")
    ak = photo_mod.check_photo_dir(Path(o.after), "--after")
    if Path(o.before).resolve() == Path(o.after).resolve():
        raise InputError(f"--before and --after are the same folder ({o.before}); give the photos taken "
                         "before milling and those taken after")
    dem_dirs = dem_mod.check_dem_dirs(o.dem) if o.dem else []
    out = Path(o.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder; choose another --out")
    return Plan(bk, ak, dem_dirs, exp)


def _load_set(path: Path, kind: str, label: str, out: Path, o: Options, log) -> photo_mod.PhotoSet:
    opt = f"--{label}"
    if kind == "table":
        return photo_mod.read_table_set(Path(path), label, opt, o.metric)
    n = len(photo_mod.list_images(Path(path)))
    log(f"ricemill: measuring {n} {label} photo(s) in {path}")
    return photo_mod.measure_set(Path(path), label, opt, out / label, metric=o.metric, ref_mm=o.ref_mm,
                                 mm_per_px=o.mm_per_px, bin_mm=o.bin_mm, jobs=o.jobs)


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version
    v = {"ricemill": dem_mod.ricemill_version(), "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "pandas", "matplotlib", "click"):
        try:
            v[pkg] = version(pkg)
        except PackageNotFoundError:
            v[pkg] = "not installed"
    return v


def dem_evidence(ds: dem_mod.DemSet | None, reason: str, exp: exp_mod.Experiment, rng_seed: int):
    """DEM-side evidence: impact share, Archard comparison, wear inputs for the prediction.

    A DEM set that cannot stand for the experiment (:func:`pipelines.dem.assess`: a wiring check, a
    run off steady state, a speed without a fit) gives no findings: its info says ``assessed``
    False with the reason, and there is no Archard comparison and no wear prediction.
    """
    if ds is None:
        return {"available": False, "reason": reason}, None, None
    run = ds.nearest(exp.rpm)
    ok, why = dem_mod.assess(ds, exp.rpm)
    base = {"available": True, "source": ds.source, "run_used": str(run.path), "run_rpm": run.rpm,
            "rpms": ds.rpms.tolist(), "describe": [r.describe() for r in ds.runs], "assessed": ok}
    if not ok:
        base.update(not_assessed_reason=why, impact_share=None, rate_how=None)
        return base, None, None
    share, n, kind = run.impact_counts()
    vp = run.velocity_pdf
    col = "impact_density" if kind == "impacts" and "impact_density" in vp else "density"
    imp = ev_mod.impact_share(vp["v_m_s"].to_numpy(), vp[col].to_numpy(), share, n, what=kind,
                              threshold=run.breakage_speed)
    pred, pred_sd, how = ds.rate_at(exp.rpm)
    rng = np.random.default_rng(rng_seed + 2)
    arch = ev_mod.archard_comparison(pred, pred_sd, exp.rate_g_s, exp.rate_sd_g_s, run.k_archard, rng)
    arch["how"] = how
    scale = pred / run.rate["total"] if run.rate["total"] > 0 else 1.0
    circ = run.circulation
    cv = None
    method = ""
    if circ is not None:
        from ricedem.stats.circulation import cv_model
        cv = cv_model(exp.milling_time_s, circ)
        method = (f"circulation model of {run.path.name}: per-grain wear autocovariance over "
                  f"{circ['n_chunks']} chunks of {circ['chunk_s']:.3g} s, exponential tail "
                  f"{_fmt_s(circ.get('tail_time_s'))}; {_passes(circ, exp.milling_time_s)}")
    av = run.summary.get("averaging") or {}
    window = (av.get("t_to_s", 0) - av.get("t_from_s", 0)) or None
    wear_in = ev_mod.WearInputs(run.grain_wear["volume_rate_m3_s"].to_numpy(float), exp.milling_time_s,
                                scale=scale, removed_fraction=exp.mass_removed_g / exp.sample_mass_g,
                                profile=run.profile(), spread_cv=cv, spread_method=method, window_s=window)
    base.update(impact_share=imp, rate_how=how, spread_cv=cv, spread_method=method,
                wear_profile=(run.summary.get("wear_profile") if run.profile() is not None else None))
    return base, arch, wear_in


def _fmt_s(v) -> str:
    return "time not resolved (no decay within the window)" if v is None else f"time {v:.3g} s"


def _passes(circ: dict, t: float) -> str:
    tp = circ.get("mean_chamber_time_per_pass_s")
    pps = circ.get("passes_per_grain_per_s")
    if tp is None or pps is None:
        return "no chamber presence recorded"
    return (f"{circ.get('chamber_fraction', float('nan')):.3g} of the grains in the chamber, "
            f"{tp:.3g} s per pass, about {pps * t:.3g} passes per grain in {t:g} s")


def run(o: Options, log=lambda m: print(m, file=sys.stderr)) -> dict:
    """Run the whole validation; returns {"verdict": dict, "paths": {...}}."""
    t0 = time.time()
    plan = check(o)
    out = Path(o.out)
    out.mkdir(parents=True, exist_ok=True)
    before = _load_set(o.before, plan.before_kind, "before", out, o, log)
    if before.sizes_mm[np.isfinite(before.sizes_mm)].size == 0:
        why = f"; failed photos: {'; '.join(before.failed[:3])}" if before.failed else ""
        raise InputError(f"--before {o.before}: no kernels measured{why}; check the photos, the reference "
                         "square (--ref-mm) or give --mm-per-px")
    after = _load_set(o.after, plan.after_kind, "after", out, o, log)

    if plan.dem_dirs:
        ds, reason = dem_mod.load_dem(o.dem), ""
    elif o.no_dem:
        ds, reason = None, "--no-dem given"
    else:
        root = Path(o.cache_dir) if o.cache_dir else dem_mod.default_cache_root()
        ds, reason = dem_mod.run_default(root, fidelity=o.fidelity or None, timeout_s=o.dem_timeout, log=log,
                                         log_file=out / "dem.log", rpm=o.rpm)
        if ds is None:
            log(f"ricemill: DEM unavailable ({reason}); judging from the photos only")

    log("ricemill: computing the evidence")
    exp = plan.experiment
    size_in = ev_mod.SizeInputs(before.sizes_mm, after.sizes_mm, before.widths_mm, o.n_boot, o.seed,
                                after_width_mm=after.widths_mm)
    size_ev, internals = ev_mod.size_evidence(size_in)
    dem_info, arch, wear_in = dem_evidence(ds, reason, exp, o.seed)
    prediction = None
    if wear_in is not None and "median_shift" in size_ev:
        wear_in.geometry = o.wear_geometry or ("dem" if wear_in.profile is not None else "uniform")
        prediction = ev_mod.prediction_evidence(size_ev, internals, size_in, wear_in)
    elif dem_info.get("available") and not dem_info.get("assessed", True):
        prediction = {"available": False, "reason": f"not assessed ({dem_info['not_assessed_reason']})"}
    failed = {"before": before.failed, "after": after.failed}
    verdict = verdict_mod.decide(size_ev, images_failed=failed, dem=dem_info, archard=arch, prediction=prediction)

    inputs = _inputs_table(o, plan, before, after, ds, dem_info, exp)
    from .report import build
    paths = build.write_report(out, o=o, verdict=verdict, size_ev=size_ev, before=before, after=after,
                               ds=ds, dem_info=dem_info, arch=arch, prediction=prediction, exp=exp,
                               inputs=inputs, versions=_versions())
    doc = verdict.to_dict()
    doc.update({
        "evidence": ev_mod.jsonable({
            "sizes": size_ev, "dem": dem_info, "archard": arch,
            "prediction": _strip_sizes(prediction)}),
        "inputs": ev_mod.jsonable(inputs),
        "versions": _versions(),
        "thresholds": {k: getattr(verdict_mod, k) for k in dir(verdict_mod) if k.isupper() and k != "RULE_IDS"
                       and isinstance(getattr(verdict_mod, k), (int, float, tuple))},
        "generated_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "seconds": round(time.time() - t0, 1),
        "report": "report.html",
        "figures": [p.name for p in paths["figures"]],
    })
    doc = ev_mod.jsonable(doc)
    (out / "verdict.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    paths["verdict"] = out / "verdict.json"
    log(f"ricemill: {verdict.dominant_mechanism} -> {paths['report']} ({time.time() - t0:.0f} s)")
    return {"verdict": doc, "paths": paths}


def _strip_sizes(pred):
    """The prediction without its arrays of predicted sizes (at any depth), for verdict.json."""
    if isinstance(pred, dict):
        return {k: _strip_sizes(v) for k, v in pred.items() if k != "sizes_mm"}
    return pred


def _geometry_row(o, dem_info) -> str:
    g = o.wear_geometry
    if g is None:
        g = "dem" if dem_info.get("wear_profile") else "uniform"
        how = "default: the DEM's wear profile" if g == "dem" else "default without a DEM wear profile"
    else:
        how = "--wear-geometry"
    return f"{g} ({how}): {wear_mod.DESCRIPTION[g]}; uniform and tips shown beside it"


def _inputs_table(o, plan, before, after, ds, dem_info, exp) -> list:
    rows = [
        ("photos", "before", f"{o.before} ({'ricepsd output' if before.kind == 'table' else 'photos'})"),
        ("photos", "after", f"{o.after} ({'ricepsd output' if after.kind == 'table' else 'photos'})"),
        ("photos", "images before / after", f"{before.n_images} / {after.n_images}"),
        ("photos", "kernels before / after", f"{len(before.kernels)} / {len(after.kernels)}"),
        ("photos", "failed images before / after", f"{len(before.failed)} / {len(after.failed)}"),
        ("photos", "size metric", f"{o.metric} ({photo_mod.METRIC_COLUMN[o.metric]})"),
        ("photos", "reference square side", f"{o.ref_mm:g} mm"),
        ("photos", "mm per pixel", "from the reference square" if o.mm_per_px is None else f"{o.mm_per_px:g}"),
        ("photos", "PSD bin width", f"{o.bin_mm:g} mm"),
        ("experiment", "sample mass", f"{exp.sample_mass_g:g} g"),
        ("experiment", "milling time", f"{exp.milling_time_s:g} s"),
        ("experiment", "mass removed", f"{exp.mass_removed_g:.3g} g ± {exp.mass_sd_g:g} g ({exp.source}; "
                                       f"milling degree {exp.milling_degree_pct:.3g} %)"),
        ("experiment", "measured abrasion rate", f"{exp.rate_g_s:.4g} ± {exp.rate_sd_g_s:.2g} g/s"),
        ("experiment", "shaft speed", f"{exp.rpm:g} rpm"),
        ("evidence", "bootstrap", f"{o.n_boot} resamples over kernels, seed {o.seed}"),
        ("evidence", "wear geometry", _geometry_row(o, dem_info)),
        ("evidence", "broken kernel", f"shorter than {ev_mod.BROKEN_FRACTION:g} x the set's main mode"),
    ]
    if ds is None:
        rows.append(("DEM", "status", f"unavailable: {dem_info.get('reason')}"))
    else:
        rows.append(("DEM", "source", ds.source))
        for r in ds.runs:
            s = r.summary
            rows.append(("DEM", f"run {r.rpm:g} rpm",
                         f"{r.path}; format {s.get('format_version')}, ricemill {s.get('ricemill_version')}, "
                         f"scene {s.get('scene')}, {s.get('n_particles')} particles, simulated "
                         f"{s.get('simulated_s')} s, steady from {s.get('steady_state_s')} s"
                         f"{' (steady state NOT reached)' if s.get('steady_state_reached') is False else ''}, "
                         f"dt {s.get('dt')} s, K {r.k_archard:g}"))
        rows.append(("DEM", "rate at the experiment's speed", dem_info.get("rate_how")))
    return [{"group": g, "name": n, "value": v} for g, n, v in rows]
