"""Slots of a clump along its long axis and the wear charged to them (ricedem.stats.profile)."""
import numpy as np
import pytest

from ricedem.particles.templates import ellipsoid_template
from ricedem.stats import ContactStatistics, Regions
from ricedem.stats.contacts import OTHER, PR, PS
from ricedem.stats.profile import slot_layout, slot_work


def test_five_sphere_rice_grain_slots_and_segments():
    t = ellipsoid_template("rice", 6.6e-3, 2.2e-3, 5)
    lay = slot_layout(t.offsets, t.radii)
    assert lay.n == 5
    assert np.all(np.diff(lay.axial) > 0)
    assert lay.half_length == pytest.approx(3.3e-3, rel=1e-9)      # end spheres touch the tips
    seg = lay.segments_rel()
    assert seg[0, 0] == pytest.approx(-1) and seg[-1, 1] == pytest.approx(1)
    assert np.allclose(seg[1:, 0], seg[:-1, 1])
    assert np.allclose(seg[:, 0] + seg[::-1, 1], 0)                  # symmetric about the centre
    # every template sphere finds its own slot, in any rotated order
    perm = np.array([3, 0, 4, 2, 1])
    assert lay.slots_of(lay.offsets[perm]).tolist() == perm.tolist()
    assert lay.slots_of(np.array([[0.0, 1e-3, 0.0]])).tolist() == [-1]


def test_slot_work_sums_by_slot_and_type():
    slots = np.array([0, 1, 1, -1, 2])
    pp = np.array([1.0, 2.0, 3.0, 100.0, 4.0])
    pw = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [9, 9, 9], [2, 2, 2]], float)
    out = slot_work(slots, pp, pw, np.array([PR, PS, OTHER]), 3)
    assert out.tolist() == [[1, 1, 0, 0], [5, 0, 1, 1], [4, 2, 2, 2]]


def test_contact_statistics_profile_charges_each_grain_its_touching_sphere():
    reg = Regions(z0=0.0, dz=0.01, n=2, apothem=np.inf)
    cs = ContactStatistics(reg, ["shaft", "screen"], 3, 1e-4, n_slots=3, k=1.0, h=1.0, rho=1.0)
    # a pp contact (grain 0 sphere slot 2 with grain 1 slot 0) and a screen contact of grain 2 slot 1
    for t in range(4):
        cs.add_sample(t * 1e-3, [0, 2], [1, -1], [-1, 1], [[0, 0, 0.005], [0, 0, 0.015]], [2.0, 1.0],
                      [0.5, 3.0], [0.1, 0.1], slot_i=np.array([2, 1]), slot_j=np.array([0, -1]),
                      grain_pos=np.array([[0, 0, 0.005], [0, 0, 0.012], [0, 0, 0.03]]),
                      grain_ids=np.array([0, 1, 2]))
    r = cs.result(n_blocks=2)
    prof = r["wear_profile_m3_s"]
    assert prof[2, 0] == pytest.approx(1.0) and prof[0, 0] == pytest.approx(1.0)   # Fn |vt| = 1 each side
    assert prof[1, 2] == pytest.approx(3.0)                                        # ps on slot 1
    assert prof.sum() == pytest.approx(r["total_g_s"] / 1e3)          # pp counted on both grains
    assert r["grain_chunk_presence"].shape[1] == 3


def test_screen_map_bins_corners_faces_and_heights():
    from ricedem.stats.pressure import ScreenMap
    m = ScreenMap(sides=8, apothem=0.01, rotation=0.0, z0=0.0, z1=0.08, per_face=4, n_z=8)
    side = m.side
    # a point on face 0 (normal +x) at the middle of the face and of the height; one near the corner
    # between face 0 and face 1 (at +45 degrees); one on face 2 (normal +y); one above the screen
    pts = np.array([[0.01, 0.0, 0.04], [0.01, 0.499 * side, 0.005], [0.0, 0.01, 0.079], [0.01, 0.0, 0.09]])
    k = m.bins(pts)
    assert k[3] == -1
    strip, band = np.divmod(k[:3], m.n_z)
    assert band.tolist() == [4, 0, 7]
    assert (strip[0] // 4, strip[1] // 4, strip[2] // 4) == (0, 0, 2)
    assert strip[1] % 4 == 3                                      # the last strip of face 0: a corner strip
    f = m.accumulate(pts, [1.0, 2.0, 3.0, 100.0])
    assert f.sum() == pytest.approx(6.0)                          # the point above the screen is left out
    rows = m.table(f / 1.0)
    assert sum(r["area_m2"] for r in rows) == pytest.approx(8 * side * 0.08)
    s = m.summary(f)
    assert s["total_normal_force_N"] == pytest.approx(6.0)
