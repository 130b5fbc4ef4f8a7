"""Assemble figures and tables into ``report.html`` and the PNG files."""
from __future__ import annotations

import io
from datetime import datetime, timezone
from pathlib import Path

import matplotlib.pyplot as plt

from ..evidence import Estimate
from . import figures as F
from .html import Raw, esc, figure, page, raw_img, table


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _overlay(ps, width: int = 640):
    """(JPEG bytes, caption) of the first overlay picture ricepsd wrote for a set, or None."""
    d = getattr(ps, "measured_dir", None)
    if d is None or ps.kind != "photos" or not (Path(d) / "overlays").is_dir():
        return None
    pics = sorted(p for p in (Path(d) / "overlays").iterdir()
                  if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    if not pics:
        return None
    try:
        from PIL import Image
        with Image.open(pics[0]) as im:
            im = im.convert("RGB")
            im.thumbnail((width, width))
            buf = io.BytesIO()
            im.save(buf, format="JPEG", quality=82)
    except Exception:
        return None
    return buf.getvalue(), f"{ps.label}: {pics[0].name} ({len(pics)} photo(s) in {d / 'overlays'})"


def _num(x, digits=3) -> str:
    return f"{x:.{digits}g}" if isinstance(x, (int, float)) and x == x else "n/a"


def _num_err(s: dict, key: str, err_key: str, sub: str, digits: int) -> str:
    v, e = (s.get(key) or {}).get(sub), (s.get(err_key) or {}).get(sub)
    return _num(v, digits) + (f" ± {_num(e, 2)}" if isinstance(e, (int, float)) else "")


def _share(share, n) -> str:
    if not isinstance(share, (int, float)) or not isinstance(n, (int, float)) or not n:
        return "n/a"
    return f"{round(share * n):.0f} of {n:.0f}"


def _f(e, digits=3) -> str:
    return e.fmt(digits) if isinstance(e, Estimate) else ("n/a" if e is None else str(e))


def _pct(e: Estimate) -> str:
    if not isinstance(e, Estimate) or not e.known:
        return "n/a"
    s = f"{100 * e.value:.3g} %"
    if e.lo is not None and e.hi is not None:
        s += f" [{100 * e.lo:.3g}, {100 * e.hi:.3g}]"
    return s


def write_report(out: Path, *, o, verdict, size_ev, before, after, ds, dem_info, arch, prediction, exp,
                 inputs, versions) -> dict:
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    parts: list[str] = []

    def add_fig(name, fig, alt, caption):
        png = _png(fig)
        p = figdir / f"{name}.png"
        p.write_bytes(png)
        written.append(p)
        parts.append(figure(png, alt, caption))

    # --- rules
    parts.append("<h2>Rules</h2>")
    parts.append("<p>Every rule, whether it fired, and the values behind it. Gates make the verdict "
                 "inconclusive; decisive rules settle it; support rules only count together; checks test the "
                 "Archard model and do not change the verdict. Thresholds and reasons: docs/verdict.md.</p>")
    rows, classes = [], []
    for r in verdict.rules:
        state = Raw('<span class="na">n/a</span>') if not r.available else (
            Raw('<span class="yes">yes</span>') if r.fired else Raw('<span class="no">no</span>'))
        rows.append((r.id, r.title, state, r.role, r.points_to or "", r.text, r.threshold))
        classes.append("fired" if r.fired else "")
    parts.append(table(("rule", "question", "fired", "role", "points to", "value", "threshold"), rows,
                       row_classes=classes, nowrap_cols=(0, 2, 3, 4)))

    # --- photos
    b, a = before.sizes_mm, after.sizes_mm
    parts.append("<h2>Size distributions from the photos</h2>")
    if "median_shift" in size_ev:
        erows = []
        for key, label in (("mode", "mode (KDE peak)"), ("median", "median"), ("D10", "D10"), ("D30", "D30"),
                           ("D60", "D60"), ("IQR", "interquartile range"), ("CU", "CU = D60/D10"),
                           ("CC", "CC = D30²/(D60·D10)")):
            change = {"mode": "mode_shift", "median": "median_shift", "IQR": "iqr_ratio", "CU": "cu_ratio"}.get(key)
            erows.append((label, _f(size_ev.get(f"{key}_before")), _f(size_ev.get(f"{key}_after")),
                          (("ratio " if key in ("IQR", "CU") else "shift ") + _f(size_ev[change])) if change else ""))
        erows.append((f"broken kernels (< 3/4 of a whole kernel: {size_ev['fragment_threshold_before_mm']:.2f} / "
                      f"{size_ev['fragment_threshold_after_mm']:.2f} mm)", _pct(size_ev["fragment_share_before"]),
                      _pct(size_ev["fragment_share_after"]), "excess " + _pct(size_ev["fragment_excess"])))
        sa, sb = size_ev["second_mode_after"], size_ev["second_mode_before"]
        erows.append(("second-mode test (Silverman p)", f"{sb.get('p_value')}", f"{sa.get('p_value')}",
                      f"second mode after at {sa['second_mode_mm']:.2f} mm, {100 * sa['second_mode_share']:.1f} % "
                      "of kernels" if sa.get("second_mode_mm") is not None else "one mode"))
        erows.append(("kernels", str(size_ev["n_before"]), str(size_ev["n_after"]), ""))
        parts.append("<p>Each value with its 95 % bootstrap interval over kernels "
                     f"({size_ev['n_boot']} resamples, seed {size_ev['seed']}); shares with score intervals.</p>")
        parts.append(table(("quantity", "before", "after", "change"), erows, num_cols=(1, 2)))
        add_fig("fig05_psd", F.psd(b, a, o.bin_mm, (size_ev["mode_before"].value, size_ev["mode_after"].value)),
                "Fig. 5 size distributions", "Number fraction per size interval before and after milling "
                "(dotted: KDE modes); a peak shift without broadening is the sign of abrasion (seed section 4).")
        dv = {f"{k}_{s}": size_ev[f"{k}_{s}"].value for k in ("D10", "D30", "D60") for s in ("before", "after")}
        add_fig("fig06_cumulative", F.cumulative(b, a, dv), "Fig. 6 cumulative undersize",
                "Cumulative undersize curves (Hazen positions) with D10, D30 and D60 marked.")
        add_fig("fig07_cu_cc", F.cu_cc({k: size_ev[k] for k in ("CU_before", "CU_after", "CC_before", "CC_after")}),
                "Fig. 7 CU and CC", "CU and CC before and after milling with 95 % intervals; the shaded band is "
                "CC in 1..3 (a continuous distribution, no missing sizes).")
    else:
        parts.append(f'<p class="note">{esc(size_ev.get("note", "no size evidence"))}</p>')

    shots = [x for x in (_overlay(before), _overlay(after)) if x]
    if shots:
        parts.append("<h3>Measured kernels (ricepsd overlays)</h3><p>The first photo of each set with the "
                     "outlines ricepsd measured: check them by eye before trusting the numbers above.</p>")
        parts.append('<div class="thumbs">' + "".join(
            f'<figure>{raw_img(data, "image/jpeg", alt)}<figcaption>{esc(alt)}</figcaption></figure>'
            for data, alt in shots) + "</div>")

    # --- DEM
    parts.append("<h2>DEM: contacts in the milling chamber</h2>")
    if ds is None:
        parts.append(f'<p class="note">DEM evidence unavailable: {esc(dem_info.get("reason"))}. '
                     "The verdict uses the photo evidence only.</p>")
    else:
        runs = ds.runs
        parts.append(f"<p>Source: {esc(ds.source)}. Runs at {esc(', '.join(f'{r.rpm:g}' for r in runs))} rpm; "
                     f"impact share and per-grain wear from the run at {dem_info['run_rpm']:g} rpm.</p>")
        unsteady = [r for r in runs if r.summary.get("steady_state_reached") is False]
        if unsteady:
            parts.append('<p class="note">No steady state was reached in the run(s) at '
                         + esc(", ".join(f"{r.rpm:g}" for r in unsteady)) + " rpm: the DEM averaged the last half "
                         "of the run; its numbers are less certain than their error bars say.</p>")
        if not dem_info.get("assessed", True):
            parts.append(f'<p class="note">These DEM figures are shown to check the run; its findings are '
                         f'not assessed ({esc(dem_info["not_assessed_reason"])}).</p>')
        imp = dem_info.get("impact_share")
        add_fig("fig04_velocity_pdf", F.velocity_pdf(runs), "Fig. 4 normal velocity distribution",
                "Relative normal velocity at contacts; share above the 10 m/s breakage speed: "
                + (f"{_pct(imp)} ({imp.method})." if isinstance(imp, Estimate) else "not assessed."))
        add_fig("fig08_pp", F.per_contact(runs, "pp", 8), "Fig. 8 particle-particle",
                "Normal force and sliding distance per particle-particle contact, per region.")
        add_fig("fig09_porosity", F.porosity(runs), "Fig. 9 porosity", "Porosity per region, Eq. (6).")
        add_fig("fig10_pr", F.per_contact(runs, "pr", 10), "Fig. 10 particle-roller shaft",
                "Normal force and sliding distance per particle-roller shaft contact, per region.")
        add_fig("fig11_ps", F.per_contact(runs, "ps", 11), "Fig. 11 particle-screen",
                "Normal force and sliding distance per particle-screen contact, per region.")
        add_fig("fig13_contacts", F.contact_numbers(runs), "Fig. 13 contact numbers",
                "Time-averaged contact numbers per region for PP, PS and PR contacts.")
        near = ds.nearest(exp.rpm)
        png = near.path / "screen_pressure.png"
        sp = near.summary.get("screen_pressure") or {}
        if png.is_file() and sp:
            data = png.read_bytes()
            (figdir / "fig12_screen_pressure.png").write_bytes(data)
            written.append(figdir / "fig12_screen_pressure.png")
            cof, lou = sp.get("corner_over_mid_face"), sp.get("lower_over_upper_half")
            parts.append(figure(data, "Fig. 12 screen pressure", (
                f"Particle-screen normal force per unit area on the unrolled screen at {near.rpm:g} rpm "
                f"(the seed's Fig. 12 pressure paper): corner strips / mid-face "
                f"{'n/a' if cof is None else f'{cof:.3g}'}, lower / upper half "
                f"{'n/a' if lou is None else f'{lou:.3g}'}; total {sp['total_normal_force_N']:.4g} N "
                f"(regions.csv: {sp.get('regions_total_normal_force_N', float('nan')):.4g} N).")))
        parts.append("<h3>The mill at each speed</h3>")
        parts.append(table(("rpm", "abrasion rate, g/s", "shaft power, W", "flow through the chamber, g/s",
                            "time per pass, s", "impacts: mean |vn|, m/s", "impacts above breakage"),
                           [(f"{r.rpm:g}", _num_err(r.summary, "abrasion_rate_g_s", "abrasion_rate_err_g_s", "total", 4),
                             _num_err(r.summary, "shaft_power_W", "shaft_power_err_W", "total", 3),
                             _num((r.summary.get("grain_wear_circulation") or {}).get("mass_flow_g_s"), 3),
                             _num((r.summary.get("grain_wear_circulation") or {}).get("mean_chamber_time_per_pass_s"), 3),
                             _num(r.summary.get("impact_vn_mean_m_s"), 3),
                             _share(r.summary.get("impact_share_above_breakage"), r.summary.get("n_impacts_sampled")))
                            for r in runs], num_cols=(0, 1, 2, 3, 4, 5)))
        card = ((ds.sweep or {}).get("comparison") or {}).get("scorecard") or []
        if card:
            parts.append("<h3>The seed's DEM findings on this sweep</h3>")
            parts.append("<p>Each qualitative claim of the seed's sections 5.1-5.2, checked on the runs "
                         "(scorecard.csv of <code>ricedem sweep</code>; holds / does not hold beyond two standard "
                         "errors or by the stated test).</p>")
            parts.append(table(("claim", "seed", "ours", "verdict", "decided by"),
                               [(c["claim"], c["seed"], c["ours"], c["verdict"], c["decided_by"]) for c in card]))
        add_fig("fig03_timeseries", F.timeseries(runs), "Fig. 3 mean speed over time",
                "Mean particle speed over time; statistics are averaged after the dotted line.")
        fit = ds.fit()
        add_fig("fig14_rate_vs_speed", F.rate_vs_speed(runs, fit, (exp.rpm, exp.rate_g_s, exp.rate_sd_g_s)),
                "Fig. 14 abrasion rate against speed",
                "DEM abrasion rate (Archard, Eq. 3) against shaft speed with the Eq. (7) line"
                + (f" (p1 = {fit.p1:.4g}, p2 = {fit.p2:.4g}, R² = {fit.r2:.3f})" if fit is not None else
                   " (one speed only: no fit)") + ", and the measured rate from the mass balance.")
    if arch is None and ds is not None and not dem_info.get("assessed", True):
        parts.append("<h3>Archard prediction against the measured abrasion rate</h3>")
        parts.append(f'<p class="note">DEM/measured rate and implied K: not assessed '
                     f'({esc(dem_info["not_assessed_reason"])}).</p>')
    if arch is not None:
        parts.append("<h3>Archard prediction against the measured abrasion rate</h3>")
        parts.append(table(("quantity", "value"), [
            ("DEM abrasion rate at the experiment's speed", _f(arch["predicted_g_s"], 4) + f" ({arch['how']})"),
            ("measured abrasion rate", _f(arch["measured_g_s"], 4)),
            ("ratio DEM / measured", _f(arch["ratio"])),
            ("Archard K implied by the measurement", _f(arch["implied_K"]) + f" (DEM used K = {arch['K_dem']:g}; "
             "the seed expects K to fall as kernels polish)"),
        ], num_cols=()))

    # --- prediction
    parts.append("<h2>Predicted against measured after-milling distribution</h2>")
    if prediction and prediction.get("available") and isinstance(prediction.get("dem"), dict) \
            and "sizes_mm" in prediction["dem"]:
        p = prediction
        preds = {f"predicted ({p['geometry']}): DEM per-grain wear": p["dem"]["sizes_mm"]}
        if isinstance(p.get("calibrated"), dict) and "sizes_mm" in p["calibrated"]:
            preds[f"predicted ({p['geometry']}): wear scaled to the measured mass loss"] = p["calibrated"]["sizes_mm"]
        for g, q in (p.get("by_geometry") or {}).items():
            if g != p["geometry"] and isinstance(q.get("dem"), dict) and "sizes_mm" in q["dem"]:
                preds[f"predicted ({g}): DEM per-grain wear"] = q["dem"]["sizes_mm"]
        cal = p.get("calibrated_mean_volume_loss_mm3")
        parts.append(f"<p>Each measured before kernel receives the worn volume of a DEM grain drawn at random "
                     f"({p['n_grains']} grains; on average {p['mean_grain_volume_loss_mm3']:.3g} mm³ over "
                     f"{p['milling_time_s']:g} s, {100 * p['mean_grain_volume_loss_mm3'] / p['mean_kernel_volume_mm3']:.2g} % "
                     f"of the mean kernel volume {p['mean_kernel_volume_mm3']:.3g} mm³) and shrinks by the wear "
                     f"geometry: {esc(p['geometry_text'])}; width from the {esc(p['width_source'])}."
                     + (f" The second variant spreads the measured mass loss over the sample's kernels instead "
                        f"(on average {cal:.3g} mm³ each: the milling degree times the mean kernel volume), "
                        "shaped like the DEM's per-grain distribution: it tests the wear geometry apart from the "
                        "DEM's absolute rate and grain count." if cal else "") + "</p>")
        parts.append(f"<p>Worn volume per kernel over the milling time: {esc(p.get('grain_volume_method', ''))}.</p>")
        add_fig("fig_predicted_after", F.predicted(b, a, preds),
                "predicted and measured after-milling distributions",
                "Measured before and after distributions with the after-milling distributions the wear predicts "
                f"(wear geometry: {p['geometry_text']}).")
        prow = []
        for name, lab in (("dem", "DEM wear"), ("calibrated", "scaled to measured mass")):
            q = p.get(name)
            if not isinstance(q, dict) or "median" not in q:
                continue
            prow.append((lab, _f(q["median_shift"]), _f(q["measured_median_shift"]), _f(q["shift_explained"]),
                         _f(q["mode_shift"]), _f(q["ks_distance"]) + f" (p = {q['ks_p_value']:.2g})",
                         _f(q["ks_distance_unmilled"]), "excess " + _pct(q["tail_excess"])))
        parts.append(table(("prediction", "median shift", "measured median shift", "share explained",
                            "mode shift", "KS distance to measured", "KS unmilled vs measured",
                            "small-size tail"), prow))
        grow = []
        for g, q in (p.get("by_geometry") or {}).items():
            for name, lab in (("dem", "DEM wear"), ("calibrated", "scaled to measured mass")):
                r = q.get(name)
                if not isinstance(r, dict) or "median" not in r:
                    continue
                mw = r.get("measured_median_width_shift_mm")
                grow.append((g, lab, _f(r["median_shift"]), _f(r["shift_explained"]),
                             f"{r['median_width_shift_mm']:.3g} mm" if r.get("median_width_shift_mm") is not None
                             else "n/a", "n/a" if mw is None else f"{mw:.3g} mm",
                             _f(r["ks_distance"])))
        if grow:
            parts.append("<h3>The three wear geometries side by side</h3><p><b>dem</b>: where the DEM grain "
                         "wore; <b>uniform</b> (the same depth everywhere) and <b>tips</b> (the upper bound of the "
                         "length loss) "
                         f"are shown beside it. The verdict's check C2 uses <b>{esc(p['geometry'])}</b>.</p>")
            parts.append(table(("geometry", "wear", "median length shift", "share of measured shift",
                                "median width shift", "measured width shift", "KS distance"), grow))
    else:
        why = (prediction or {}).get("reason") or dem_info.get("reason") or "no DEM run"
        parts.append(f'<p class="note">No prediction: {esc(why)}.</p>')

    # --- where and how evenly the grains wear (the DEM inputs of the prediction)
    run = ds.nearest(exp.rpm) if ds is not None else None
    if run is not None and run.wear_profile is not None and len(run.wear_profile):
        wp = run.wear_profile
        add_fig("fig_wear_profile", F.wear_profile({c: wp[c].to_numpy() for c in wp.columns}),
                "wear per sphere of the grain", "Share of each grain's Archard wear charged to each sphere of "
                "its clump (slot along the long axis), by contact type, from the DEM's chamber contacts; black "
                "bars: the share of the surface each sphere's segment holds, i.e. what uniform wear would give.")
    if run is not None and run.convergence is not None and len(run.convergence):
        cv = run.convergence
        add_fig("fig_wear_convergence", F.convergence({c: cv[c].to_numpy() for c in cv.columns},
                                                      exp.milling_time_s, dem_info.get("spread_cv")),
                "per-grain wear spread against window length",
                "Coefficient of variation of the per-grain wear summed over a window, against the window "
                "length: measured in the DEM's averaging window (points) and the model that extends it to "
                "the milling time (line; ricedem/stats/circulation.py).")

    # --- inputs
    parts.append("<h2>Inputs, parameters and software</h2>")
    parts.append(table(("group", "item", "value"), [(r["group"], r["name"], r["value"]) for r in inputs],
                       nowrap_cols=(0,)))
    parts.append(table(("software", "version"), sorted(versions.items())))

    if ds is None:
        source = [f"DEM: none ({dem_info.get('reason') or 'not run'})"]
    else:
        source = [f"DEM source: {ds.source}"] + [f"DEM run: {d}" for d in dem_info.get("describe", [])]
        if not dem_info.get("assessed", True):
            source.append(f"DEM findings not assessed: {dem_info['not_assessed_reason']}")
    html = page(mechanism=verdict.dominant_mechanism, reasons=verdict.reasons, source=source,
                basis=f"{verdict.basis}; DEM wear closes the loop: {verdict.closure}",
                version=versions.get("ricemill", "?"),
                generated=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), body="\n".join(parts))
    report = out / "report.html"
    report.write_text(html, encoding="utf-8")
    return {"report": report, "figures": written}
