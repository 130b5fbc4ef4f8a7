"""Geometry of the seed's mill: closed where grains must not escape, parts
named, dimensions from Table 2, handedness of screw and ribs."""
import math

import numpy as np
import pytest

from ricedem.mill.dimensions import MillDimensions
from ricedem.mill.geometry import (PARTS, boundary_loops_z, build_part, is_watertight, part_arrays,
                                   rib_phi, signed_volume)

D = MillDimensions()
GRAIN_SHORT = 2.2e-3
SMALLEST_SPHERE = 0.66e-3   # radius of the end spheres of the 5-sphere clump


def test_table2_derived_values():
    assert D.screen_apothem == pytest.approx(17.865e-3, rel=1e-4)
    assert D.screen_circumradius == pytest.approx(19.338e-3, rel=1e-4)
    # octagon area 2 (1 + sqrt 2) s^2
    assert D.screen_area == pytest.approx(2 * (1 + math.sqrt(2)) * 14.8e-3 ** 2)
    # region 1: octagon - shaft - 2 axial ribs 4.2 x 3.5 mm, times 10 mm
    v1 = (D.screen_area - math.pi * 0.01 ** 2 - 2 * 4.2e-3 * 3.5e-3) * 0.01
    vols = D.region_volumes()
    assert vols[0] == pytest.approx(v1)
    v2 = (D.screen_area - math.pi * 0.01 ** 2 - 2 * 4.2e-3 / math.sin(math.radians(60)) * 3.5e-3) * 0.01
    assert vols[1] == pytest.approx(v2) and len(vols) == 8


@pytest.mark.parametrize("kind", ["shaft", "screw", "ribs", "hopper"])
def test_solids_are_closed(kind):
    v, f = part_arrays(kind, D)
    assert is_watertight(v, f), f"{kind} has a hole or an inconsistent face"


def test_solid_volumes_hand_computed():
    seg = D.segments
    poly = 0.5 * seg * math.sin(2 * math.pi / seg)          # inscribed polygon / r^2
    v, f = part_arrays("shaft", D)
    assert signed_volume(v, f) == pytest.approx(poly * 0.01 ** 2 * 0.14, rel=1e-9)
    v, f = part_arrays("hopper", D)
    # hopper normals point inward (to the grains): negative signed volume
    assert -signed_volume(v, f) == pytest.approx(poly * 0.041 ** 2 * 0.19, rel=1e-9)
    v, f = part_arrays("screw", D)
    turns = (0.05 - 0.002 - 0.0015) / 0.012
    expect = math.pi * (0.015 ** 2 - 0.0095 ** 2) * 0.0015 * turns
    # Pappus: section area x swept angle x centroid radius; the 24-facet
    # triangulation of the twisted faces is within 2 % of it
    assert signed_volume(v, f) == pytest.approx(expect, rel=0.02)


def test_everything_inside_the_closed_hopper():
    """The hopper is the only boundary to the outside; it is closed, and
    every other part lies inside it, so no grain can leave the mill."""
    vh, fh = part_arrays("hopper", D)
    assert is_watertight(vh, fh)
    r_in = 0.041 * math.cos(math.pi / D.segments)             # hopper flats
    for kind in ("shaft", "screw", "ribs", "screen", "housing"):
        v, _ = part_arrays(kind, D)
        r = np.hypot(v[:, 0], v[:, 1])
        assert r.max() < r_in, kind
        assert v[:, 2].min() >= 0.0 and v[:, 2].max() <= 0.19, kind


def test_no_gaps_between_moving_parts_and_shaft():
    """Rib and flight roots sit inside the faceted shaft, so no grain can
    slip between them and the shaft; the shaft stands on the floor."""
    r_flat = D.shaft_radius * math.cos(math.pi / D.segments)
    for kind in ("screw", "ribs"):
        v, _ = part_arrays(kind, D)
        r = np.hypot(v[:, 0], v[:, 1])
        assert r.min() < r_flat, kind
    v, _ = part_arrays("shaft", D)
    assert v[:, 2].min() == 0.0 and v[:, 2].max() == pytest.approx(0.14)


def test_screen_and_housing_form_one_tube_with_open_ends():
    vs, fs = part_arrays("screen", D)
    vh, fh = part_arrays("housing", D)
    assert boundary_loops_z(vs, fs).tolist() == pytest.approx([0.05, 0.13])
    assert boundary_loops_z(vh, fh).tolist() == pytest.approx([0.02, 0.05])
    # every screen vertex is on the octagon (flats at the apothem)
    ang = 2 * np.pi * np.arange(8) / 8
    proj = vs[:, :2] @ np.column_stack([np.cos(ang), np.sin(ang)]).T
    assert proj.max(axis=1) == pytest.approx(D.screen_apothem, rel=1e-9)
    # inward normals (towards the chamber)
    c = vs[fs].mean(axis=1)
    n = np.cross(vs[fs[:, 1]] - vs[fs[:, 0]], vs[fs[:, 2]] - vs[fs[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n[:, :2], c[:, :2]) < 0)


def test_clearances_let_grains_pass_where_they_must():
    # rib tip to screen flat, flight tip to housing: wider than the smallest sphere
    assert D.screen_apothem - D.rib_outer_radius > 2 * SMALLEST_SPHERE
    assert D.screen_apothem - D.screw_diameter / 2 > 2 * SMALLEST_SPHERE
    # the inlet window below the housing is taller than a grain is long
    assert D.housing_z0 - D.screw_z0 > 6.6e-3
    # the gap between flights is wider than a grain is thick
    assert D.screw_pitch - D.screw_thickness > GRAIN_SHORT


def _heights_on_vertical_line(v, f, x, y):
    """z of every crossing of the vertical line through (x, y) with the mesh."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    d = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    ok = np.abs(d) > 1e-18
    l1 = ((b[:, 1] - c[:, 1]) * (x - c[:, 0]) + (c[:, 0] - b[:, 0]) * (y - c[:, 1])) / np.where(ok, d, 1)
    l2 = ((c[:, 1] - a[:, 1]) * (x - c[:, 0]) + (a[:, 0] - c[:, 0]) * (y - c[:, 1])) / np.where(ok, d, 1)
    l3 = 1 - l1 - l2
    hit = ok & (l1 >= 0) & (l2 >= 0) & (l3 >= 0)
    return np.sort(np.unique(np.round((l1 * a[:, 2] + l2 * b[:, 2] + l3 * c[:, 2])[hit], 12)))


def test_screw_conveys_up_and_ribs_are_handed_opposite():
    """For rpm > 0 about +z (counter-clockwise from above), rotating the
    left-handed flight by a small angle raises it at a fixed world angle."""
    v, f = part_arrays("screw", D)
    ang = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    # along the flight, z rises as the angle falls: left-handed
    tip = np.abs(np.hypot(v[:, 0], v[:, 1]) - 0.015) < 1e-9
    vt = v[tip]
    order = np.argsort(vt[:, 2])
    a = np.unwrap(np.arctan2(vt[order, 1], vt[order, 0]))
    assert np.polyfit(vt[order, 2], a, 1)[0] < 0
    # rotating by +d (rpm > 0): the surface point at a fixed angle moves up
    d = 2 * (2 * math.pi / 48)      # two facet steps: the rotated flight maps onto itself, lifted
    c, s = math.cos(d), math.sin(d)
    vr = v @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    x, y = 0.0125 * math.cos(1.0), 0.0125 * math.sin(1.0)
    h0 = _heights_on_vertical_line(v, f, x, y)
    h1 = _heights_on_vertical_line(vr, f, x, y)
    n = min(len(h0), len(h1))               # (the top end of the flight moves past the line)
    assert n >= 6                            # bottom and top face of each turn
    # rotating by d lifts every flight surface by pitch * d / (2 pi) = 0.5 mm
    assert h1[:n] - h0[:n] == pytest.approx(np.full(n, 0.012 * 2 / 48), rel=1e-3)
    # ribs: axial for 10 mm, then angle rising with z (right-handed, opposite)
    z = np.array([0.05, 0.055, 0.06, 0.07, 0.13])
    phi = rib_phi(D, z)
    assert phi[:3].tolist() == [0.0, 0.0, 0.0]
    assert phi[3] > 0
    r_m = 0.01 + 0.00175
    assert phi[4] == pytest.approx(0.07 / (r_m * math.tan(math.radians(60))))


def test_ribs_are_two_and_opposite():
    v, f = part_arrays("ribs", D)
    low = v[v[:, 2] < 0.055]
    ang = np.arctan2(low[:, 1], low[:, 0])
    assert np.any(np.abs(ang) < 0.3) and np.any(np.abs(np.abs(ang) - math.pi) < 0.3)
    # radial extent: tips at shaft radius + 3.5 mm
    assert np.hypot(v[:, 0], v[:, 1]).max() == pytest.approx(0.0135, rel=1e-9)
    assert v[:, 2].min() == pytest.approx(0.05) and v[:, 2].max() == pytest.approx(0.13)


def test_build_part_names_and_refuses_unknown():
    for kind in PARTS:
        m = build_part(kind)
        assert m.name == kind and len(m.faces) > 0
    with pytest.raises(ValueError, match="unknown part"):
        build_part("blade")
    with pytest.raises(ValueError, match="unknown key"):
        build_part("shaft", shaft_radius=0.01)
    with pytest.raises(ValueError, match="ribs touch the screen"):
        build_part("ribs", rib_radial=0.009)


def test_gate_is_an_annulus_over_the_outlet():
    """The restricted outlet: a flat ring gate_gap above the screen top, from just outside the
    shaft (a gap smaller than any sphere) past the screen corners, facing the chamber."""
    v, f = part_arrays("gate", D)
    assert np.allclose(v[:, 2], D.screen_top + D.gate_gap)
    r = np.hypot(v[:, 0], v[:, 1])
    assert r.min() == pytest.approx(D.shaft_radius + 0.3e-3) and r.max() == pytest.approx(D.gate_radius)
    assert r.max() > D.screen_circumradius
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(n[:, 2] < 0)                                 # normals down, to the grains
    poly = 0.5 * D.segments * math.sin(2 * math.pi / D.segments)
    assert 0.5 * np.linalg.norm(n, axis=1).sum() == pytest.approx(
        poly * (D.gate_radius ** 2 - (D.shaft_radius + 0.3e-3) ** 2), rel=1e-9)
    with pytest.raises(ValueError, match="gate"):
        MillDimensions(gate_radius=0.015)
