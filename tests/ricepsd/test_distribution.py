import math

import numpy as np
import pytest

from ricepsd import distribution as D


def test_hazen_quantiles_on_known_sample():
    s = np.arange(1, 11, dtype=float)  # 1..10, Hazen position of value k is (k - 0.5) / 10
    c = D.characteristic_sizes(s)
    assert c["D10"] == pytest.approx(1.5)
    assert c["D30"] == pytest.approx(3.5)
    assert c["D60"] == pytest.approx(6.5)
    assert c["CU"] == pytest.approx(6.5 / 1.5)
    assert c["CC"] == pytest.approx(3.5 ** 2 / (6.5 * 1.5))


def test_quantiles_converge_to_normal_distribution():
    rng = np.random.default_rng(3)
    s = rng.normal(6.6, 0.35, 200_000)
    c = D.characteristic_sizes(s)
    from scipy.stats import norm
    for p in (10, 30, 60):
        assert c[f"D{p}"] == pytest.approx(6.6 + 0.35 * norm.ppf(p / 100), abs=0.005)


def test_one_kernel_is_well_defined():
    c = D.characteristic_sizes([6.2])
    assert c["n"] == 1 and c["D10"] is None and c["D30"] is None and c["D60"] is None
    assert c["CU"] is None and c["CC"] is None
    assert any("D10 undefined" in n for n in c["notes"])


def test_too_few_for_d10_but_enough_for_d60():
    c = D.characteristic_sizes([5.0, 6.0, 7.0, 8.0, 9.0])
    assert c["D10"] is None and c["D30"] is not None and c["D60"] is not None
    assert c["CU"] is None and c["CC"] is None
    assert "D10 undefined: 5 kernel(s), needs at least 10" in c["notes"]


@pytest.mark.parametrize("p,need", [(10, 10), (30, 4), (60, 3)])
def test_min_kernels(p, need):
    assert D.min_kernels_for(p) == need


def test_all_same_size():
    c = D.characteristic_sizes([6.0] * 50)
    assert c["D10"] == c["D30"] == c["D60"] == 6.0
    assert c["CU"] == 1.0 and c["CC"] == 1.0
    hist, summ = D.summarize([6.0] * 50, 0.25)
    assert summ["binned"]["D10"] == pytest.approx(6.0 + 0.1 * 0.25)
    assert summ["mode_center_mm"] == pytest.approx(6.125)
    assert summ["std_mm"] == 0.0


def test_empty_sample():
    hist, summ = D.summarize([], 0.25)
    assert summ["n_kernels"] == 0 and summ["D10"] is None and summ["mode_center_mm"] is None
    assert summ["mean_mm"] is None and "no kernels measured" in summ["notes"]
    assert hist.n == 0


def test_histogram_edges_and_fractions():
    s = [5.0, 5.1, 5.24, 5.25, 6.0]
    h = D.histogram(s, 0.25)
    assert h.lower_mm[0] == 5.0 and h.upper_mm[-1] == pytest.approx(6.25)
    assert list(h.count) == [3, 1, 0, 0, 1]  # 5.25 falls in [5.25, 5.5), 6.0 in [6.0, 6.25)
    assert h.number_fraction.sum() == pytest.approx(1.0)
    assert h.cumulative_undersize[-1] == pytest.approx(1.0)


def test_binned_reading_by_linear_interpolation():
    # 10 kernels: 2 in [5, 5.25), 8 in [5.25, 5.5)
    s = [5.1] * 2 + [5.3] * 8
    h = D.histogram(s, 0.25)
    b = D.binned_characteristic_sizes(h)
    # curve: (5.0, 0) -> (5.25, 0.2) -> (5.5, 1.0)
    assert b["D10"] == pytest.approx(5.0 + 0.1 / 0.2 * 0.25)
    assert b["D30"] == pytest.approx(5.25 + 0.1 / 0.8 * 0.25)
    assert b["D60"] == pytest.approx(5.25 + 0.4 / 0.8 * 0.25)


def test_binned_and_individual_agree_for_fine_bins():
    rng = np.random.default_rng(0)
    s = rng.normal(5.6, 0.4, 20_000)
    h, summ = D.summarize(s, 0.01)
    for k in ("D10", "D30", "D60"):
        assert summ["binned"][k] == pytest.approx(summ[k], rel=2e-3)


def test_bad_bin_width():
    with pytest.raises(ValueError, match="bin width must be a positive number of mm"):
        D.histogram([1.0], 0.0)


def test_negative_size_refused():
    with pytest.raises(ValueError, match="non-negative"):
        D.characteristic_sizes([-1.0, 2.0])


def test_nan_sizes_are_ignored():
    c = D.characteristic_sizes([np.nan] + list(range(1, 11)))
    assert c["n"] == 10 and not math.isnan(c["D10"])
