"""Triangle meshes of the seed's vertical mill (Fig. 1b), one per part.

Pure numpy: every builder returns ``(vertices (V,3) float64, faces (T,3)
int64)``; :func:`build_part` wraps the result in a
:class:`ricedem.geometry.TriMesh` for the scene's ``builder = ...`` hook.

Orientation: closed solids (shaft, ribs, screw flight) have outward normals;
the hopper, a closed container, has inward normals; the open screen and
housing tubes have inward normals.  In every case the normals point to the
side the grains are on (the grains are on both sides of the screen tube: the
chamber inside, the hopper annulus outside).

Handedness (z up, rpm > 0 = counter-clockwise seen from above, the right-hand
rule about +z): a *left-handed* screw conveys upward; the ribs are handed
opposite (right-handed), so in the 60 deg section they push grains back down
and hold them in the chamber (the seed, section 5.1.2).
"""
from __future__ import annotations

import math

import numpy as np

from .dimensions import MillDimensions

PARTS = ("shaft", "ribs", "screw", "screen", "housing", "hopper", "gate")


# ---------------------------------------------------------------- primitives
def _ring_disc(radius: float, z: float, segments: int, max_edge: float, up: bool, phase: float = 0.0):
    """Flat disc of concentric rings (centre vertex + rings of ``segments``)."""
    n_rings = max(1, int(math.ceil(radius / max_edge)))
    radii = radius * np.arange(1, n_rings + 1) / n_rings
    ang = phase + 2 * np.pi * np.arange(segments) / segments
    verts = [np.array([[0.0, 0.0, z]])]
    for r in radii:
        verts.append(np.column_stack([r * np.cos(ang), r * np.sin(ang), np.full(segments, z)]))
    v = np.vstack(verts)
    faces = []
    s = segments
    for k in range(s):                       # centre fan
        faces.append((0, 1 + k, 1 + (k + 1) % s))
    for ring in range(n_rings - 1):
        a0, b0 = 1 + ring * s, 1 + (ring + 1) * s
        for k in range(s):
            k1 = (k + 1) % s
            faces.append((a0 + k, b0 + k, b0 + k1))
            faces.append((a0 + k, b0 + k1, a0 + k1))
    f = np.array(faces, dtype=np.int64)
    if not up:
        f = f[:, ::-1]
    return v, f


def _tube(radius: float, z0: float, z1: float, sides: int, max_edge: float, outward: bool,
          phase: float = 0.0, polygon_apothem: float | None = None):
    """Side surface of a prism: a circle of ``sides`` facets (vertices on
    ``radius``) or, with ``polygon_apothem``, a regular polygon whose flats
    are ``polygon_apothem`` from the axis, each flat split into columns no
    wider than ``max_edge``.  Rings every ``max_edge`` or less in z."""
    if polygon_apothem is None:
        ang = phase + 2 * np.pi * np.arange(sides) / sides
        ring = np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])
    else:
        rc = polygon_apothem / math.cos(math.pi / sides)
        # vertices of the polygon: face normals at phase + 2 pi k / sides
        va = phase + math.pi / sides + 2 * np.pi * np.arange(sides) / sides
        corners = np.column_stack([rc * np.cos(va - 2 * math.pi / sides), rc * np.sin(va - 2 * math.pi / sides)])
        side = 2 * polygon_apothem * math.tan(math.pi / sides)
        ncol = max(1, int(math.ceil(side / max_edge)))
        pts = []
        for k in range(sides):
            a, b = corners[k], corners[(k + 1) % sides]
            for c in range(ncol):
                pts.append(a + (b - a) * c / ncol)
        ring = np.array(pts)
    m = len(ring)
    nz = max(1, int(math.ceil((z1 - z0) / max_edge)))
    zs = np.linspace(z0, z1, nz + 1)
    v = np.vstack([np.column_stack([ring, np.full(m, z)]) for z in zs])
    faces = []
    for j in range(nz):
        for k in range(m):
            k1 = (k + 1) % m
            a, b, c, d = j * m + k, j * m + k1, (j + 1) * m + k1, (j + 1) * m + k
            faces.append((a, b, c))
            faces.append((a, c, d))
    f = np.array(faces, dtype=np.int64)       # counter-clockwise seen from outside: outward
    if not outward:
        f = f[:, ::-1]
    return v, f


def concat(parts):
    """Concatenate (V, F) pairs."""
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs), np.vstack(fs)


def weld(v: np.ndarray, f: np.ndarray, tol: float = 1e-9):
    """Merge vertices closer than ``tol`` (grid rounding) and drop
    degenerate faces."""
    key = np.round(v / tol).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    nf = inv[f]
    ok = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    return v[first], nf[ok]


def closed_cylinder(radius, z0, z1, segments, max_edge, outward=True):
    side = _tube(radius, z0, z1, segments, max_edge, outward=True)
    bottom = _ring_disc(radius, z0, segments, max_edge, up=False)
    top = _ring_disc(radius, z1, segments, max_edge, up=True)
    v, f = weld(*concat([side, bottom, top]))
    return (v, f) if outward else (v, f[:, ::-1])


def sweep(section: np.ndarray, phi: np.ndarray, z: np.ndarray):
    """Closed solid swept along a helix-like path.

    ``section`` (K, 3): polygon (r_k, a_k, b_k), counter-clockwise in the
    swept frame; vertex (m, k) sits at radius r_k, angle phi_m + a_k and
    height z_m + b_k.  End caps close it; the orientation is fixed so the
    signed volume is positive (outward normals)."""
    section = np.asarray(section, dtype=np.float64)
    kk, mm = len(section), len(phi)
    r, a, b = section[:, 0], section[:, 1], section[:, 2]
    ang = phi[:, None] + a[None, :]
    v = np.stack([r[None, :] * np.cos(ang), r[None, :] * np.sin(ang), z[:, None] + b[None, :]], axis=-1)
    v = v.reshape(-1, 3)
    faces = []
    for m in range(mm - 1):
        for k in range(kk):
            k1 = (k + 1) % kk
            p, q, s_, t = m * kk + k, m * kk + k1, (m + 1) * kk + k1, (m + 1) * kk + k
            faces.append((p, q, s_))
            faces.append((p, s_, t))
    for k in range(1, kk - 1):               # caps (convex section: fan)
        faces.append((0, k + 1, k))
        e = (mm - 1) * kk
        faces.append((e, e + k, e + k + 1))
    f = np.array(faces, dtype=np.int64)
    if signed_volume(v, f) < 0:
        f = f[:, ::-1]
    return v, f


# ---------------------------------------------------------------- checks
def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Signed volume enclosed by a closed mesh (positive for outward normals)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def edge_use(f: np.ndarray) -> dict:
    """Map each directed edge (i, j) to the number of faces using it."""
    e = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    keys, counts = np.unique(e, axis=0, return_counts=True)
    return {tuple(k): int(c) for k, c in zip(keys, counts)}


def is_watertight(v: np.ndarray, f: np.ndarray) -> bool:
    """Every edge is shared by exactly two faces with opposite directions:
    a closed, consistently oriented surface (no hole a grain can pass)."""
    use = edge_use(f)
    for (i, j), c in use.items():
        if c != 1 or use.get((j, i), 0) != 1:
            return False
    return True


def boundary_loops_z(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Heights of the vertices on open boundary edges (for open tubes)."""
    use = edge_use(f)
    ids = {i for (i, j) in use if (j, i) not in use} | {j for (i, j) in use if (j, i) not in use}
    return np.unique(np.round(v[sorted(ids), 2], 12))


# ---------------------------------------------------------------- parts
def shaft(d: MillDimensions):
    return closed_cylinder(d.shaft_radius, 0.0, d.shaft_height, d.segments, d.max_edge)


def screw(d: MillDimensions):
    """The feed screw flight: a rectangular section (shaft - embed .. screw
    radius) x thickness swept along a helix of the given pitch and hand,
    from ``screw_z0`` up to the start of the ribs."""
    r_in = d.shaft_radius - d.rib_embed
    r_out = d.screw_diameter / 2
    t = d.screw_thickness
    turns = (d.rib_z0 - d.screw_z0 - t) / d.screw_pitch
    if turns <= 0:
        raise ValueError("screw: no room for a flight between screw_z0 and rib_z0")
    n = max(8, int(math.ceil(turns * d.screw_segments_per_turn)))
    s = np.linspace(0.0, turns * 2 * np.pi, n + 1)
    hand = -1.0 if d.screw_hand == "left" else 1.0
    phi = hand * s
    z = d.screw_z0 + t / 2 + d.screw_pitch * s / (2 * np.pi)
    section = np.array([[r_in, 0, -t / 2], [r_out, 0, -t / 2], [r_out, 0, t / 2], [r_in, 0, t / 2]])
    return sweep(section, phi, z)


def rib_phi(d: MillDimensions, z: np.ndarray, phase: float = 0.0) -> np.ndarray:
    """Angle of a rib's centre line at height z (handed opposite to the screw)."""
    r_m = d.shaft_radius + d.rib_radial / 2
    hand = 1.0 if d.screw_hand == "left" else -1.0
    zk = d.rib_z0 + d.rib_straight
    beta = math.radians(d.rib_angle_deg)
    return phase + hand * np.clip(z - zk, 0.0, None) / (r_m * math.tan(beta))


def ribs(d: MillDimensions):
    """The convex ribs: each a 90 deg (axial) piece over the first
    ``rib_straight`` and a helix at ``rib_angle_deg`` above; two closed
    solids per rib that overlap at the kink."""
    r_in = d.shaft_radius - d.rib_embed
    r_out = d.rib_outer_radius
    pieces = []
    for i in range(d.n_ribs):
        phase = 2 * np.pi * i / d.n_ribs
        zk = d.rib_z0 + d.rib_straight
        for za, zb in ((d.rib_z0, zk), (zk, d.rib_top)):
            w = d.rib_horizontal_width(0.5 * (za + zb))
            n = max(2, int(math.ceil((zb - za) / d.rib_dz)))
            z = np.linspace(za, zb, n + 1)
            section = np.array([[r_in, -w / 2 / r_in, 0], [r_out, -w / 2 / r_out, 0],
                                [r_out, w / 2 / r_out, 0], [r_in, w / 2 / r_in, 0]])
            pieces.append(sweep(section, rib_phi(d, z, phase), z))
    return concat(pieces)


def screen(d: MillDimensions):
    return _tube(0, d.rib_z0, d.screen_top, d.screen_sides, d.max_edge, outward=False,
                 phase=d.screen_rotation, polygon_apothem=d.screen_apothem)


def housing(d: MillDimensions):
    return _tube(0, d.housing_z0, d.rib_z0, d.screen_sides, d.max_edge, outward=False,
                 phase=d.screen_rotation, polygon_apothem=d.screen_apothem)


def gate(d: MillDimensions):
    """Restricted outlet: a fixed flat annulus ``gate_gap`` above the screen's top edge, from
    0.3 mm outside the shaft (less than the smallest sphere's radius) to ``gate_radius``.
    Grains leave the chamber radially through the gap under it. A fixed plate stands for a
    gate held open at that gap; a weighted gate that opens with the flow is not modelled."""
    z = d.screen_top + d.gate_gap
    r0, r1 = d.shaft_radius + 0.3e-3, d.gate_radius
    n = d.segments
    ang = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(n)])
    v = np.vstack([ring * [r0, r0, 0] + [0, 0, z], ring * [r1, r1, 0] + [0, 0, z]])
    k = np.arange(n)
    k1 = (k + 1) % n
    f = np.vstack([np.column_stack([k, k1, n + k]), np.column_stack([k1, n + k1, n + k])])
    return v, f.astype(np.int64)              # normals down, towards the chamber


def hopper(d: MillDimensions):
    """Closed container (floor, wall, lid), normals pointing inward."""
    return closed_cylinder(d.hopper_diameter / 2, 0.0, d.hopper_height, d.segments,
                           d.max_edge, outward=False)


_BUILDERS = {"shaft": shaft, "screw": screw, "ribs": ribs, "screen": screen,
             "housing": housing, "hopper": hopper, "gate": gate}


def part_arrays(kind: str, dims: MillDimensions | None = None):
    """(vertices, faces) of one part."""
    if kind not in _BUILDERS:
        raise ValueError(f"mill geometry: unknown part {kind!r}; known: {list(_BUILDERS)}")
    return _BUILDERS[kind](dims or MillDimensions())


def build_part(kind: str = "shaft", **dims):
    """Scene hook: ``builder = "ricedem.mill.geometry:build_part"``,
    ``params = { kind = "ribs", rib_z0 = 0.05, ... }`` -> TriMesh."""
    from ricedem.geometry import TriMesh

    d = MillDimensions.from_params(dims)
    v, f = part_arrays(kind, d)
    return TriMesh(v, f, name=kind)
