"""Write the mill's result tables (docs/contracts.md names and columns).

Only this module knows about files; it takes the plain dict of
:meth:`ricedem.stats.ContactStatistics.result` plus the time series.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ricemill.jsonutil import to_jsonable

from ricedem import contract
from ricedem.stats import TYPE_NAMES

# the contracted columns, then the sliding distance over a contact's whole life and its duration
LIFE_COLUMNS = ["lifetime_sliding_distance_m", "contact_lifetime_s"]
REGIONS_COLUMNS = list(contract.RUN_FILES["regions.csv"]) + LIFE_COLUMNS
REGIONS_ERR_COLUMNS = list(contract.OPTIONAL_FILES["regions_err.csv"]) + [c + "_err" for c in LIFE_COLUMNS]


def _fmt(x) -> str:
    x = float(x)
    if not np.isfinite(x):
        return ""          # no contact of that type in that region: empty cell
    return repr(x)


def _write(path: Path, header, rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def write_regions(out: Path, res: dict) -> None:
    """regions.csv (contracted columns) and regions_err.csv (one standard
    error per value, same keys)."""
    rows, erows = [], []
    n = len(res["contact_number"])
    for r in range(n):
        for c, name in enumerate(TYPE_NAMES):
            rows.append([r + 1, name, _fmt(res["contact_number"][r, c]),
                         _fmt(res["mean_normal_force_N"][r, c]),
                         _fmt(res["mean_sliding_distance_m"][r, c]),
                         _fmt(res["abrasion_rate_g_s"][r, c])] + [_fmt(res[k][r, c]) for k in LIFE_COLUMNS])
            erows.append([r + 1, name, _fmt(res["contact_number_err"][r, c]),
                          _fmt(res["mean_normal_force_N_err"][r, c]),
                          _fmt(res["mean_sliding_distance_m_err"][r, c]),
                          _fmt(res["abrasion_rate_g_s_err"][r, c])] + [_fmt(res[k + "_err"][r, c]) for k in LIFE_COLUMNS])
    _write(out / "regions.csv", REGIONS_COLUMNS, rows)
    _write(out / "regions_err.csv", REGIONS_ERR_COLUMNS, erows)


def write_porosity(out: Path, res: dict) -> None:
    por = res.get("porosity")
    if por is None:
        raise ValueError("write_porosity: no porosity in the result (grain positions were not sampled)")
    # the uncertainty goes to summary.json (porosity_err): the contracted columns stay exact
    _write(out / "porosity.csv", ["region", "porosity"], [[r + 1, _fmt(p)] for r, p in enumerate(por)])


def write_velocity_pdf(out: Path, res: dict) -> None:
    """velocity_pdf.csv: |vn| density of all sampled chamber contacts (`density`) and of the
    contacts on their first step (`impact_density`, the impact speeds; empty when unknown)."""
    _write(out / "velocity_pdf.csv", ["v_m_s", "density", "impact_density"],
           [[_fmt(v), _fmt(d), _fmt(i)] for v, d, i in zip(res["pdf_v_m_s"], res["pdf_density"],
                                                             res["impact_pdf_density"])])


def write_grain_wear(out: Path, res: dict) -> None:
    _write(out / "grain_wear.csv", ["grain", "volume_rate_m3_s"],
           [[i, _fmt(v)] for i, v in enumerate(res["grain_volume_rate_m3_s"])])


CONVERGENCE_COLUMNS = ["window_s", "cv_measured", "zero_share_measured", "cv_model"]
PROFILE_COLUMNS = ["slot", "axial_m", "axial_rel", "sphere_radius_m", "segment_lo_rel", "segment_hi_rel",
                   "pp_m3_s", "pr_m3_s", "ps_m3_s", "total_m3_s", "share",
                   "exact_whole_mill_pp_m3_s", "exact_whole_mill_pr_m3_s", "exact_whole_mill_ps_m3_s",
                   "exact_whole_mill_other_m3_s"]


SCREEN_COLUMNS = ["face", "strip", "corner_strip", "angle_deg", "u_lo_m", "u_hi_m", "z_lo_m", "z_hi_m", "area_m2",
                  "mean_normal_force_N", "pressure_Pa"]


def write_screen_pressure(out: Path, rows: list[dict]) -> None:
    """screen_pressure.csv (the seed's Fig. 12) and its picture screen_pressure.png."""
    _write(out / "screen_pressure.csv", SCREEN_COLUMNS,
           [[(str(r[k]).lower() if k == "corner_strip" else r[k] if k in ("face", "strip") else _fmt(r[k]))
             for k in SCREEN_COLUMNS] for r in rows])
    from .plots import screen_pressure_png
    screen_pressure_png(rows, out / "screen_pressure.png")


def write_convergence(out: Path, rows: list[dict]) -> None:
    """grain_wear_convergence.csv: the per-grain wear's spread against the window length."""
    _write(out / "grain_wear_convergence.csv", CONVERGENCE_COLUMNS,
           [[_fmt(r[k]) for k in CONVERGENCE_COLUMNS] for r in rows])


def write_profile(out: Path, rows: list[dict]) -> None:
    """wear_profile.csv: wear by slot (sphere) along the grain and contact type."""
    _write(out / "wear_profile.csv", PROFILE_COLUMNS,
           [[r[k] if k == "slot" else _fmt(r[k]) for k in PROFILE_COLUMNS] for r in rows])


def write_residence(out: Path, times_s) -> None:
    """residence_times.csv: the time in the chamber (s) of each pass completed in the averaging
    window, from the bottom of region 1 to above the last region."""
    out.mkdir(parents=True, exist_ok=True)
    _write(out / "residence_times.csv", ["residence_s"], [[_fmt(x)] for x in times_s])


def write_timeseries(out: Path, rows: list[dict]) -> None:
    if not rows:
        raise ValueError("write_timeseries: no rows")
    header = list(rows[0])
    _write(out / "timeseries.csv", header, [[_fmt(r[k]) if k != "phase" else r[k] for k in header] for r in rows])


def mill_summary(res: dict, steady: dict, extra: dict | None = None) -> dict:
    """The mill's part of summary.json (JSON-ready)."""
    d = {
        contract.RATE: {"total": res["total_g_s"], **res["by_type_g_s"]},
        contract.RATE_ERR: {"total": res["total_g_s_err"], **res["by_type_g_s_err"]},
        "abrasion_rate_per_region_g_s": [float(x) for x in res["per_region_g_s"]],
        "abrasion_rate_per_region_err_g_s": [float(x) for x in res["per_region_g_s_err"]],
        "abrasion_rate_whole_mill_g_s": res["whole_mill_g_s"],
        "abrasion_rate_whole_mill_err_g_s": res["whole_mill_g_s_err"],
        "averaging": {"t_from_s": res["t_first"], "t_to_s": res["t_last"], "n_samples": res["n_samples"],
                      "n_blocks": res["n_blocks"]},
        contract.SHARE_ABOVE_BREAKAGE: res["share_above_breakage"],
        "breakage_speed_m_s": res["breakage_speed_m_s"],
        contract.CONSTANTS: contract.constants(res["archard_K"], res["hardness_Pa"],
                                               res["grain_density_kg_m3"], res["breakage_speed_m_s"]),
        "vn_mode_m_s": res["vn_mode_m_s"],
        "vn_mean_m_s": res["vn_mean_m_s"],
        contract.N_CONTACTS_SAMPLED: res["n_contacts_sampled"],
        contract.IMPACT_SHARE_ABOVE_BREAKAGE: res["impact_share_above_breakage"],
        contract.N_IMPACTS_SAMPLED: res["n_impacts_sampled"],
        "impact_vn_mean_m_s": res["impact_vn_mean_m_s"],
        **steady,
    }
    if "porosity" in res:
        d["porosity"] = [float(x) for x in res["porosity"]]
        d["porosity_err"] = [float(x) for x in res["porosity_err"]]
    if extra:
        d.update(extra)
    return to_jsonable(d)


def write_all(out: Path, res: dict, timeseries: list[dict], summary: dict, *,
              convergence: list[dict] | None = None, profile: list[dict] | None = None,
              screen: list[dict] | None = None) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_regions(out, res)
    if "porosity" in res:
        write_porosity(out, res)
    write_velocity_pdf(out, res)
    write_grain_wear(out, res)
    write_timeseries(out, timeseries)
    if convergence:
        write_convergence(out, convergence)
    if profile:
        write_profile(out, profile)
    if screen:
        write_screen_pressure(out, screen)
    (out / "mill_summary.json").write_text(json.dumps(summary, indent=2))
