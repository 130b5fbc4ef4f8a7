import numpy as np
import pytest

from pipelines import evidence as E
from pipelines import synthetic as S


def _ev(before, after, widths=None, n_boot=400, seed=0):
    return E.size_evidence(E.SizeInputs(before, after, widths, n_boot, seed))


def test_known_shift_inside_intervals():
    rng = np.random.default_rng(3)
    b = rng.normal(6.4, 0.35, 600)
    a = rng.normal(6.0, 0.35, 600)
    ev, _ = _ev(b, a)
    for key, truth in (("median_shift", -0.4), ("mode_shift", -0.4)):
        e = ev[key]
        assert e.lo < truth < e.hi, key
    assert ev["median_shift"].hi < 0
    assert ev["iqr_ratio"].lo < 1 < ev["iqr_ratio"].hi
    # D10 of N(6.4, 0.35) is 6.4 - 1.2816 * 0.35
    assert ev["D10_before"].lo < 6.4 - 1.2816 * 0.35 < ev["D10_before"].hi


def test_same_seed_same_numbers_and_dvalues_match_ricepsd_definition():
    rng = np.random.default_rng(4)
    b, a = rng.normal(6.4, 0.3, 200), rng.normal(6.2, 0.3, 200)
    e1, _ = _ev(b, a)
    e2, _ = _ev(b, a)
    assert e1["median_shift"].to_dict() == e2["median_shift"].to_dict()
    s = np.sort(b)
    n = s.size
    hazen = np.interp(0.6 * n, np.arange(1, n + 1) - 0.5, s)
    assert e1["D60_before"].value == pytest.approx(hazen)


def test_fragment_share_and_second_mode():
    b = S.whole_kernels(400, seed=1)
    f = S.fragmented(b, 0.3, seed=2)
    ev, _ = _ev(b["major_mm"], f["major_mm"])
    broken = 2 * 0.3 / (1 + 0.3)  # pieces per kernel after breakage, all below 3/4 of the mode
    assert ev["fragment_excess"].lo < broken < ev["fragment_excess"].hi
    sm = ev["second_mode_after"]
    assert sm["p_value"] < 0.05 and sm["second_mode_mm"] < sm["main_mode_mm"]
    assert 1.5 < sm["second_mode_mm"] < 4.5
    assert ev["second_mode_before"]["p_value"] > 0.05


def test_no_fragments_interval_is_not_degenerate():
    e = E.share_difference(0, 60, 0, 400)
    assert e.value == 0 and e.hi > 0.03  # 0 of 60 cannot prove "under 3 %"
    assert E.share_difference(0, 2000, 0, 2000).hi < 0.005


def test_silverman_unimodal_normal_not_rejected():
    rng = np.random.default_rng(7)
    x = rng.normal(6.4, 0.35, 500)
    grid = E.Grid.covering(x)
    assert E.silverman_test(x, grid, rng)["p_value"] > 0.05
    y = np.concatenate([rng.normal(6.4, 0.3, 400), rng.normal(3.0, 0.3, 100)])
    assert E.silverman_test(y, E.Grid.covering(y), rng)["p_value"] < 0.01


def test_impact_share_from_counts_and_from_pdf():
    e = E.impact_share([], [], share_above=0.0, n_sampled=100000)
    assert e.value == 0 and 0 < e.hi < 1e-4
    v = np.linspace(0, 20, 2001)
    f = np.where(v > 10, 0.1 / 10, 0.9 / 10)  # 10 % above 10 m/s
    assert E.impact_share(v, f).value == pytest.approx(0.1, abs=2e-3)
    v2 = np.linspace(0, 5, 100)
    assert E.impact_share(v2, np.ones_like(v2)).value == 0.0


def test_archard_ratio_and_implied_k():
    rng = np.random.default_rng(0)
    out = E.archard_comparison(0.2, 0.01, 0.16, 0.008, 0.04, rng)
    assert out["ratio"].value == pytest.approx(1.25)
    assert out["implied_K"].value == pytest.approx(0.032)
    assert out["ratio"].lo < 1.25 < out["ratio"].hi
    assert out["implied_K"].lo < 0.032 < out["implied_K"].hi


def test_prediction_recovers_an_imposed_uniform_recession():
    """After = before worn by exactly the DEM's volume: the prediction must match it."""
    from pipelines import wear
    rng = np.random.default_rng(11)
    b = S.whole_kernels(500, seed=11)
    L, W = b["major_mm"].to_numpy(), b["minor_mm"].to_numpy()
    rates = np.full(800, 3.0e-11)  # m3/s per grain
    t = 60.0
    after = wear.worn_length(L, W, rates[0] * t * 1e9, "uniform")
    inp = E.SizeInputs(L, after, W, 400, 0)
    ev, internals = E.size_evidence(inp)
    pred = E.prediction_evidence(ev, internals, inp, E.WearInputs(rates, t))
    q = pred["dem"]
    assert q["shift_explained"].lo < 1.0 < q["shift_explained"].hi
    assert q["ks_distance"].value < 0.02
    assert q["tail_excess"].hi < 0.03
    assert pred["width_source"] == "measured minor axis"
    # a tenth of the wear explains a tenth of the shift
    pred2 = E.prediction_evidence(ev, internals, inp, E.WearInputs(rates * 0.1, t))
    assert pred2["dem"]["shift_explained"].value == pytest.approx(0.1, abs=0.02)
    assert pred2["dem"]["shift_explained"].hi < 0.5


def test_median_shift_interval_covers_the_truth_about_95_percent():
    hits = 0
    trials = 40
    for k in range(trials):
        rng = np.random.default_rng(100 + k)
        b = rng.normal(6.4, 0.35, 200)
        a = rng.normal(6.1, 0.35, 200)
        ev, _ = E.size_evidence(E.SizeInputs(b, a, None, 300, k))
        hits += ev["median_shift"].lo < -0.3 < ev["median_shift"].hi
    assert hits >= 33  # binomial(40, 0.95): P(hits < 34) ~ 1.5 %


def test_prediction_ks_matches_scipy_and_tips_shortens_more():
    from scipy.stats import ks_2samp
    b = S.whole_kernels(300, seed=21)
    a = S.abraded(b, 0.3, seed=22)
    inp = E.SizeInputs(b["major_mm"].to_numpy(), a["major_mm"].to_numpy(), b["minor_mm"].to_numpy(), 200, 0)
    ev, internals = E.size_evidence(inp)
    rates = np.random.default_rng(0).gamma(2.0, 1e-11, 500)
    uni = E.prediction_evidence(ev, internals, inp, E.WearInputs(rates, 60.0, "uniform"))["dem"]
    tip = E.prediction_evidence(ev, internals, inp, E.WearInputs(rates, 60.0, "tips"))["dem"]
    assert uni["ks_distance"].value == pytest.approx(ks_2samp(uni["sizes_mm"], a["major_mm"]).statistic)
    assert tip["median_shift"].value < uni["median_shift"].value < 0


def test_tail_rule_not_fooled_when_the_prediction_misses_the_shift():
    # after = a 1 mm abrasion shift, the DEM wear almost nothing: the prediction misses the shift,
    # but the measured tail has the same shape as the predicted one, so no "tail the prediction lacks"
    b = S.whole_kernels(500, seed=31)
    a = S.abraded(b, 1.0, seed=32)
    inp = E.SizeInputs(b["major_mm"].to_numpy(), a["major_mm"].to_numpy(), b["minor_mm"].to_numpy(), 200, 0)
    ev, internals = E.size_evidence(inp)
    q = E.prediction_evidence(ev, internals, inp, E.WearInputs(np.full(300, 1e-14), 60.0))["dem"]
    assert q["shift_explained"].hi < 0.05
    assert abs(q["tail_excess"].value) < 0.01 and q["tail_excess"].lo < 0.03
    # with real fragments the tail rule does see them
    f = S.fragmented(b, 0.3, shift_mm=1.0, seed=33)
    inp2 = E.SizeInputs(b["major_mm"].to_numpy(), f["major_mm"].to_numpy(), b["minor_mm"].to_numpy(), 200, 0)
    ev2, internals2 = E.size_evidence(inp2)
    q2 = E.prediction_evidence(ev2, internals2, inp2, E.WearInputs(np.full(300, 1e-14), 60.0))["dem"]
    assert q2["tail_excess"].lo > 0.2
