import numpy as np
import pytest

from pipelines import wear


def test_no_wear_keeps_length():
    L = np.array([6.6, 5.0, 7.2])
    assert np.allclose(wear.worn_length(L, L / 3, 0.0, "uniform"), L)
    assert np.allclose(wear.worn_length(L, L / 3, 0.0, "tips"), L)


@pytest.mark.parametrize("geometry", ("uniform", "tips"))
def test_worn_volume_is_removed(geometry):
    L, W, dv = 6.6, 2.2, 2.0
    v0 = wear.ellipsoid_volume(L, W)
    new = wear.worn_length(L, W, dv, geometry)
    if geometry == "uniform":
        d = (L - new) / 2
        left = wear.ellipsoid_volume(L - 2 * d, W - 2 * d)
    else:
        h = (L - new) / 2
        a, b = L / 2, W / 2
        cap = np.pi * b * b * (h - (a ** 3 - (a - h) ** 3) / (3 * a * a))
        left = v0 - 2 * cap
    assert left == pytest.approx(v0 - dv, rel=1e-9)


def test_uniform_recession_thin_layer_close_to_surface_area():
    # thin layer: the model's dV/dd = 4/3 pi b (b + 2a), within 6 % of the true
    # surface area S of the 6.6 x 2.2 spheroid (docs/verdict.md states this)
    L, W = 6.6, 2.2
    a, b = L / 2, W / 2
    e = np.sqrt(1 - b * b / (a * a))
    S = 2 * np.pi * b * b * (1 + a / (b * e) * np.arcsin(e))
    dv = 0.01
    d = (L - wear.worn_length(L, W, dv, "uniform")) / 2
    assert d == pytest.approx(dv / (4 / 3 * np.pi * b * (b + 2 * a)), rel=1e-3)
    assert d == pytest.approx(dv / S, rel=0.06)


def test_tips_shortens_more_than_uniform_and_whole_loss_removes_kernel():
    assert wear.worn_length(6.6, 2.2, 1.0, "tips") < wear.worn_length(6.6, 2.2, 1.0, "uniform")
    assert wear.worn_length(6.6, 2.2, 1e3, "uniform") == 0.0


def test_bad_geometry_and_width():
    with pytest.raises(ValueError, match="unknown wear geometry"):
        wear.worn_length(6.6, 2.2, 1.0, "chips")
    with pytest.raises(ValueError, match="width exceeds"):
        wear.worn_length(2.0, 3.0, 0.1)


# ------------------------------------------------------------------ dem geometry
SEG5 = np.array([[-1, -0.6], [-0.6, -0.2], [-0.2, 0.2], [0.2, 0.6], [0.6, 1.0]])   # the mill's 5-sphere grain


def _profile(share):
    return wear.WearProfile(SEG5, np.asarray(share, float))


def test_zone_area_closed_form_sums_to_the_spheroid_and_matches_quadrature():
    a, b = 3.3, 1.1
    e = np.sqrt(1 - b * b / (a * a))
    S = 2 * np.pi * b * b * (1 + a / (b * e) * np.arcsin(e))
    zones = wear.zone_area(a, b, SEG5[:, 0], SEG5[:, 1])
    assert zones.sum() == pytest.approx(S, rel=1e-12)
    # sphere: zones of equal height have equal area (Archimedes), 2 pi R h
    assert wear.zone_area(1.0, 1.0, -0.2, 0.2) == pytest.approx(2 * np.pi * 0.4, rel=1e-12)


def test_dem_all_wear_on_one_end_sphere_shortens_by_its_depth_only():
    # a thin layer (1e-5 of the volume): to first order the end segment recedes by dV / A_end
    L, W = 6.6, 2.2
    dv = 1e-5 * wear.ellipsoid_volume(L, W)
    a_end = wear.zone_area(3.3, 1.1, 0.6, 1.0)
    new_l, new_w = wear.worn_dimensions(L, W, dv, "dem", _profile([0, 0, 0, 0, 1]))
    assert L - new_l == pytest.approx(dv / a_end, rel=1e-4)
    assert new_w == pytest.approx(W, abs=1e-12)            # the equator is not in the end segment


def test_dem_equal_wear_on_all_spheres():
    L, W = 6.6, 2.2
    dv = 1e-5 * wear.ellipsoid_volume(L, W)
    zones = wear.zone_area(3.3, 1.1, SEG5[:, 0], SEG5[:, 1])
    d = dv / 5 / zones                                       # first-order depth of each segment
    new_l, new_w = wear.worn_dimensions(L, W, dv, "dem", _profile([1, 1, 1, 1, 1]))
    assert L - new_l == pytest.approx(d[0] + d[-1], rel=1e-4)
    assert W - new_w == pytest.approx(2 * d[2], rel=1e-4)


def test_dem_pure_width_loss():
    L, W = 6.6, 2.2
    dv = 1e-5 * wear.ellipsoid_volume(L, W)
    d_mid = dv / wear.zone_area(3.3, 1.1, -0.2, 0.2)
    new_l, new_w = wear.worn_dimensions(L, W, dv, "dem", _profile([0, 0, 1, 0, 0]))
    assert new_l == pytest.approx(L, abs=1e-12)
    assert W - new_w == pytest.approx(2 * d_mid, rel=1e-4)


def test_dem_on_a_sphere_is_an_exact_shell():
    # Steiner's formula is exact for a uniform inner parallel body: a ball of radius R that loses
    # dV uniformly keeps a ball of radius (R^3 - 3 dV / 4 pi)^(1/3), at any depth below R
    R = 1.5
    v0 = 4 / 3 * np.pi * R ** 3
    seg = np.array([[-1.0, -0.5], [-0.5, 0.5], [0.5, 1.0]])
    share = wear.zone_area(R, R, seg[:, 0], seg[:, 1]) / (4 * np.pi * R * R)   # equal depth everywhere
    for frac in (0.01, 0.3, 0.9):
        r_new = (R ** 3 - 3 * frac * v0 / (4 * np.pi)) ** (1 / 3)
        new_l, new_w = wear.worn_dimensions(2 * R, 2 * R, frac * v0, "dem", wear.WearProfile(seg, share))
        assert new_l == pytest.approx(2 * r_new, rel=1e-6)
        assert new_w == pytest.approx(2 * r_new, rel=1e-4)   # the width comes from a 0.5 degree grid


def test_dem_between_the_bounds_and_volume_loss_monotone():
    L, W = np.full(4, 6.6), np.full(4, 2.2)
    dv = np.array([0.2, 0.5, 1.0, 1.34])
    prof = _profile([0.19, 0.19, 0.23, 0.2, 0.19])
    dem_l = wear.worn_length(L, W, dv, "dem", prof)
    assert np.all(np.diff(dem_l) < 0)
    assert np.all(dem_l > wear.worn_length(L, W, dv, "tips"))
    assert wear.worn_length(6.6, 2.2, 1e3, "dem", prof) == 0.0


def test_dem_needs_a_profile_and_a_valid_one():
    with pytest.raises(ValueError, match="needs the DEM's wear profile"):
        wear.worn_length(6.6, 2.2, 1.0, "dem")
    with pytest.raises(ValueError, match="segments must run contiguously from -1 to 1"):
        wear.WearProfile(np.array([[-1, 0.0], [0.1, 1.0]]), [1, 1])
    with pytest.raises(ValueError, match="shares must be finite, >= 0 and not all 0"):
        wear.WearProfile(SEG5, [0, 0, -1, 0, 2])
    with pytest.raises(ValueError, match="5 segments but 2 shares"):
        wear.WearProfile(SEG5, [1, 1])
