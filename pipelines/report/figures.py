"""The report's figures (matplotlib, Agg).  Each function returns a Figure.

The numbering follows the seed: Fig. 5 PSDs, 6 cumulative curves, 7 CU/CC,
4 normal-velocity PDF, 8/10/11 force and sliding distance per contact,
9 porosity, 13 contact numbers, 14 abrasion rate against speed.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

BEFORE, AFTER, PRED, CAL = "#1f5fa8", "#c8501e", "#2e8b57", "#8a5fb0"
TYPE_NAME = {"pp": "particle-particle", "pr": "particle-roller shaft", "ps": "particle-screen"}
W, H = 7.6, 3.9


def _hist_edges(a, b, bin_mm):
    lo = np.floor(min(a.min(), b.min()) / bin_mm) * bin_mm
    hi = np.ceil(max(a.max(), b.max()) / bin_mm + 1e-9) * bin_mm
    return np.arange(lo, hi + bin_mm / 2, bin_mm)


def psd(before, after, bin_mm=0.25, modes=None):
    fig, ax = plt.subplots(figsize=(W, H))
    e = _hist_edges(before, after, bin_mm)
    c = 0.5 * (e[1:] + e[:-1])
    for x, col, lab in ((before, BEFORE, "before milling"), (after, AFTER, "after milling")):
        h, _ = np.histogram(x, e)
        ax.plot(c, 100 * h / max(h.sum(), 1), "o-", color=col, ms=3.5, lw=1.4, label=f"{lab} (n={x.size})")
    if modes:
        for m, col in zip(modes, (BEFORE, AFTER)):
            if m is not None:
                ax.axvline(m, color=col, ls=":", lw=1)
    ax.set_xlabel("kernel length (major axis), mm")
    ax.set_ylabel(f"number fraction per {bin_mm:g} mm, %")
    ax.set_title("Fig. 5  Size distributions before and after milling")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def cumulative(before, after, dvals):
    fig, ax = plt.subplots(figsize=(W, H))
    for x, col, lab, key in ((before, BEFORE, "before", "before"), (after, AFTER, "after", "after")):
        s = np.sort(x)
        ax.plot(s, 100 * (np.arange(1, s.size + 1) - 0.5) / s.size, color=col, lw=1.6, label=f"{lab} milling")
        for p, mk in ((10, "v"), (30, "s"), (60, "^")):
            d = dvals.get(f"D{p}_{key}")
            if d is not None:
                ax.plot([d], [p], mk, color=col, ms=7, mec="k", mew=0.5)
                ax.annotate(f"D{p}={d:.2f}", (d, p), textcoords="offset points",
                            xytext=(-58 if key == "after" else 6, 4), fontsize=8, color=col)
    for p in (10, 30, 60):
        ax.axhline(p, color="0.6", lw=0.6, ls="--")
    ax.set_xlabel("kernel length, mm")
    ax.set_ylabel("cumulative undersize, %")
    ax.set_ylim(0, 100)
    ax.set_title("Fig. 6  Cumulative undersize with D10, D30, D60")
    ax.legend(frameon=False, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def cu_cc(est):
    """``est``: {"CU_before": Estimate, ...}."""
    fig, ax = plt.subplots(figsize=(W, H))
    xs = np.arange(2)
    ax.fill_between([0.55, 1.45], 1, 3, color="#e6f2e6", zorder=0, label="CC in 1..3: continuous")
    for i, (key, col) in enumerate((("before", BEFORE), ("after", AFTER))):
        vals = [est[f"CU_{key}"], est[f"CC_{key}"]]
        y = [v.value if v.known else np.nan for v in vals]
        lo = [v.value - v.lo if v.lo is not None else 0 for v in vals]
        hi = [v.hi - v.value if v.hi is not None else 0 for v in vals]
        ax.bar(xs + (i - 0.5) * 0.36, y, 0.34, color=col, alpha=0.85, yerr=[lo, hi], capsize=4,
               label=f"{key} milling")
        for xx, yy in zip(xs + (i - 0.5) * 0.36, y):
            if np.isfinite(yy):
                ax.text(xx, yy + 0.05, f"{yy:.2f}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(xs, ["CU = D60/D10", "CC = D30² / (D60 D10)"])
    top = max([v.hi or v.value or 0 for v in est.values() if v.known] + [3.2])
    ax.set_ylim(0, top * 1.12)
    ax.set_title("Fig. 7  Coefficients of uniformity and curvature (95% intervals)")
    ax.legend(frameon=False, fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def _kde(x, grid, h):
    x = np.asarray(x)
    d = np.exp(-0.5 * ((grid[:, None] - x[None, :]) / h) ** 2).sum(axis=1)
    return d / (x.size * h * np.sqrt(2 * np.pi))


def predicted(before, after, preds, geometry_text=None, h=None):
    """``preds``: {label: sizes} of predicted after-milling distributions."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(W, H + 0.9), gridspec_kw={"width_ratios": [1.6, 1]})
    allx = np.concatenate([before, after] + [p for p in preds.values()])
    g = np.linspace(allx.min() - 0.5, allx.max() + 0.5, 400)
    hh = h or 0.9 * np.std(before) * before.size ** -0.2
    series = [(before, BEFORE, "-", "measured before"), (after, AFTER, "-", "measured after")]
    for (lab, p), col, ls in zip(preds.items(), (PRED, CAL, "#b8860b", "#555555"), ("--", "--", ":", "-.")):
        series.append((p, col, ls, lab))
    for x, col, ls, lab in series:
        ax.plot(g, _kde(x, g, hh), color=col, ls=ls, lw=1.6, label=lab)
        s = np.sort(x)
        ax2.plot(s, (np.arange(1, s.size + 1) - 0.5) / s.size, color=col, ls=ls, lw=1.4)
    ax.set_xlabel("kernel length, mm")
    ax.set_ylabel("density, 1/mm")
    ax.set_title("Predicted and measured after milling", fontsize=10)
    ax2.set_xlabel("kernel length, mm")
    ax2.set_ylabel("cumulative undersize")
    ax2.set_title("cumulative (KS distance)", fontsize=10)
    for a in (ax, ax2):
        a.grid(alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=2, frameon=False, fontsize=8)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return fig


def velocity_pdf(runs, threshold=10.0):
    fig, ax = plt.subplots(figsize=(W, H))
    for r in runs:
        v = r.velocity_pdf["v_m_s"].to_numpy()
        d = r.velocity_pdf["density"].to_numpy()
        ok = v > 0
        line, = ax.plot(v[ok], d[ok], lw=1.4, label=f"{r.rpm:g} rpm, all sampled contacts")
        if "impact_density" in r.velocity_pdf:
            di = r.velocity_pdf["impact_density"].to_numpy(dtype=float)
            if np.isfinite(di[ok]).any():
                ax.plot(v[ok], di[ok], lw=1.2, ls="--", color=line.get_color(),
                        label=f"{r.rpm:g} rpm, impacts (first contact step)")
    ax.axvline(threshold, color="crimson", ls="--", lw=1.2, label=f"breakage threshold {threshold:g} m/s")
    ax.set_xscale("log")
    ax.set_xlabel("relative normal velocity at contact, m/s")
    ax.set_ylabel("probability density, s/m")
    ax.set_title("Fig. 4  Relative normal velocity distribution")
    ax.legend(frameon=False, fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def _err(r, ctype, col, regions):
    """1.96 x the standard error from regions_err.csv, aligned on ``regions``, or None."""
    e = getattr(r, "regions_err", None)
    if e is None or f"{col}_err" not in e:
        return None
    t = e[e["contact_type"] == ctype].set_index("region")[f"{col}_err"]
    return 1.96 * t.reindex(regions).to_numpy(dtype=float)


def per_contact(runs, ctype, fig_no):
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(W, H))
    for r in runs:
        t = r.regions[r.regions["contact_type"] == ctype].sort_values("region")
        reg = t["region"].to_numpy()
        ef = _err(r, ctype, "mean_normal_force_N", reg)
        es = _err(r, ctype, "mean_sliding_distance_m", reg)
        a1.errorbar(reg, t["mean_normal_force_N"], yerr=ef, fmt="o-", ms=3.5, capsize=2, label=f"{r.rpm:g} rpm")
        a2.errorbar(reg, 1e3 * t["mean_sliding_distance_m"], yerr=None if es is None else 1e3 * es, fmt="o-",
                    ms=3.5, capsize=2, label=f"{r.rpm:g} rpm")
    a1.set_ylabel("normal force per contact, N")
    a2.set_ylabel("sliding distance per contact, mm")
    for a in (a1, a2):
        a.set_xlabel("region (1 = start of the ribs)")
        a.set_xticks(range(1, 9))
        a.grid(alpha=0.3)
    a1.legend(frameon=False, fontsize=8)
    fig.suptitle(f"Fig. {fig_no}  {TYPE_NAME[ctype]} contacts", fontsize=11)
    fig.tight_layout()
    return fig


def porosity(runs):
    fig, ax = plt.subplots(figsize=(W, H))
    for r in runs:
        t = r.porosity.sort_values("region")
        ax.plot(t["region"], t["porosity"], "o-", ms=3.5, label=f"{r.rpm:g} rpm")
    ax.set_xlabel("region (1 = start of the ribs)")
    ax.set_ylabel("porosity, Eq. (6)")
    ax.set_xticks(range(1, 9))
    ax.set_title("Fig. 9  Porosity per region")
    ax.legend(frameon=False, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def contact_numbers(runs):
    fig, axes = plt.subplots(1, 3, figsize=(W, H), sharex=True)
    for a, ct in zip(axes, ("pp", "ps", "pr")):
        for r in runs:
            t = r.regions[r.regions["contact_type"] == ct].sort_values("region")
            reg = t["region"].to_numpy()
            a.errorbar(reg, t["contact_number"], yerr=_err(r, ct, "contact_number", reg), fmt="o-", ms=3,
                       capsize=2, label=f"{r.rpm:g} rpm")
        a.set_title(ct.upper(), fontsize=10)
        a.set_xlabel("region")
        a.set_xticks(range(1, 9, 2))
        a.grid(alpha=0.3)
    axes[0].set_ylabel("contacts (time average)")
    axes[0].legend(frameon=False, fontsize=7)
    fig.suptitle("Fig. 13  Contact numbers per region", fontsize=11)
    fig.tight_layout()
    return fig


def timeseries(runs):
    fig, ax = plt.subplots(figsize=(W, H))
    for r in runs:
        ts = r.timeseries
        line, = ax.plot(ts["t"], ts["mean_speed_m_s"], lw=1.2, label=f"{r.rpm:g} rpm")
        ss = r.summary.get("steady_state_s")
        if isinstance(ss, (int, float)):
            ax.axvline(ss, color=line.get_color(), ls=":", lw=1)
    ax.set_xlabel("time, s")
    ax.set_ylabel("mean particle speed, m/s")
    ax.set_title("Fig. 3  Mean speed over time (dotted: start of the averaging window)")
    ax.legend(frameon=False, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def rate_vs_speed(runs, fit, measured=None):
    """``measured``: (rpm, rate, sd) or None."""
    fig, ax = plt.subplots(figsize=(W, H))
    x = np.array([r.rpm for r in runs])
    tot = np.array([r.rate["total"] for r in runs])
    err = np.array([r.rate_err.get("total", np.nan) for r in runs])
    pp = np.array([r.rate.get("pp", np.nan) for r in runs])
    pg = np.array([r.rate.get("pr", np.nan) + r.rate.get("ps", np.nan) for r in runs])
    ax.errorbar(x, tot, yerr=np.where(np.isfinite(err), 1.96 * err, 0), fmt="o", color="k", capsize=4,
                label="DEM total")
    ax.plot(x, pp, "s", color=BEFORE, mfc="none", label="DEM particle-particle")
    ax.plot(x, pg, "^", color=PRED, mfc="none", label="DEM particle-geometry")
    xs = np.linspace(min(x.min(), measured[0] if measured else x.min()) - 100,
                     max(x.max(), measured[0] if measured else x.max()) + 100, 50)
    if fit is not None:
        r2 = f", R² = {fit.r2:.3f}" if np.isfinite(fit.r2) else ""
        ax.plot(xs, fit.predict(xs), "k--", lw=1, label=f"Eq. (7): {fit.p1:.3e} n {fit.p2:+.4f}{r2}")
    ax.plot(xs, 2.147e-4 * xs - 0.1077, color="0.6", lw=1, ls=":", label="seed's Eq. (7) (reference)")
    if measured is not None:
        ax.errorbar([measured[0]], [measured[1]], yerr=[1.96 * measured[2]], fmt="D", color=AFTER,
                    capsize=4, ms=7, label="measured (mass balance)")
    ax.set_xlabel("shaft speed n, rpm")
    ax.set_ylabel("abrasion rate Ar, g/s")
    ax.set_title("Fig. 14  Abrasion rate against speed (95% bars)")
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.legend(frameon=False, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def wear_profile(rows, summary=None):
    """Share of the wear per sphere of the clump along the grain, by contact type (wear_profile.csv)."""
    fig, ax = plt.subplots(figsize=(W, H))
    x = np.asarray(rows["axial_rel"], float)
    width = 0.6 * (np.min(np.diff(x)) if x.size > 1 else 1.0)
    total = float(np.sum(rows["total_m3_s"]))
    bottom = np.zeros_like(x)
    for t, col in (("pp", BEFORE), ("pr", AFTER), ("ps", PRED)):
        v = np.asarray(rows[f"{t}_m3_s"], float) / total if total > 0 else np.zeros_like(x)
        ax.bar(x, v, width, bottom=bottom, color=col, label=TYPE_NAME[t])
        bottom += v
    area = None
    if {"segment_lo_rel", "segment_hi_rel"} <= set(rows):
        # the share of the surface each sphere's segment holds on a 6.6 x 2.2 mm spheroid
        from ..wear import zone_area
        f = zone_area(3.3, 1.1, np.asarray(rows["segment_lo_rel"], float), np.asarray(rows["segment_hi_rel"], float))
        area = f / f.sum()
        ax.plot(x, area, "k_", ms=28, mew=2, label="share of the surface (uniform wear)")
    ax.set_xlabel("sphere centre along the grain's long axis (fraction of the half-length)")
    ax.set_ylabel("share of the grain's wear")
    ax.set_title("Where on the grain the Archard wear happens (DEM)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.set_ylim(0, 1.35 * max(float(bottom.max()), float(area.max()) if area is not None else 0.0))
    ax.legend(fontsize=8, frameon=False, loc="upper left", ncol=2)
    fig.tight_layout()
    return fig


def convergence(rows, milling_time_s=None, cv_used=None):
    """CV of the per-grain wear against the window length: measured in the run and the model."""
    fig, ax = plt.subplots(figsize=(W, H))
    t = np.asarray(rows["window_s"], float)
    meas = np.asarray(rows["cv_measured"], float)
    mod = np.asarray(rows["cv_model"], float)
    ok = np.isfinite(meas)
    ax.loglog(t[ok], meas[ok], "o", color=AFTER, label="measured in the DEM window")
    ax.loglog(t, mod, "-", color=BEFORE, label="model: autocovariance + exponential tail")
    if milling_time_s and cv_used:
        ax.loglog([milling_time_s], [cv_used], "s", color=PRED, ms=8,
                  label=f"milling time {milling_time_s:g} s: CV {cv_used:.3g}")
    ax.set_xlabel("window length, s")
    ax.set_ylabel("CV of per-grain wear")
    ax.set_title("Spread of the per-grain wear against the time it is summed over", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig
