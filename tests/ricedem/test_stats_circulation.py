"""Per-grain wear over long times from a short window (ricedem.stats.circulation),
against processes whose statistics are known in closed form."""
import math

import numpy as np
import pytest

from ricedem.stats import circulation as C


def ar1(rng, n_chunks, n_grains, phi, sd, mean):
    """Stationary AR(1) per grain: gamma(k) = sd^2 phi^k, plus a mean."""
    x = np.empty((n_chunks, n_grains))
    x[0] = rng.normal(0, sd, n_grains)
    e = sd * math.sqrt(1 - phi * phi)
    for c in range(1, n_chunks):
        x[c] = phi * x[c - 1] + rng.normal(0, e, n_grains)
    return x + mean


def test_autocovariance_and_tail_of_an_ar1_process():
    rng = np.random.default_rng(1)
    phi, sd, delta = 0.8, 2.0, 0.015
    w = ar1(rng, 200, 4000, phi, sd, 10.0)
    g = C.autocovariance(w, 20)
    expected = sd * sd * phi ** np.arange(21)
    assert np.allclose(g, expected, atol=0.03 * sd * sd)       # 800k samples: a few % of sd^2
    amp, tau = C.fit_tail(g, delta, k_min=1)
    assert tau == pytest.approx(-delta / math.log(phi), rel=0.05)
    assert amp == pytest.approx(sd * sd, rel=0.05)


def test_variance_of_total_is_the_closed_form_sum():
    # gamma measured to lag 3, exponential beyond: the sum is done by hand here
    g = np.array([4.0, 2.0, 1.0, 0.5])
    amp, tau, delta = 0.5 / 0.5 ** 3, -0.01 / math.log(0.5), 0.01   # tail continues gamma(k) = 4 * 0.5^k
    n = 10
    full = np.array([4.0 * 0.5 ** k for k in range(n)])
    closed = n * full[0] + 2 * sum((n - k) * full[k] for k in range(1, n))
    assert C.variance_of_total(n, g, amp, tau, delta) == pytest.approx(closed, rel=1e-12)
    # white noise: Var grows like n, so the CV falls like 1/sqrt(n)
    assert C.variance_of_total(50, [3.0, 0.0], 0.0, 1.0, 0.01) == pytest.approx(150.0)
    with pytest.raises(ValueError, match="n_chunks must be > 0"):
        C.variance_of_total(0, g, amp, tau, delta)


def test_model_matches_measured_spread_inside_the_window_and_extends_it():
    # telegraph-like in/out: each grain wears only while "in" (20 % of the time, dwell 10 chunks)
    rng = np.random.default_rng(2)
    n_chunks, n_grains, delta = 400, 3000, 0.015
    inside = np.zeros((n_chunks, n_grains), bool)
    state = rng.random(n_grains) < 0.2
    k_out, k_in = 0.1, 0.1 * 0.2 / 0.8
    for c in range(n_chunks):
        inside[c] = state
        flip = rng.random(n_grains)
        state = np.where(state, flip >= k_out, flip < k_in)
    w = inside * rng.gamma(4.0, 1.0, (n_chunks, n_grains)) * 1e-13
    block, rows = C.analyse(w[:200], delta, presence=inside[:200].astype(float), grain_mass_kg=2.2e-5)
    inner = [r for r in rows if not math.isnan(r["cv_measured"])]
    for r in inner:
        assert r["cv_model"] == pytest.approx(r["cv_measured"], rel=0.05), r
    # beyond the 200-chunk window: the model against the spread measured on the full 400 chunks
    for n in (300, 400):
        cv_true, _ = C.cv_measured(w, n)
        assert C.cv_model(n * delta, block) == pytest.approx(cv_true, rel=0.12), n
    # circulation figures: 20 % inside, exits at k_out per chunk from the inside grains
    assert block["chamber_fraction"] == pytest.approx(0.2, abs=0.01)
    assert block["mean_chamber_time_per_pass_s"] == pytest.approx(delta / k_out, rel=0.08)
    assert block["mass_flow_g_s"] == pytest.approx(block["exits_per_s"] * 2.2e-2, rel=1e-12)


def test_circulation_counts_exits_on_a_scripted_presence():
    # one grain: in for chunks 0-2, out 3-4, in 5, out 6; another always out
    p = np.array([[1, 1, 1, 0, 0, 1, 0], [0, 0, 0, 0, 0, 0, 0]], float).T
    f = C.circulation_figures(p, 0.01, grain_mass_kg=1e-5)
    assert f["exits"] == 2
    assert f["exits_per_s"] == pytest.approx(2 / 0.06)
    assert f["mean_chamber_time_per_pass_s"] == pytest.approx(0.04 / 2)   # 4 chunks inside before the end
    assert f["chamber_fraction"] == pytest.approx(4 / 14)


def test_analyse_refuses_a_window_of_too_few_chunks():
    with pytest.raises(ValueError, match="3 chunks in the averaging window; need >= 4"):
        C.analyse(np.ones((3, 10)), 0.01)
