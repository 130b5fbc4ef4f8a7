"""Region binning and contact-type split (hand-checked values)."""
import numpy as np
import pytest

from ricedem.stats import OTHER, PP, PR, PS, Regions, classify, wall_types

APOTHEM = 14.8e-3 / (2 * np.tan(np.pi / 8))      # 17.865 mm, octagon of side 14.8 mm
CIRCUM = 14.8e-3 / (2 * np.sin(np.pi / 8))       # 19.338 mm


def test_octagon_radii_hand_values():
    assert APOTHEM == pytest.approx(17.8652e-3, rel=1e-4)
    assert CIRCUM == pytest.approx(19.3375e-3, rel=1e-4)


def test_axial_binning_edges():
    reg = Regions(z0=0.05, dz=0.01, n=8, apothem=APOTHEM)
    z = np.array([0.0499999, 0.05, 0.0599999, 0.06, 0.125, 0.1299999, 0.13, 0.2])
    pts = np.column_stack([np.zeros_like(z), np.full_like(z, 0.012), z])
    assert reg.index(pts).tolist() == [-1, 0, 0, 1, 7, 7, -1, -1]
    assert reg.z_top == pytest.approx(0.13)
    assert reg.edges()[[0, -1]] == pytest.approx([0.05, 0.13])


def test_octagon_cross_section():
    reg = Regions(z0=0.0, dz=0.01, n=1, apothem=APOTHEM, sides=8, rotation=0.0)
    z = 0.005
    # along a face normal (angle 0): inside up to the apothem
    # along a vertex direction (angle pi/8): inside up to the circumradius
    c, s = np.cos(np.pi / 8), np.sin(np.pi / 8)
    pts = np.array([
        [APOTHEM * 0.999, 0, z], [APOTHEM * 1.001, 0, z],
        [CIRCUM * 0.999 * c, CIRCUM * 0.999 * s, z], [CIRCUM * 1.001 * c, CIRCUM * 1.001 * s, z],
        [0, -APOTHEM * 0.999, z], [0, -APOTHEM * 1.001, z],
    ])
    assert reg.index(pts).tolist() == [0, -1, 0, -1, 0, -1]


def test_hopper_grains_at_chamber_height_are_not_counted():
    reg = Regions(z0=0.05, apothem=APOTHEM)
    pts = np.array([[0.03, 0.0, 0.08], [0.0, 0.015, 0.08]])   # hopper annulus, chamber
    assert reg.index(pts).tolist() == [-1, 3]
    assert reg.count_per_region(pts).tolist() == [0, 0, 0, 1, 0, 0, 0, 0]


def test_bad_regions_refused():
    with pytest.raises(ValueError, match="dz"):
        Regions(z0=0, dz=0)
    with pytest.raises(ValueError, match="shape"):
        Regions(z0=0).index(np.zeros((3, 2)))


def test_wall_types_from_parts():
    parts = ["shaft", "ribs", "screw", "screen", "hopper", "outlet", "Screen"]
    assert wall_types(parts).tolist() == [PR, PR, PR, PS, OTHER, OTHER, PS]


def test_classify_contacts():
    tw = wall_types(["shaft", "ribs", "screw", "screen", "hopper"])
    body_j = np.array([5, -1, -1, -1, -1, -1, 0])
    wall = np.array([-1, 0, 1, 2, 3, 4, -1])
    assert classify(body_j, wall, tw).tolist() == [PP, PR, PR, PR, PS, OTHER, PP]


def test_classify_rejects_wall_contact_without_wall():
    tw = wall_types(["shaft"])
    with pytest.raises(ValueError, match="wall index"):
        classify(np.array([-1]), np.array([-1]), tw)


def test_region_index_matches_the_slab_and_screen_tests():
    """Regions.index (one compiled pass) gives what the slab test and inside_screen give, on
    random points, points on the region and screen boundaries, and NaN."""
    rng = np.random.default_rng(5)
    for reg in (Regions(z0=0.05, dz=0.01, n=8, apothem=0.02, sides=8, rotation=np.pi / 8),
                Regions(z0=0.05, dz=0.01, n=8, apothem=0.02, sides=0), Regions(z0=0.0, dz=0.002, n=3)):
        p = np.column_stack([rng.uniform(-0.03, 0.03, 4000), rng.uniform(-0.03, 0.03, 4000),
                             rng.uniform(0.0, 0.15, 4000)])
        p[:200, 2] = reg.z0 + reg.dz * rng.integers(-1, reg.n + 2, 200)       # on slab boundaries
        if np.isfinite(reg.apothem):
            phi = rng.uniform(0, 2 * np.pi, 200)
            p[200:400, 0], p[200:400, 1] = reg.apothem * np.cos(phi), reg.apothem * np.sin(phi)
        p[400:410] = np.nan
        k = np.floor((p[:, 2] - reg.z0) / reg.dz + 1e-9)
        ok = (k >= 0) & (k < reg.n) & reg.inside_screen(p)
        want = np.where(ok, np.nan_to_num(k, nan=-1), -1).astype(np.int64)
        got = reg.index(p)
        assert np.array_equal(got, want)
        assert set(np.unique(got)) >= {-1, 0, reg.n - 1}
