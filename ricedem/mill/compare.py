"""The seed's DEM findings against a speed sweep: per-speed tables and the findings scorecard.

Pure computation on the runs' tables (`SpeedRun`: one run folder's regions, their standard
errors, porosity and summary, read by ricedem/mill/sweep.py). `speed_table` lays the seed's
Figs. 8, 10, 11 and 13 out against speed (one row per speed, region and contact type);
`mill_table` the whole-mill figures per speed (abrasion rate, shaft power, flow, impacts);
`scorecard` checks every qualitative claim of the seed's sections 5.1-5.2 on them.

A claim is decided by a slope or a difference and its standard error (from the runs'
block-average errors): "holds" when the sign is the claimed one by more than Z = 2 standard
errors (or a stated ratio test passes), "does not hold" when it is the other sign by more
than Z, "not decided" in between, and "not measurable" when the runs lack what it needs
(one speed only, no porosity, no error estimates). The thresholds are ours; each row says
what decided it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ricedem.stats.fit import fit_line

Z = 2.0
QUANTITIES = ("contact_number", "mean_normal_force_N", "mean_sliding_distance_m", "abrasion_rate_g_s",
              "lifetime_sliding_distance_m")
TYPES = ("pp", "pr", "ps")


@dataclass
class SpeedRun:
    rpm: float
    regions: pd.DataFrame                 # regions.csv
    regions_err: pd.DataFrame | None      # regions_err.csv
    porosity: pd.DataFrame | None         # porosity.csv
    summary: dict = field(default_factory=dict)


def speed_table(runs: list[SpeedRun]) -> pd.DataFrame:
    """rpm, region, contact_type, and each quantity with its standard error (`<q>_err`)."""
    rows = []
    for r in sorted(runs, key=lambda r: r.rpm):
        reg = r.regions.copy()
        if r.regions_err is not None:
            reg = reg.merge(r.regions_err, on=["region", "contact_type"], how="left")
        for q in QUANTITIES:
            for c in (q, f"{q}_err"):
                if c not in reg:          # a run folder without the lifetime columns
                    reg[c] = np.nan
        if r.porosity is not None:
            reg = reg.merge(r.porosity, on="region", how="left")
        else:
            reg["porosity"] = np.nan
        pe = r.summary.get("porosity_err")          # one standard error per region (summary.json)
        reg["porosity_err"] = (reg["region"].map(lambda k: pe[k - 1] if 0 < k <= len(pe) and pe[k - 1] is not None
                                                 else np.nan) if isinstance(pe, list) else np.nan)
        reg.insert(0, "rpm", r.rpm)
        rows.append(reg)
    cols = (["rpm", "region", "contact_type"] + [c for q in QUANTITIES for c in (q, f"{q}_err")]
            + ["porosity", "porosity_err"])
    return pd.concat(rows, ignore_index=True)[cols]


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return math.nan
        d = d[k]
    return float(d) if isinstance(d, (int, float)) and d is not None else math.nan


def mill_table(runs: list[SpeedRun]) -> pd.DataFrame:
    """One row per speed: abrasion rate by type, shaft power, torque, chamber flow and time per
    pass, impact and contact shares above the breakage speed, screen pressure ratios."""
    rows = []
    for r in sorted(runs, key=lambda r: r.rpm):
        s = r.summary
        row = {"rpm": r.rpm}
        for k in ("total", "pp", "pr", "ps"):
            row[f"Ar_{k}_g_s"] = _get(s, "abrasion_rate_g_s", k)
            row[f"Ar_{k}_err_g_s"] = _get(s, "abrasion_rate_err_g_s", k)
        row["shaft_power_W"] = _get(s, "shaft_power_W", "total")
        row["shaft_power_err_W"] = _get(s, "shaft_power_err_W", "total")
        row["shaft_torque_N_m"] = _get(s, "shaft_torque_N_m", "total")
        row["mass_flow_g_s"] = _get(s, "grain_wear_circulation", "mass_flow_g_s")
        row["mean_chamber_time_per_pass_s"] = _get(s, "grain_wear_circulation", "mean_chamber_time_per_pass_s")
        row["residence_mean_s"] = _get(s, "residence", "mean_s")
        row["residence_median_s"] = _get(s, "residence", "median_s")
        row["residence_p90_s"] = _get(s, "residence", "p90_s")
        row["n_passes"] = _get(s, "residence", "n_passes")
        row["impact_share_above_breakage"] = _get(s, "impact_share_above_breakage")
        row["n_impacts_sampled"] = _get(s, "n_impacts_sampled")
        row["impact_vn_mean_m_s"] = _get(s, "impact_vn_mean_m_s")
        row["contact_share_above_breakage"] = _get(s, "share_contacts_above_breakage")
        row["screen_lower_over_upper"] = _get(s, "screen_pressure", "lower_over_upper_half")
        row["screen_corner_over_mid_face"] = _get(s, "screen_pressure", "corner_over_mid_face")
        rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ the decisions
def _verdict(value: float, err: float, sign: int = 1) -> str:
    if not math.isfinite(value):
        return "not measurable"
    if not math.isfinite(err) or err <= 0:
        return "not measurable"
    z = sign * value / err
    return "holds" if z > Z else ("does not hold" if z < -Z else "not decided")


def _series(tab, rpm, ctype, q, regions=None):
    t = tab[(tab.rpm == rpm) & (tab.contact_type == ctype)].sort_values("region")
    if regions is not None:
        t = t[t.region.isin(regions)]
    return t.region.to_numpy(float), t[q].to_numpy(float), t[f"{q}_err"].to_numpy(float)


def _slope(x, y, e):
    ok = np.isfinite(y)
    if ok.sum() < 3:
        return math.nan, math.nan
    sig = e[ok] if np.all(np.isfinite(e[ok]) & (e[ok] > 0)) else None
    f = fit_line(x[ok], y[ok], sig)
    return f.p1, f.p1_err


def _mean(y, e):
    ok = np.isfinite(y)
    if not ok.any():
        return math.nan, math.nan
    err = math.sqrt(float(np.sum(e[ok] ** 2))) / ok.sum() if np.all(np.isfinite(e[ok])) else math.nan
    return float(np.mean(y[ok])), err


def _fmt(x, e=None, unit=""):
    if not math.isfinite(x):
        return "n/a"
    s = f"{x:.3g}"
    if e is not None and math.isfinite(e):
        s += f" ± {e:.2g}"
    return s + (f" {unit}" if unit else "")


def _every_speed(rpms, per_speed):
    """Combine one (verdict, text) per speed: holds only if it holds at every speed."""
    vs = [per_speed(r) for r in rpms]
    texts = "; ".join(f"{r:g} rpm: {t}" for r, (_, t) in zip(rpms, vs))
    kinds = [v for v, _ in vs]
    if "does not hold" in kinds:
        return "does not hold", texts
    if all(k == "holds" for k in kinds):
        return "holds", texts
    if all(k == "not measurable" for k in kinds):
        return "not measurable", texts
    return "not decided", texts


def scorecard(tab: pd.DataFrame, mill: pd.DataFrame, fit: dict | None = None) -> list[dict]:
    """Every qualitative DEM claim of the seed's sections 5.1-5.2, checked on the sweep."""
    rpms = sorted(tab.rpm.unique().tolist())
    lo_r, hi_r = (rpms[0], rpms[-1]) if len(rpms) > 1 else (None, None)
    out = []

    def add(claim, source, verdict, ours, rule):
        out.append({"claim": claim, "seed": source, "ours": ours, "verdict": verdict, "decided_by": rule})

    def trend(ctype, q, sign, regions=None):
        def one(r):
            s, e = _slope(*_series(tab, r, ctype, q, regions))
            return _verdict(s, e, sign), f"slope {_fmt(s, e)} per region"
        return _every_speed(rpms, one)

    def with_speed(ctype, q):
        if lo_r is None:
            return "not measurable", "one speed only"
        a, ea = _mean(*_series(tab, hi_r, ctype, q)[1:])
        b, eb = _mean(*_series(tab, lo_r, ctype, q)[1:])
        d, e = a - b, math.hypot(ea, eb)
        return _verdict(d, e), f"{lo_r:g} rpm {_fmt(b)}, {hi_r:g} rpm {_fmt(a)}: difference {_fmt(d, e)}"

    v, t = trend("pp", "mean_normal_force_N", -1)
    add("pp normal force per contact falls from region 1 to 8", "5.1.1, Fig. 8", v, t, "weighted slope over regions < 0 by > 2 SE, at every speed")
    v, t = with_speed("pp", "mean_normal_force_N")
    add("pp normal force per contact rises from the lowest to the highest speed", "5.1.1, Fig. 8", v, t, "region-mean difference > 0 by > 2 SE")
    life = bool(np.all(np.isfinite(tab[tab.contact_type == "pp"]["lifetime_sliding_distance_m"])))
    q = "lifetime_sliding_distance_m" if life else "mean_sliding_distance_m"
    v, t = trend("pp", q, -1)
    add("pp sliding distance per contact falls from region 1 to 8", "5.1.1, Fig. 8", v, t,
        "weighted slope < 0 by > 2 SE, at every speed, of the sliding distance "
        + ("over a contact's life" if life else "per contact and step (the runs have no lifetime column)"))

    def porosity_one(r):
        x, y, _ = _series(tab, r, "pp", "porosity")
        ok = np.isfinite(y)
        if ok.sum() < 3:
            return "not measurable", "no porosity"
        f = fit_line(x[ok], y[ok])
        lin = f.r2 >= 0.9
        v = _verdict(f.p1, f.p1_err)
        if v == "holds" and not lin:
            v = "does not hold"
        return v, f"slope {_fmt(f.p1, f.p1_err)} per region, R^2 {f.r2:.3f}"
    v, t = _every_speed(rpms, porosity_one)
    add("porosity rises linearly with height", "5.1.1, Fig. 9", v, t, "slope > 0 by > 2 SE (residual errors) and R^2 >= 0.9")

    def pr_drop(r):
        _, y, e = _series(tab, r, "pr", "mean_normal_force_N")
        if len(y) < 8 or not np.all(np.isfinite(y[:8])):
            return "not measurable", "pr force missing in some region"
        first, rest = y[0] - y[2], np.ptp(y[2:8])
        ef = math.hypot(e[0], e[2]) if np.isfinite(e[0]) and np.isfinite(e[2]) else math.nan
        v = _verdict(first, ef)
        if v == "holds" and not first > 2 * rest:
            v = "does not hold"
        return v, f"fall over regions 1-3 {_fmt(first, ef)} N, spread over 3-8 {_fmt(rest)} N"
    v, t = _every_speed(rpms, pr_drop)
    add("pr normal force falls sharply over regions 1-2, then levels off", "5.1.2, Fig. 10", v, t,
        "F(1) - F(3) > 0 by > 2 SE and > 2 x the range of F over regions 3-8")
    v, t = with_speed("pr", "mean_normal_force_N")
    add("pr normal force per contact rises with speed", "5.1.2, Fig. 10", v, t, "region-mean difference > 0 by > 2 SE")

    def pr_twice(r):
        a, _ = _mean(*_series(tab, r, "pr", "mean_normal_force_N")[1:])
        b, _ = _mean(*_series(tab, r, "pp", "mean_normal_force_N")[1:])
        q = a / b if b else math.nan
        if not math.isfinite(q):
            return "not measurable", "n/a"
        return ("holds" if 1.5 <= q <= 2.5 else "does not hold"), f"pr/pp {q:.2f}"
    v, t = _every_speed(rpms, pr_twice)
    add("pr normal force per contact is about twice the pp one", "5.1.2, Fig. 10", v, t, "region-mean ratio in [1.5, 2.5]")

    def ps_shape(r):
        s1, e1 = _slope(*_series(tab, r, "ps", "mean_normal_force_N", regions=[1, 2, 3, 4]))
        s2, e2 = _slope(*_series(tab, r, "ps", "mean_normal_force_N", regions=[5, 6, 7, 8]))
        v1 = _verdict(s1, e1, -1)
        flat = math.isfinite(s2) and math.isfinite(e2) and abs(s2) <= Z * e2
        v = v1 if v1 != "holds" else ("holds" if flat else "does not hold")
        return v, f"slope regions 1-4 {_fmt(s1, e1)}, 5-8 {_fmt(s2, e2)} N per region"
    v, t = _every_speed(rpms, ps_shape)
    add("ps normal force falls in the lower half and is flat above", "5.1.3, Fig. 11", v, t,
        "slope over regions 1-4 < 0 by > 2 SE and over 5-8 within 2 SE of 0")

    def order(r):
        n = {c: np.nansum(_series(tab, r, c, "contact_number")[1]) for c in TYPES}
        ok = n["pp"] > n["ps"] > n["pr"]
        return ("holds" if ok else "does not hold"), f"pp {n['pp']:.0f}, ps {n['ps']:.0f}, pr {n['pr']:.0f}"
    v, t = _every_speed(rpms, order)
    add("pp contacts outnumber ps, which outnumber pr", "5.1.4, Fig. 13", v, t, "contact numbers summed over the regions")

    def pp_falls_most(r):
        rel = {}
        for c in TYPES:
            _, y, _ = _series(tab, r, c, "contact_number")
            rel[c] = (y[0] - y[-1]) / y[0] if len(y) and y[0] > 0 else math.nan
        if not all(math.isfinite(x) for x in rel.values()):
            return "not measurable", "n/a"
        ok = rel["pp"] > rel["ps"] and rel["pp"] > rel["pr"]
        return ("holds" if ok else "does not hold"), ", ".join(f"{c} {100 * rel[c]:.0f} %" for c in TYPES)
    v, t = _every_speed(rpms, pp_falls_most)
    add("the pp contact number falls from region 1 to 8 more than ps and pr do", "5.1.4, Fig. 13", v, t,
        "relative fall (region 1 - region 8) / region 1")

    def pr_flat(r):
        _, y, _ = _series(tab, r, "pr", "contact_number")
        if len(y) < 2 or not np.all(np.isfinite(y)) or y.mean() <= 0:
            return "not measurable", "n/a"
        cv = float(np.std(y) / np.mean(y))
        return ("holds" if cv <= 0.25 else "does not hold"), f"CV over regions {cv:.2f}"
    v, t = _every_speed(rpms, pr_flat)
    add("the pr contact number hardly changes over the regions", "5.1.4, Fig. 13", v, t, "coefficient of variation over regions <= 0.25")

    def speed_effect(c, regions):
        if lo_r is None:
            return math.nan
        a = np.nansum(_series(tab, hi_r, c, "contact_number", regions)[1])
        b = np.nansum(_series(tab, lo_r, c, "contact_number", regions)[1])
        return abs(a - b) / b if b > 0 else math.nan
    if lo_r is None:
        add("speed changes the pp contact number strongly in the lower part, pr and ps weakly",
            "5.1.4, Fig. 13", "not measurable", "one speed only", "")
    else:
        low, pr_, ps_ = speed_effect("pp", [1, 2, 3, 4]), speed_effect("pr", None), speed_effect("ps", None)
        ok = low > pr_ and low > ps_ and pr_ < 0.2 and ps_ < 0.2
        add("speed changes the pp contact number strongly in the lower part, pr and ps weakly", "5.1.4, Fig. 13",
            "holds" if ok else "does not hold",
            f"relative change {lo_r:g} -> {hi_r:g} rpm: pp regions 1-4 {100 * low:.0f} %, pr {100 * pr_:.0f} %, ps {100 * ps_:.0f} %",
            "pp (regions 1-4) change larger than pr and ps, and pr, ps below 20 %")

    def pp_vs_geometry(r):
        m = mill[mill.rpm == r].iloc[0]
        geo = m["Ar_pr_g_s"] + m["Ar_ps_g_s"]
        q = m["Ar_pp_g_s"] / geo if geo > 0 else math.nan
        if not math.isfinite(q):
            return "not measurable", "n/a"
        return ("holds" if 1.0 < q <= 1.5 else "does not hold"), f"pp / (pr + ps) {q:.2f}"
    v, t = _every_speed(rpms, pp_vs_geometry)
    add("pp abrasion is a little higher than particle-geometry abrasion", "5.2, Fig. 14", v, t, "ratio in (1, 1.5]")

    if fit and "p1" in fit:
        v = _verdict(fit["p1"], fit.get("p1_err", math.nan))
        add("the abrasion rate rises linearly with speed (Eq. 7)", "5.2, Eq. 7", v,
            f"p1 {_fmt(fit['p1'], fit.get('p1_err'))} g/s per rpm (seed 2.147e-4), R^2 {fit.get('r2', math.nan):.3f} (seed 0.973)",
            "p1 > 0 by > 2 SE")
    else:
        add("the abrasion rate rises linearly with speed (Eq. 7)", "5.2, Eq. 7", "not measurable", "one speed only", "")
    if len(rpms) >= 3:
        m = mill.sort_values("rpm")
        a, e = m["Ar_total_g_s"].to_numpy(float), m["Ar_total_err_g_s"].to_numpy(float)
        x = m["rpm"].to_numpy(float)
        s_lo = (a[1] - a[0]) / (x[1] - x[0])
        s_hi = (a[-1] - a[-2]) / (x[-1] - x[-2])
        d = s_hi - s_lo
        err = math.sqrt((e[-1] ** 2 + e[-2] ** 2) / (x[-1] - x[-2]) ** 2 + (e[1] ** 2 + e[0] ** 2) / (x[1] - x[0]) ** 2)
        add("the rate rises faster from 1050 to 1400 rpm than from 700 to 1050 rpm", "5.2, Fig. 14",
            _verdict(d, err), f"slopes {s_lo:.3g} and {s_hi:.3g} g/s per rpm: difference {_fmt(d, err)}",
            "upper-range slope minus lower-range slope > 0 by > 2 SE")
    else:
        add("the rate rises faster from 1050 to 1400 rpm than from 700 to 1050 rpm", "5.2, Fig. 14",
            "not measurable", "fewer than three speeds", "")

    def screen(col, claim):
        vals = mill[col].to_numpy(float)
        if not np.all(np.isfinite(vals)):
            return add(claim, "5.1.3, Fig. 12", "not measurable", "no screen map", "")
        add(claim, "5.1.3, Fig. 12", "holds" if np.all(vals > 1) else "does not hold",
            ", ".join(f"{r:g} rpm {q:.2f}" for r, q in zip(mill.rpm, vals)), "pressure ratio > 1 at every speed")
    screen("screen_lower_over_upper", "screen pressure is higher in the lower half")
    screen("screen_corner_over_mid_face", "the screen's corners carry more pressure than its faces")
    return out
