"""Block averages, steady state, the Eq. (7) line fit, velocity PDF, porosity."""
import numpy as np
import pytest

from ricedem.stats import (VelocityHistogram, block_mean, block_ratio, block_slices,
                           detect_steady_state, fit_line, is_steady, porosity)


def test_block_slices_cover_everything():
    sl = block_slices(10, 3)
    assert [(s.start, s.stop) for s in sl] == [(0, 3), (3, 7), (7, 10)]
    with pytest.raises(ValueError, match="cannot fill"):
        block_slices(2, 3)


def test_block_mean_hand_values():
    x = np.array([1.0, 1.0, 3.0, 3.0])
    m, e = block_mean(x, 2)
    # block means 1 and 3: std(ddof=1) = sqrt(2), / sqrt(2) = 1
    assert m == pytest.approx(2.0) and e == pytest.approx(1.0)


def test_block_error_of_white_noise_matches_sigma_over_sqrt_n():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, 20000)
    _, e = block_mean(x, 20)
    # true stderr 1/sqrt(20000) = 0.00707; with 20 blocks the estimate scatters ~16 %
    assert e == pytest.approx(1 / np.sqrt(20000), rel=0.4)


def test_block_error_grows_with_correlation():
    rng = np.random.default_rng(2)
    # AR(1) with phi = 0.95: integrated correlation time (1+phi)/(1-phi) = 39 samples
    n, phi = 40000, 0.95
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = 0
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    sigma_x = 1 / np.sqrt(1 - phi**2)
    naive = sigma_x / np.sqrt(n)
    _, err = block_mean(x, 20)
    assert err == pytest.approx(naive * np.sqrt((1 + phi) / (1 - phi)), rel=0.4)


def test_block_ratio():
    num = np.array([2.0, 4.0, 6.0, 6.0])
    den = np.array([1.0, 1.0, 2.0, 2.0])
    r, e = block_ratio(num, den, 2)
    assert r == pytest.approx(18 / 6)
    # block ratios 6/2 = 3 and 12/4 = 3 -> zero spread
    assert e == pytest.approx(0.0)
    r, e = block_ratio(np.zeros(4), np.zeros(4), 2)
    assert np.isnan(r) and np.isnan(e)


def test_steady_state_of_constant_and_ramp():
    t = np.linspace(0, 4, 401)
    assert detect_steady_state(t, np.full_like(t, 2.0), window=0.5, t_min=0.5) == pytest.approx(0.5)
    assert detect_steady_state(t, 1.0 + t, window=0.5) is None


def test_steady_state_of_exponential_rise():
    # v = 1 - exp(-t/tau): drift over a window 2W starting at ts is about
    # exp(-ts/tau)*(1 - exp(-2W/tau)); below 5 % of the mean from about
    # ts = tau*ln((1-exp(-2W/tau))/0.05) = 0.5*ln(0.8647/0.05) = 1.43 s
    tau, w = 0.5, 0.5
    t = np.linspace(0, 6, 3001)
    v = 1 - np.exp(-t / tau)
    ts = detect_steady_state(t, v, window=w, rel_tol=0.05)
    assert 1.0 < ts < 1.6
    assert is_steady(t[(t >= ts) & (t <= ts + 2 * w)], v[(t >= ts) & (t <= ts + 2 * w)])
    early = (t >= ts - 0.2) & (t <= ts - 0.2 + 2 * w)
    assert not is_steady(t[early], v[early])


def test_steady_state_needs_every_series_flat():
    """A mill started from a faster mill's steady state: the mean speed drops at once and then
    creeps back up while the chamber refills. The speed alone passes the window test from
    t = 0 (the early drop offsets the rise); with the hold-up as a second series the steady
    state starts once the refill has (nearly) ended."""
    t = np.linspace(0, 1.2, 241)                                     # every 5 ms
    speed = 0.30 + 0.02 * (1 - np.exp(-t / 0.25))
    speed[t < 0.04] = 0.46                                           # the drop in the first 40 ms
    holdup = 1440 + 230 * (1 - np.exp(-t / 0.2))                     # 1440 -> 1670 grains
    assert detect_steady_state(t, speed, window=0.25) < 0.05      # inside the drop itself
    ts = detect_steady_state(t, np.array([speed, holdup]), window=0.25)
    # the hold-up's rise left after ts, 230 exp(-ts/0.2), is ~5 % of the charge from ts ~ 0.17 s
    assert 0.12 < ts < 0.3
    assert ts == detect_steady_state(t, holdup, window=0.25)
    with pytest.raises(ValueError, match="differ"):
        detect_steady_state(t, np.array([speed[:-1], holdup[:-1]]), window=0.25)


def test_fit_exact_line_and_seed_numbers():
    n = np.array([700.0, 1050.0, 1400.0])
    f = fit_line(n, 2.147e-4 * n - 0.1077)
    assert f.p1 == pytest.approx(2.147e-4) and f.p2 == pytest.approx(-0.1077)
    assert f.r2 == pytest.approx(1.0)
    assert f.p1_err == pytest.approx(0.0, abs=1e-12)
    # the seed's quoted rates at the three speeds
    assert f.predict(n) == pytest.approx([0.0426, 0.1177, 0.1929], abs=1e-4)


def test_fit_residual_errors_hand_computed():
    x = np.array([0.0, 1.0, 2.0])
    y = np.array([0.0, 2.0, 2.0])
    f = fit_line(x, y)
    # slope 1, intercept 1/3, residuals (-1/3, 2/3, -1/3): SSres = 2/3, SStot = 8/3
    assert f.p1 == pytest.approx(1.0) and f.p2 == pytest.approx(1 / 3)
    assert f.r2 == pytest.approx(1 - (2 / 3) / (8 / 3))
    # s^2 = SSres/(n-2) = 2/3; var(p1) = s^2 / Sxx = (2/3)/2 = 1/3
    assert f.p1_err == pytest.approx(np.sqrt(1 / 3))
    assert f.error_source == "residuals"


def test_fit_weighted_by_sigma():
    x = np.array([0.0, 1.0, 2.0])
    y = np.array([0.0, 1.0, 2.0])
    f = fit_line(x, y, sigma=[0.1, 0.1, 0.1])
    # var(p1) = sigma^2 / Sxx = 0.01/2
    assert f.p1_err == pytest.approx(np.sqrt(0.005))
    assert f.error_source == "sigma"
    with pytest.raises(ValueError, match="distinct"):
        fit_line([1.0, 1.0], [0.0, 1.0])


def test_velocity_histogram():
    h = VelocityHistogram(v_max=12.0, bins=120)
    v = np.array([0.05, 0.15, 0.15, -0.25, 10.5, 13.0])
    h.add(v)
    assert h.share_above() == pytest.approx(2 / 6)
    d = h.density()
    assert (d * np.diff(h.edges)).sum() == pytest.approx(5 / 6)   # 13 m/s overflows
    assert h.mode() == pytest.approx(0.15)


def test_porosity_eq6():
    assert porosity(10, 1e-6, 5e-8) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="region volume"):
        porosity(1, 0.0, 1e-9)
