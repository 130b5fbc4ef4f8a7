import numpy as np
import pytest

from pipelines import wear


def test_no_wear_keeps_length():
    L = np.array([6.6, 5.0, 7.2])
    assert np.allclose(wear.worn_length(L, L / 3, 0.0, "uniform"), L)
    assert np.allclose(wear.worn_length(L, L / 3, 0.0, "tips"), L)


@pytest.mark.parametrize("geometry", wear.GEOMETRIES)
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
