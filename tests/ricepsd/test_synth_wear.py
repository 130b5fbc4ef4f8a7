"""Tests of the kernel abrasion process (Firey's Gauss-curvature flow)."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from ricepsd import synth as s
from ricepsd import synth_wear as w


def _rice(seed=1):
    return s.kernel_outline(6.6, 2.2, rng=np.random.default_rng(seed))


def _turning(p):
    e = np.roll(p, -1, axis=0) - p
    f = np.roll(e, -1, axis=0)
    return np.arctan2(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0], (e * f).sum(axis=1))


def _outside(q, p):
    """Largest distance of a vertex of q outside the convex polygon p (CCW)."""
    e = np.roll(p, -1, axis=0) - p
    nrm = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return float(((q[:, None, :] - p[None, :, :]) * nrm[None]).sum(-1).max())


# --------------------------------------------------------------------------
# volume of revolution
# --------------------------------------------------------------------------

def test_revolved_volume_of_a_sphere_and_of_an_off_axis_disc():
    n = 4096
    # circle on the axis: the sphere (the inscribed polygon is a bit smaller)
    v = w.revolved_volume(s.ellipse_polygon(1.5, 1.5, n, center=(0.7, 0.0)))
    assert v == pytest.approx(4.0 / 3.0 * math.pi * 1.5 ** 3, rel=2e-6)
    # a disc of radius r at distance d > r from the axis lies in one half:
    # Pappus gives 2 pi d * pi r^2 for that half, 0 for the other, mean pi^2 r^2 d
    r, d = 0.5, 2.0
    p = s.ellipse_polygon(r, r, n, center=(0.0, d))
    assert w.revolved_volume(p) == pytest.approx(math.pi ** 2 * r ** 2 * d, rel=2e-6)
    # the same about a turned and shifted axis (the disc's image under it)
    ang = math.radians(30.0)
    u = (math.cos(ang), math.sin(ang))
    o = (1.0, -2.0)
    q = np.array(o) + np.outer(p[:, 0], u) + np.outer(p[:, 1], (-u[1], u[0]))
    assert w.revolved_volume(q, (o, u)) == pytest.approx(math.pi ** 2 * r ** 2 * d, rel=2e-6)
    # an outline crossing the axis: mean of the two halves' solids
    p = s.ellipse_polygon(1.0, 1.0, n, center=(0.0, 0.4))
    half = lambda a, b: math.pi * _abs_y_integral(a, b)  # noqa: E731
    assert w.revolved_volume(p) == pytest.approx(half(-0.6, 1.4), rel=1e-5)


def _abs_y_integral(lo, hi, cy=0.4):
    # integral of |y| dA over the unit disc centred at (0, cy), by quadrature
    y = np.linspace(lo, hi, 200001)
    chord = 2.0 * np.sqrt(np.clip(1.0 - (y - cy) ** 2, 0.0, None))
    return float(np.trapezoid(np.abs(y) * chord, y))


# --------------------------------------------------------------------------
# the flow
# --------------------------------------------------------------------------

def test_a_sphere_shrinks_as_r_cubed_equals_r0_cubed_minus_3ct():
    R0, c, t = 1.0, 0.7, 0.25
    centre = np.array([0.3, -0.2])
    p = s.ellipse_polygon(R0, R0, 128, center=centre)
    q = w.gauss_curvature_flow(p, t, c=c)
    r = np.hypot(*(q - centre).T)
    # every vertex of the circle has K = 1/R^2 exactly (circle through three
    # vertices, radial normal), so the polygon stays a circle about the same
    # centre; the only error is explicit Euler's, O(dt): 3e-4 here
    assert r.std() < 1e-12
    assert r.mean() == pytest.approx((R0 ** 3 - 3.0 * c * t) ** (1.0 / 3.0), rel=1e-3)


def test_removed_volume_fraction_hits_the_target():
    p = _rice()
    for f in (0.01, 0.08, 0.2):
        res = w.abrade(p, f, n_vertices=128)
        assert res.removed_fraction == pytest.approx(f, rel=1e-6)
        # recomputed independently from the polygons about the stated axis
        v0 = w.revolved_volume(p, res.axis)
        v1 = w.revolved_volume(res.outline, res.axis)
        assert v0 == pytest.approx(res.volume_before, rel=1e-12)
        assert 1.0 - v1 / v0 == pytest.approx(f, rel=1e-6)
    # before wear the axis is the longest chord, here the kernel's x axis
    assert abs(res.axis[1][1]) < 1e-3 and abs(res.axis[0][1]) < 0.05


def test_volume_falls_at_the_gauss_bonnet_rate():
    # integral K dA = 4 pi on a closed convex surface, so dV/dt = -4 pi c.
    # Measured ratio (volume lost) / (4 pi c t) - 1 at 8 % wear: spheroid
    # 3.3 x 1.1 +0.46 % at 128 vertices, +0.09 % at 256; rice outlines
    # (sharp germ facet) +0.5 to +0.8 % at 128, +0.1 to +0.3 % at 256.
    for p in (s.ellipse_polygon(3.3, 1.1, 128), _rice(2)):
        res = w.abrade(p, 0.08, n_vertices=128, c=2.0)
        dv = res.volume_before - res.volume_after
        assert dv == pytest.approx(4.0 * math.pi * 2.0 * res.time, rel=1e-2)


def test_worn_outline_is_convex_closed_and_inside_the_original():
    p = s.shapes.ccw(_rice(3))
    for f in (0.08, 0.3):
        res = w.abrade(p, f, n_vertices=128)
        q = res.outline
        assert q.shape == (128, 2) and np.all(np.isfinite(q))
        turn = _turning(q)
        assert turn.min() > 0                                 # convex
        assert turn.sum() == pytest.approx(2.0 * math.pi)     # closed, simple
        assert s.polygon_area(q) < s.polygon_area(p)
        assert _outside(q, p) < 0                            # strictly inside


def test_a_rice_outline_loses_more_length_than_width():
    p = _rice(4)
    q = w.abrade(p, 0.08, n_vertices=128).outline
    (l0, w0), (l1, w1) = np.ptp(p, axis=0), np.ptp(q, axis=0)
    rel_l, rel_w = 1 - l1 / l0, 1 - w1 / w0
    # Gauss curvature is largest at the tips (K = kappa^2 there, kappa ~ 2-4
    # per mm; on the flanks K ~ 0.1-0.5 per mm^2), so wear comes mostly off
    # the ends.  Measured for this kernel at 128 vertices: length -10.0 %,
    # width -0.84 %, ratio 12 (at the photos' 256 vertices the ratio is
    # about 16, see docs/synthetic_images.md).
    assert rel_w > 0
    assert rel_l > 5 * rel_w


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.0, 1.5])
def test_bad_fraction_raises(bad):
    with pytest.raises(ValueError, match=re.escape(f"fraction must be in (0, 1), got {bad:g}")):
        w.abrade(_rice(), bad)


def test_bad_polygon_raises():
    with pytest.raises(ValueError, match=re.escape("a polygon is an (N, 2) array with N >= 3")):
        w.abrade([[0.0, 0.0], [1.0, 0.0]], 0.1)


# --------------------------------------------------------------------------
# in the photo generator
# --------------------------------------------------------------------------

def test_make_photo_wears_the_kernels_it_draws():
    kw = dict(px_per_mm=8.0, size=(700, 500), n_kernels=8, ref_shape=None, n_vertices=128,
              broken_fraction=0.25, seed=5)
    plain = s.make_photo(**kw)
    worn = s.make_photo(**kw, wear_fraction=(0.08, 0.02))
    t = worn.truth
    assert set(s.WEAR_COLUMNS) <= set(t.columns)
    assert not set(s.WEAR_COLUMNS) & set(plain.truth.columns)
    assert "wear_fraction" not in plain.meta["params"]
    assert worn.meta["params"]["wear_fraction"] == [0.08, 0.02]
    # the same kernels as without wear, then worn; breaking comes after wear
    # and leaves the worn kernels as they are without it
    assert np.allclose(t.length0_mm, plain.truth.length_mm)
    assert t.broken.equals(plain.truth.broken) and t.broken.any()
    whole = s.make_photo(**dict(kw, broken_fraction=0.0), wear_fraction=(0.08, 0.02)).truth
    for col in ("length_mm", "width_mm", "volume0_mm3", "wear_fraction"):
        assert np.allclose(t[col], whole[col], rtol=1e-12), col
    assert (t.length_mm < t.length0_mm).all() and (t.width_mm < t.width0_mm).all()
    # the photo's kernels lose exactly 8 % of their volume together
    ok = ~t.broken
    assert np.allclose(t.volume_mm3[ok], (1 - t.wear_fraction[ok]) * t.volume0_mm3[ok], rtol=1e-9)
    assert (t.volume_mm3[~ok] < (1 - t.wear_fraction[~ok]) * t.volume0_mm3[~ok]).all()
    total = (t.wear_fraction * t.volume0_mm3).sum() / t.volume0_mm3.sum()
    assert total == pytest.approx(0.08, rel=1e-9)
    assert worn.meta["wear"]["removed_volume_fraction"] == pytest.approx(0.08, rel=1e-9)
    assert t.wear_fraction.std() > 0
    with pytest.raises(ValueError, match="wear_fraction must be"):
        s.make_photo(**kw, wear_fraction=(0.5, 0.2))


def test_sample_specs_after_processes():
    worn = s.sample_set_specs()
    broken = s.sample_set_specs("broken")
    for (sub, name, a), (_, _, b) in zip(worn, broken):
        if sub == "before":
            assert a == b and "wear_fraction" not in a and a.get("broken_fraction", 0) == 0
        else:
            assert a["wear_fraction"] == b["wear_fraction"] == s.SAMPLE_WEAR_FRACTION
            assert b["broken_fraction"] == s.SAMPLE_BROKEN_FRACTION == 0.25
            assert a.get("broken_fraction", 0) == 0
    with pytest.raises(ValueError, match="after_process must be one of worn, broken"):
        s.sample_set_specs("crushed")
