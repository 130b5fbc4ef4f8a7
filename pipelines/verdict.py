"""The written rules that turn the evidence into a verdict.

Pure: takes the evidence dictionary of :mod:`pipelines.evidence` (Estimates
and plain numbers) plus a few facts about the inputs, returns the verdict
with every rule, whether it fired, the values behind it and the threshold.
The rules, their thresholds and the reason for each are in ``docs/verdict.md``;
keep the two in step (a test checks that every rule id appears there).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

from .evidence import Estimate
from .evidence import SECOND_MODE_MIN_SHARE  # noqa: F401  (a threshold of the rules, kept with the evidence)

# thresholds (docs/verdict.md explains each)
MIN_KERNELS = 50            # per set
FRAGMENT_EXCESS = 0.03      # fragments: excess share, lower 95 % bound above this
NO_FRAGMENT_LIMIT = 0.05    # absence of fragments: excess share, upper 95 % bound below this
SECOND_MODE_P = 0.05        # Silverman test
BROADENING = 1.25           # IQR after / IQR before, lower 95 % bound above this
CC_RANGE = (1.0, 3.0)
CC_TOLERANCE = 0.05          # narrow distributions reach CC ~ 1 from either side
IMPACT_SHARE = 0.01         # share of DEM contacts above 10 m/s
ARCHARD_AGREE = (0.5, 2.0)  # DEM / measured rate
SHIFT_EXPLAINED = (0.5, 2.0)

ABRASION, FRAGMENTATION, INCONCLUSIVE = "abrasion", "fragmentation", "inconclusive"


@dataclass
class Rule:
    id: str
    title: str
    fired: bool
    points_to: str | None          # what a firing rule points to
    role: str                      # gate | decisive | support | check
    values: dict = field(default_factory=dict)
    threshold: str = ""
    available: bool = True
    text: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["values"] = {k: (v.to_dict() if isinstance(v, Estimate) else v) for k, v in self.values.items()}
        return d


@dataclass
class Verdict:
    dominant_mechanism: str
    reasons: list
    rules: list
    basis: str
    closure: str

    def to_dict(self) -> dict:
        return {"dominant_mechanism": self.dominant_mechanism, "reasons": self.reasons,
                "basis": self.basis, "closure": self.closure,
                "rules_fired": [r.id for r in self.rules if r.fired],
                "rules": [r.to_dict() for r in self.rules]}


def _e(ev: dict, key: str) -> Estimate:
    v = ev.get(key)
    return v if isinstance(v, Estimate) else Estimate(None)


def _lo(e: Estimate):
    return e.lo if e.lo is not None else e.value


def _hi(e: Estimate):
    return e.hi if e.hi is not None else e.value


def decide(size_ev: dict, *, images_failed: dict | None = None, dem: dict | None = None,
           archard: dict | None = None, prediction: dict | None = None) -> Verdict:
    """Apply the rules.

    ``images_failed``: {"before": [names], "after": [names]} of photos that
    could not be measured.  ``dem``: {"available": bool, "impact_share":
    Estimate, "reason": str}.  ``archard``: output of
    :func:`evidence.archard_comparison` or None.  ``prediction``: output of
    :func:`evidence.prediction_evidence` or None.
    """
    rules: list[Rule] = []
    failed = images_failed or {}
    na_dem = _not_assessed(dem)
    nb, na = size_ev.get("n_before", 0), size_ev.get("n_after", 0)

    # --- gates
    small = nb < MIN_KERNELS or na < MIN_KERNELS
    rules.append(Rule("G1-sample-size", "Enough kernels in both sets", small, INCONCLUSIVE, "gate",
                      {"n_before": nb, "n_after": na}, f">= {MIN_KERNELS} kernels per set",
                      text=(f"too few kernels to judge: {nb} before, {na} after (need {MIN_KERNELS} in each)"
                            if small else f"{nb} kernels before, {na} after")))
    nfail = {k: len(v) for k, v in failed.items() if v}
    rules.append(Rule("G2-failed-photos", "Every photo was measured", bool(nfail), INCONCLUSIVE, "gate",
                      {"failed": {k: list(v) for k, v in failed.items() if v}}, "no failed photo",
                      text=("photos failed to measure (" + ", ".join(f"{n} {k}" for k, n in nfail.items())
                            + "): the missing kernels could hide fragments; fix or remove them and rerun")
                      if nfail else "all photos measured"))
    if small or "median_shift" not in size_ev:
        return _finish(rules, INCONCLUSIVE, dem, prediction, archard)

    shift = _e(size_ev, "median_shift")
    longer = _lo(shift) > 0
    rules.append(Rule("G3-longer-after", "Kernels did not get longer", longer, INCONCLUSIVE, "gate",
                      {"median_shift_mm": shift}, "95% interval of the median shift not above 0",
                      text=(f"the after kernels are longer (median shift {shift.fmt()}): milling cannot do "
                            "that; check the scale (--ref-mm, --mm-per-px) and the photo sets"
                            if longer else "no growth")))

    # --- fragmentation evidence
    fx = _e(size_ev, "fragment_excess")
    f1 = _lo(fx) > FRAGMENT_EXCESS
    rules.append(Rule("F1-excess-fragments", "Excess of broken kernels after milling", f1, FRAGMENTATION,
                      "decisive",
                      {"fragment_excess": fx, "fragment_share_before": _e(size_ev, "fragment_share_before"),
                       "fragment_share_after": _e(size_ev, "fragment_share_after"),
                       "threshold_after_mm": size_ev.get("fragment_threshold_after_mm")},
                      f"lower 95% bound of (after - before) share of kernels < 3/4 of a whole kernel "
                      f"> {FRAGMENT_EXCESS:g}",
                      text=f"excess share of broken kernels {fx.fmt()} (shorter than 3/4 of a whole kernel, "
                           f"{size_ev.get('fragment_threshold_after_mm', float('nan')):.2f} mm after milling)"))
    sm_a = size_ev.get("second_mode_after") or {}
    sm_b = size_ev.get("second_mode_before") or {}

    def low_second(sm):
        return (sm.get("p_value") is not None and sm["p_value"] < SECOND_MODE_P
                and sm.get("second_mode_mm") is not None)

    f2 = low_second(sm_a) and not low_second(sm_b)

    def pv(sm):
        p = sm.get("p_value")
        return "n/a" if p is None else f"{p:.3g}"

    if f2:
        f2_text = (f"second mode at {sm_a['second_mode_mm']:.2f} mm holding "
                   f"{100 * sm_a['second_mode_share']:.0f}% of the kernels (Silverman p = {pv(sm_a)})")
    elif low_second(sm_a):
        f2_text = f"a smaller second mode after milling (p = {pv(sm_a)}) was there before too (p = {pv(sm_b)})"
    elif sm_a.get("p_value") is not None and sm_a["p_value"] < SECOND_MODE_P:
        bumps = [m for m in sm_a.get("modes_mm", []) if m["mm"] != sm_a.get("main_mode_mm")]
        biggest = max(bumps, key=lambda m: m["share"]) if bumps else None
        f2_text = (f"no new smaller mode: Silverman p = {pv(sm_a)}, but "
                   + (f"the largest side bump, at {biggest['mm']:.2f} mm, holds {100 * biggest['share']:.1f}% of the "
                      f"kernels (a mode needs {100 * SECOND_MODE_MIN_SHARE:g}%)" if biggest else "no side bump"))
    else:
        f2_text = f"no new smaller mode (Silverman p = {pv(sm_a)})"
    rules.append(Rule("F2-second-mode", "A second, smaller mode appears after milling", f2, FRAGMENTATION,
                      "decisive",
                      {"p_value_after": sm_a.get("p_value"), "second_mode_mm": sm_a.get("second_mode_mm"),
                       "second_mode_share": sm_a.get("second_mode_share"),
                       "main_mode_mm": sm_a.get("main_mode_mm"), "p_value_before": sm_b.get("p_value")},
                      f"Silverman p < {SECOND_MODE_P:g}, second mode below the main one holding "
                      f">= {SECOND_MODE_MIN_SHARE:g} of the kernels, absent before", text=f2_text))
    iqr = _e(size_ev, "iqr_ratio")
    f3 = _lo(iqr) > BROADENING
    rules.append(Rule("F3-broadening", "The distribution broadened", f3, FRAGMENTATION, "support",
                      {"iqr_ratio": iqr, "cu_ratio": _e(size_ev, "cu_ratio")},
                      f"lower 95% bound of IQR(after)/IQR(before) > {BROADENING:g}",
                      text=f"spread ratio IQR after/before {iqr.fmt()}"))
    cc = _e(size_ev, "CC_after")
    f5 = cc.known and (_hi(cc) < CC_RANGE[0] - CC_TOLERANCE or _lo(cc) > CC_RANGE[1])
    rules.append(Rule("F5-gap-graded", "CC after milling outside 1..3 (sizes missing)", f5, FRAGMENTATION,
                      "support", {"CC_after": cc, "CC_before": _e(size_ev, "CC_before")},
                      f"95% interval of CC entirely outside [{CC_RANGE[0] - CC_TOLERANCE:g}, {CC_RANGE[1]:g}]",
                      text=f"CC after milling {cc.fmt()}"))
    dem_ok = bool(dem and dem.get("available"))
    imp = dem.get("impact_share") if dem_ok else None
    imp_known = isinstance(imp, Estimate) and imp.known
    f4 = imp_known and _lo(imp) > IMPACT_SHARE
    rules.append(Rule("F4-breakage-impacts", "DEM contacts above the 10 m/s breakage speed", f4,
                      FRAGMENTATION, "support", {"impact_share": imp if imp_known else None},
                      f"share of contacts with v_n > 10 m/s: lower bound > {IMPACT_SHARE:g}",
                      available=imp_known,
                      text=(f"share of DEM contacts above 10 m/s {imp.fmt()}" if imp_known
                            else na_dem or "DEM velocity distribution unavailable")))
    pred = (prediction or {}).get("dem") if prediction and prediction.get("available") else None
    tail = pred.get("tail_excess") if pred else None
    p2 = isinstance(tail, Estimate) and tail.known and _lo(tail) > FRAGMENT_EXCESS
    rules.append(Rule("P2-tail-not-predicted", "A tail of small kernels the wear prediction lacks", bool(p2),
                      FRAGMENTATION, "decisive",
                      {"tail_excess": tail, "tail_threshold_mm": pred.get("tail_threshold_mm") if pred else None},
                      f"lower 95% bound of (measured - predicted) share below 3/4 of each one's whole kernel "
                      f"> {FRAGMENT_EXCESS:g}", available=isinstance(tail, Estimate),
                      text=(f"measured excess of small kernels over the abrasion prediction {tail.fmt()}"
                            if isinstance(tail, Estimate) else na_dem or _no_prediction(prediction))))

    # --- abrasion evidence
    reduced = _hi(shift) < 0
    rules.append(Rule("A1-shift", "The sizes shifted down", reduced, ABRASION, "decisive",
                      {"median_shift_mm": shift, "mode_shift_mm": _e(size_ev, "mode_shift")},
                      "95% interval of the median shift entirely below 0",
                      text=f"median shift {shift.fmt()}, mode shift {_e(size_ev, 'mode_shift').fmt()}"))
    nofrag = _hi(fx) < NO_FRAGMENT_LIMIT
    rules.append(Rule("A2-no-fragments", "No excess of broken kernels (as far as the sample shows)", nofrag,
                      ABRASION, "decisive", {"fragment_excess": fx},
                      f"upper 95% bound of the excess broken share < {NO_FRAGMENT_LIMIT:g}",
                      text=(f"excess broken share {fx.fmt()}: at most {100 * _hi(fx):.1f}%"
                            if fx.known else "no fragment share")))
    low_imp = imp_known and _hi(imp) <= IMPACT_SHARE
    rules.append(Rule("A5-gentle-contacts", "DEM contacts stay below the breakage speed", bool(low_imp),
                      ABRASION, "support", {"impact_share": imp if imp_known else None},
                      f"upper bound of the share above 10 m/s <= {IMPACT_SHARE:g}", available=imp_known,
                      text=(f"share above 10 m/s {imp.fmt()}" if imp_known else na_dem or "DEM unavailable")))
    ratio = archard.get("ratio") if archard else None
    agree = isinstance(ratio, Estimate) and ratio.known and _lo(ratio) <= ARCHARD_AGREE[1] \
        and _hi(ratio) >= ARCHARD_AGREE[0]
    rules.append(Rule("C1-archard-rate", "Archard rate matches the measured mass loss", bool(agree), ABRASION,
                      "check", {"ratio_dem_over_measured": ratio,
                                "implied_K": archard.get("implied_K") if archard else None},
                      f"95% interval of DEM/measured overlaps [{ARCHARD_AGREE[0]:g}, {ARCHARD_AGREE[1]:g}]",
                      available=isinstance(ratio, Estimate),
                      text=(f"DEM/measured abrasion rate {ratio.fmt()}, implied K "
                            f"{archard['implied_K'].fmt()}" if isinstance(ratio, Estimate)
                            else na_dem or "no DEM abrasion rate")))
    expl = pred.get("shift_explained") if pred else None
    closes = isinstance(expl, Estimate) and expl.known and _lo(expl) <= SHIFT_EXPLAINED[1] \
        and _hi(expl) >= SHIFT_EXPLAINED[0]
    rules.append(Rule("C2-shift-explained", "The wear prediction accounts for the measured shift", bool(closes),
                      ABRASION, "check",
                      {"shift_explained": expl, "predicted_median_shift_mm": pred.get("median_shift") if pred else None,
                       "ks_distance": pred.get("ks_distance") if pred else None},
                      f"95% interval of predicted/measured median shift overlaps "
                      f"[{SHIFT_EXPLAINED[0]:g}, {SHIFT_EXPLAINED[1]:g}]",
                      available=isinstance(expl, Estimate),
                      text=(f"the DEM wear ({prediction.get('geometry')}) accounts for {expl.fmt()} of the "
                            f"measured median shift; KS distance predicted vs measured "
                            f"{pred['ks_distance'].fmt()}" if isinstance(expl, Estimate)
                            else na_dem or _no_prediction(prediction))))

    if longer:
        mech = INCONCLUSIVE
    elif f1 or f2 or p2:
        mech = FRAGMENTATION
    elif f3 and (f4 or f5):
        mech = FRAGMENTATION
    elif f3 or f4 or f5:
        mech = INCONCLUSIVE
    elif not reduced:
        mech = INCONCLUSIVE
    elif nofrag:
        mech = ABRASION
    else:
        mech = INCONCLUSIVE
    return _finish(rules, mech, dem, prediction, archard)


def _not_assessed(dem: dict | None) -> str | None:
    """'not assessed (reason)' when a DEM set was given but cannot stand for the experiment."""
    if dem and dem.get("available") and dem.get("assessed") is False:
        return f"not assessed ({dem.get('not_assessed_reason') or 'the DEM input is not a prediction'})"
    return None


def _no_prediction(prediction: dict | None) -> str:
    why = (prediction or {}).get("reason")
    return f"no wear prediction ({why})" if why else "no wear prediction (DEM unavailable)"


def _finish(rules, mech, dem, prediction, archard) -> Verdict:
    by = {r.id: r for r in rules}
    reasons: list[str] = []
    gates = [r for r in rules if r.role == "gate" and r.fired]
    if any(gates):
        mech = INCONCLUSIVE
        reasons += [r.text for r in gates]
    elif mech == FRAGMENTATION:
        reasons += [r.text for r in rules if r.fired and r.points_to == FRAGMENTATION]
    elif mech == ABRASION:
        reasons += [by[k].text for k in ("A1-shift", "A2-no-fragments") if k in by]
        reasons += [r.text for r in rules if r.id in ("F2-second-mode", "F3-broadening", "F5-gap-graded")]
        reasons += [r.text for r in rules if r.id in ("A5-gentle-contacts",) and r.available]
    else:
        sup = [r for r in rules if r.fired and r.points_to == FRAGMENTATION]
        if sup:
            reasons.append("mixed signals: " + "; ".join(r.text for r in sup)
                           + "; but no broken kernels or second mode to settle it")
        elif "A1-shift" in by and not by["A1-shift"].fired:
            reasons.append("no measurable size reduction: " + by["A1-shift"].text)
        elif "A2-no-fragments" in by and not by["A2-no-fragments"].fired:
            reasons.append("the sample cannot rule out breakage: " + by["A2-no-fragments"].text
                           + f" (need the upper bound below {NO_FRAGMENT_LIMIT:g}); measure more kernels")
    dem_ok = bool(dem and dem.get("available"))
    na = _not_assessed(dem)
    if na:
        basis = f"photos only; DEM {na}"
        reasons.append(f"DEM findings {na}: the verdict uses the photo evidence only")
    elif dem_ok:
        basis = "photos and DEM"
    else:
        basis = "photos only"
        reasons.append("DEM evidence unavailable (" + ((dem or {}).get("reason") or "not run")
                       + "): the verdict uses the photo evidence only")
    closure = na or "not assessed"
    c1, c2 = by.get("C1-archard-rate"), by.get("C2-shift-explained")
    if c2 is not None and c2.available and not na:
        closure = "closed" if c2.fired else "not closed"
        reasons.append(c2.text)
    if c1 is not None and c1.available and not na:
        reasons.append(c1.text)
    return Verdict(mech, reasons, rules, basis, closure)


RULE_IDS = ("G1-sample-size", "G2-failed-photos", "G3-longer-after", "F1-excess-fragments", "F2-second-mode",
            "F3-broadening", "F4-breakage-impacts", "F5-gap-graded", "P2-tail-not-predicted", "A1-shift",
            "A2-no-fragments", "A5-gentle-contacts", "C1-archard-rate", "C2-shift-explained")
