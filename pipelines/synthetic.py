"""Inputs with known answers: kernel tables and DEM folders built from chosen numbers.

For the tests, the browser check and anyone who wants to see what the report
says for a known case.  The folders have the layout of docs/contracts.md
(``ricepsd measure`` output; ``ricedem simulate`` run folder; ``ricedem sweep``
folder), so they exercise the same readers as real data.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

RHO_RICE = 1550.0
SEED_P1, SEED_P2 = 2.147e-4, -0.1077    # the seed's Eq. (7), g/s per rpm and g/s


def whole_kernels(n: int, mean_mm: float = 6.4, sd_mm: float = 0.35, aspect: float = 2.2 / 6.6,
                  seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    major = np.clip(rng.normal(mean_mm, sd_mm, n), 0.5 * mean_mm, None)
    minor = major * np.clip(rng.normal(aspect, 0.02, n), 0.2, 0.6)
    return _table(major, minor, rng)


def abraded(before: pd.DataFrame, shift_mm: float = 0.4, sd_mm: float = 0.05, seed: int = 1,
            n: int | None = None) -> pd.DataFrame:
    """A fresh draw shaped like ``before`` with every length reduced by ``shift_mm`` (no breakage)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(before), n or len(before))
    major = before["major_mm"].to_numpy()[idx] - shift_mm + rng.normal(0, sd_mm, idx.size)
    minor = np.minimum(before["minor_mm"].to_numpy()[idx] - 0.3 * shift_mm, major)
    return _table(major, minor, rng)


def fragmented(before: pd.DataFrame, broken_share: float = 0.25, shift_mm: float = 0.1,
               seed: int = 2) -> pd.DataFrame:
    """Like :func:`abraded` but ``broken_share`` of the kernels break in two (cut at 30-70 %)."""
    rng = np.random.default_rng(seed)
    base = abraded(before, shift_mm, seed=seed)
    major = base["major_mm"].to_numpy()
    minor = base["minor_mm"].to_numpy()
    brk = rng.random(major.size) < broken_share
    cut = rng.uniform(0.3, 0.7, brk.sum())
    pieces = np.concatenate([major[~brk], major[brk] * cut, major[brk] * (1 - cut)])
    widths = np.concatenate([minor[~brk], minor[brk], minor[brk]])
    return _table(pieces, np.minimum(widths, pieces), rng)


def _table(major, minor, rng) -> pd.DataFrame:
    n = len(major)
    img = [f"photo_{i % 4 + 1}.png" for i in range(n)]
    return pd.DataFrame({
        "image": img, "kernel_id": np.arange(1, n + 1), "x_px": rng.uniform(0, 3000, n),
        "y_px": rng.uniform(0, 2000, n), "major_mm": major, "minor_mm": minor,
        "feret_mm": major * 1.01, "area_mm2": np.pi / 4 * major * minor, "aspect": major / minor,
        "solidity": np.full(n, 0.97), "split": np.zeros(n, dtype=bool)})


def write_kernel_folder(folder: Path, kernels: pd.DataFrame, failed_images: int = 0) -> Path:
    """A ``ricepsd measure``-shaped folder (kernels.csv, images.csv, summary.json)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    kernels.to_csv(folder / "kernels.csv", index=False)
    names = sorted(set(kernels["image"])) if len(kernels) else ["photo_1.png"]
    rows = [{"image": n, "status": "ok", "error": "", "mm_per_px": 0.05, "ref_side_px": 300,
             "n_kernels": int((kernels["image"] == n).sum()) if len(kernels) else 0, "n_edge": 0,
             "n_debris": 0, "seconds": 0.1} for n in names]
    rows += [{"image": f"bad_{i}.png", "status": "error", "error": "no reference square found",
              "mm_per_px": None, "ref_side_px": None, "n_kernels": 0, "n_edge": 0, "n_debris": 0,
              "seconds": 0.1} for i in range(failed_images)]
    pd.DataFrame(rows).to_csv(folder / "images.csv", index=False)
    s = kernels["major_mm"].to_numpy() if len(kernels) else np.array([])
    summary = {"n_kernels": int(s.size), "metric": "major", "images_ok": len(names),
               "images_failed": failed_images, "synthetic": True}
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    return folder


def seed_rate(rpm: float) -> float:
    return SEED_P1 * rpm + SEED_P2


def write_dem_run(folder: Path, rpm: float = 1400.0, total_g_s: float | None = None, *,
                  n_grains: int = 2000, fast_share: float = 0.0, rel_err: float = 0.05,
                  format_version=1, seed: int = 0, fidelity: str | None = "paper",
                  purpose: str | None = "reference", steady_reached: bool = True,
                  profile_share=None, spread_cv_60s: float | None = None) -> Path:
    """A ``ricedem simulate``-shaped run folder whose numbers are chosen, not simulated.

    ``total_g_s`` defaults to the seed's Eq. (7) at ``rpm``; ``fast_share`` is
    the share of sampled contacts above the 10 m/s breakage speed.
    ``profile_share`` (5 numbers) writes ``wear_profile.csv`` for a five-sphere
    grain with that share of the wear per sphere; ``spread_cv_60s`` writes a
    ``grain_wear_circulation`` block (uncorrelated chunks) whose per-grain
    wear over 60 s has that coefficient of variation.
    """
    rng = np.random.default_rng(seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    total = seed_rate(rpm) if total_g_s is None else float(total_g_s)
    split = {"pp": 0.55, "pr": 0.15, "ps": 0.30}
    rate = {"total": total, **{k: total * f for k, f in split.items()}}
    n_sampled = 200_000
    summary = {
        "format_version": format_version, "ricemill_version": "synthetic", "scene": "vertical-mill",
        "rpm": rpm, "dt": 1.5e-5, "steps": 1000, "simulated_s": 4.0, "wall_s": 1.0,
        "particle_steps_per_s": 1e6, "n_particles": n_grains, "n_spheres": 5 * n_grains,
        "steady_state_s": 3.0, "abrasion_rate_g_s": rate,
        "abrasion_rate_err_g_s": {k: v * rel_err for k, v in rate.items()},
        "share_contacts_above_breakage": fast_share, "n_contacts_sampled": n_sampled,
        "constants": {"archard_K": 0.04, "hardness_Pa": 50e6, "grain_density_kg_m3": RHO_RICE,
                      "breakage_speed_m_s": 10.0}, "synthetic": True,
        "fidelity": fidelity, "fidelity_purpose": purpose, "steady_state_reached": steady_reached,
        "averaging": {"t_from_s": 3.0, "t_to_s": 4.0, "n_samples": 1000, "n_blocks": 10}, "threads": 2,
    }
    vol_total = total / (RHO_RICE * 1e3)              # m3/s
    if spread_cv_60s is not None:
        chunk = 0.015
        m = vol_total / n_grains * chunk
        n = 60.0 / chunk
        summary["grain_wear_circulation"] = {
            "chunk_s": chunk, "n_chunks": 66, "n_grains": n_grains, "mean_volume_per_chunk_m3": m,
            "autocov_m6": [spread_cv_60s ** 2 * n * m * m] + [0.0] * 33, "tail_amplitude_m6": 0.0,
            "tail_time_s": 0.1, "chamber_fraction": 0.25, "mean_chamber_time_per_pass_s": 0.5,
            "passes_per_grain_per_s": 0.5, "method": "synthetic"}
    regions = np.arange(1, 9)
    s = rpm / 1400.0
    rows = []
    for ct, fn0, ds0, cn0 in (("pp", 0.08, 2e-4, 900), ("pr", 0.16, 3e-4, 60), ("ps", 0.10, 2.5e-4, 250)):
        decay = np.exp(-(regions - 1) / (2.0 if ct == "pr" else 5.0))
        cn = cn0 * (0.5 + 0.5 * decay) * (s if ct == "pp" else 1.0)
        rr = rate[ct] * decay / decay.sum()
        for r, f, d, c, a in zip(regions, fn0 * s * (0.4 + 0.6 * decay), ds0 * (0.5 + 0.5 * decay), cn, rr):
            rows.append({"region": r, "contact_type": ct, "contact_number": c, "mean_normal_force_N": f,
                         "mean_sliding_distance_m": d, "abrasion_rate_g_s": a})
    reg = pd.DataFrame(rows)
    reg.to_csv(folder / "regions.csv", index=False)
    err = reg[["region", "contact_type"]].copy()
    for col in ("contact_number", "mean_normal_force_N", "mean_sliding_distance_m", "abrasion_rate_g_s"):
        err[f"{col}_err"] = reg[col] * rel_err
    err.to_csv(folder / "regions_err.csv", index=False)
    pd.DataFrame({"region": regions, "porosity": 0.45 + 0.04 * (regions - 1) / s ** 0.2}).to_csv(
        folder / "porosity.csv", index=False)
    t = np.linspace(0, 4, 81)
    pd.DataFrame({"t": t, "mean_speed_m_s": 0.6 * s * (1 - np.exp(-t / 0.7)) + rng.normal(0, 0.01, t.size),
                  "n_contacts": (8000 * (1 - np.exp(-t / 0.5))).astype(int)}).to_csv(
        folder / "timeseries.csv", index=False)
    v = np.linspace(0.005, 12, 1200)
    dens = v / 0.2 ** 2 * np.exp(-v / 0.2)            # gamma(2) peaked at 0.2 m/s
    if fast_share > 0:
        dens = (1 - fast_share) * dens + fast_share * np.where(v > 10, 1 / 2.0, 0.0)
    pd.DataFrame({"v_m_s": v, "density": dens}).to_csv(folder / "velocity_pdf.csv", index=False)
    g = rng.gamma(2.0, 1.0, n_grains)
    pd.DataFrame({"grain": np.arange(n_grains), "volume_rate_m3_s": g / g.sum() * vol_total}).to_csv(
        folder / "grain_wear.csv", index=False)
    if profile_share is not None:
        sh = np.asarray(profile_share, float)
        seg = np.array([[-1, -0.6], [-0.6, -0.2], [-0.2, 0.2], [0.2, 0.6], [0.6, 1.0]])
        v = sh / sh.sum() * vol_total
        pd.DataFrame({"slot": np.arange(5), "axial_m": [-2.64e-3, -1.32e-3, 0.0, 1.32e-3, 2.64e-3],
                      "axial_rel": [-0.8, -0.4, 0.0, 0.4, 0.8], "sphere_radius_m": [0.66e-3, 1.0e-3, 1.1e-3,
                                                                                   1.0e-3, 0.66e-3],
                      "segment_lo_rel": seg[:, 0], "segment_hi_rel": seg[:, 1], "pp_m3_s": 0.6 * v,
                      "pr_m3_s": 0.1 * v, "ps_m3_s": 0.3 * v, "total_m3_s": v, "share": sh / sh.sum()}).to_csv(
            folder / "wear_profile.csv", index=False)
        summary["wear_profile"] = {"n_slots": 5, "share": {"all": (sh / sh.sum()).tolist()},
                                   "end_share": {"all": float((sh[0] + sh[-1]) / sh.sum())}}
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    pd.DataFrame({"id": np.arange(n_grains), **{k: rng.normal(0, 0.01, n_grains) for k in
                                                ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")}}).to_csv(
        folder / "particles_final.csv", index=False)
    return folder


def write_dem_sweep(folder: Path, rpms=(700.0, 1050.0, 1400.0), **kw) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rates = []
    for i, r in enumerate(rpms):
        write_dem_run(folder / f"rpm{float(r):g}", r, seed=i, **kw)
        rates.append(seed_rate(r))
    x, y = np.asarray(rpms, float), np.asarray(rates)
    p1, p2 = np.polyfit(x, y, 1)
    from ricedem.mill.sweep import write_comparison      # the tables and scorecard `ricedem sweep` writes
    fit = {"p1": float(p1), "p2": float(p2), "r2": 1.0, "p1_err": abs(float(p1)) * 0.02}
    comp = write_comparison(folder, [folder / f"rpm{float(r):g}" for r in rpms], list(rpms), fit, figures=False)
    (folder / "sweep.json").write_text(json.dumps(
        {"format_version": 1, "rpm": list(rpms), "abrasion_rate_g_s": rates, "p1": p1, "p2": p2, "r2": 1.0,
         "comparison": comp}, indent=1, default=float))
    return folder
