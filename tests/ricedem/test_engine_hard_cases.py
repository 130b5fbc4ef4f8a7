"""Hard cases: extreme restitution, soft rice overlapping deeper than its radius, clumps on mesh
edges/vertices, contacts shared by several triangles, long rest, moving-wall surface velocity."""
import math

import numpy as np
import pytest

from ricedem import Simulation, TriMesh
from ricedem.contact.params import effective_E
from ricedem.testing import RICE, floor, make_scene, sphere

RIGID = {"name": "steel", "density": 7800.0, "youngs_modulus": 1e30, "poisson": 0.3}


def grid_mesh(n=4, size=0.02, z=0.0):
    """Flat n x n grid of squares split into triangles (interior vertices shared by 6 faces)."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    v = np.array([[x, y, z] for y in xs for x in xs])
    f = []
    for j in range(n):
        for i in range(n):
            a, b = j * (n + 1) + i, j * (n + 1) + i + 1
            c, d = a + n + 1, b + n + 1
            f += [[a, b, d], [a, d, c]]
    return TriMesh(v, f, "grid")


def mesh_wall(tmp_path, mesh, name="m"):
    p = tmp_path / f"{name}.stl"
    mesh.to_stl(p)
    return {"type": "mesh", "name": name, "part": name, "material": "steel", "file": str(p)}


# ------------------------------------------------------------------ restitution extremes
@pytest.mark.parametrize("e,attract,tol", [(0.02, True, 0.02), (0.999, True, 2e-4),
                                           (0.15, False, 0.01), (0.999, False, 2e-4)])
def test_restitution_extremes_sphere_sphere(e, attract, tol):
    R, v = 1.1e-3, 0.5
    parts = [sphere([0, 0, -R - 2e-6], vel=(0, 0, v / 2)), sphere([0, 0, R + 2e-6], vel=(0, 0, -v / 2))]
    # contact time ~0.4 ms; a heavily damped contact ends slowly (overlap creeps back to 0)
    sc = make_scene(parts, effects=["hertz"], e=e, dt=2.5e-7, gravity=(0, 0, 0),
                    extra_sim={"normal_attraction": attract})
    sim = Simulation(sc)
    sim.step(20000)
    assert sim.n_contacts() == 0
    got = (sim.bvel[1, 2] - sim.bvel[0, 2]) / v
    assert got == pytest.approx(e, rel=tol)


# ------------------------------------------------------------------ soft rice, deep overlap
@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_soft_rice_deeper_than_radius_bounces_back(tmp_path, kind):
    R, v = 1.1e-3, 30.0
    Es = effective_E(2.5e6, 0.25, 1e30, 0.3)
    m = 1550 * 4 / 3 * math.pi * R ** 3
    dmax = (15 * m * v * v / (16 * Es * math.sqrt(R))) ** 0.4
    assert dmax > R                                            # the case we want
    wall = floor() if kind == "plane" else mesh_wall(tmp_path, grid_mesh(2, 0.04))
    sc = make_scene([sphere([0.001, 0.002, R + 1e-4], vel=(0, 0, -v))], [wall], mats=[RICE, RIGID],
                    effects=["hertz"], e=1.0, dt=2e-7, gravity=(0, 0, 0),
                    extra_sim={"max_overlap_fraction": 1.9,
                               "domain": {"min": [-0.05, -0.05, -0.05], "max": [0.05, 0.05, 0.2]}})
    sim = Simulation(sc)
    zmin = 1.0
    for _ in range(1500):
        sim.step()
        zmin = min(zmin, sim.bpos[0, 2])
    assert R - zmin == pytest.approx(dmax, rel=0.02)          # Hertz law followed past d = R
    assert zmin < 0.0                                          # centre went past the surface...
    assert sim.bpos[0, 2] > R and sim.bvel[0, 2] == pytest.approx(v, rel=5e-3)   # ...and came back


# ------------------------------------------------------------------ shared edges and vertices
@pytest.mark.parametrize("xy", [(0.0, 0.0), (0.0025, 0.0), (0.0025, 0.0025), (0.001, 0.0013)])
def test_rest_on_mesh_vertex_edge_face_equals_plane(tmp_path, xy):
    """Over a vertex shared by 6 triangles, an edge shared by 2 or a face: one contact only."""
    R = 1.1e-3
    mesh = grid_mesh(8, 0.04)                # vertices every 5 mm; (0,0) is a 6-triangle vertex
    m = 1550 * 4 / 3 * math.pi * R ** 3
    Es = effective_E(2.5e6, 0.25, 1e30, 0.3)
    d_static = (m * 9.81 / (4 / 3 * Es * math.sqrt(R))) ** (2 / 3)
    sc = make_scene([sphere([xy[0], xy[1], R - d_static * 0.9])], [mesh_wall(tmp_path, mesh)],
                    mats=[RICE, RIGID], effects=["hertz", "gravity"], e=0.2, dt=1e-5)
    sim = Simulation(sc)
    sim.step(3000)
    assert (sim.wact == 1).sum() == 1
    assert R - sim.bpos[0, 2] == pytest.approx(d_static, rel=2e-3)


def _ridge(tmp_path):
    # a roof: two planes meeting at a convex ridge along y (z = 0.01 - 0.5 |x|)
    v = np.array([[-0.02, -0.02, 0.0], [0.0, -0.02, 0.01], [0.02, -0.02, 0.0],
                  [-0.02, 0.02, 0.0], [0.0, 0.02, 0.01], [0.02, 0.02, 0.0]])
    f = [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]
    return mesh_wall(tmp_path, TriMesh(v, f, "ridge"), "ridge")


def _pyramid(tmp_path):
    v = np.array([[-0.02, -0.02, 0], [0.02, -0.02, 0], [0.02, 0.02, 0], [-0.02, 0.02, 0], [0, 0, 0.01]])
    f = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    return mesh_wall(tmp_path, TriMesh(v, f, "pyramid"), "pyramid")


@pytest.mark.parametrize("target", ["ridge", "pyramid"])
def test_clump_lands_on_mesh_edge_and_vertex(tmp_path, target):
    tm = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]
    wall = _ridge(tmp_path) if target == "ridge" else _pyramid(tmp_path)
    # the grain lies along x, its middle sphere straight above the ridge line / the apex
    parts = [{"material": "rice", "template": "rice", "position": [0.0, 0.0, 0.0135],
              "velocity": [0, 0, -0.5], "angular_velocity": [0, 0, 0]}]
    sc = make_scene(parts, [wall], mats=[RICE, RIGID], effects=["hertz", "gravity"], e=1.0, dt=2e-6,
                    templates=tm, extra_sim={"domain": {"min": [-0.05, -0.05, -0.05], "max": [0.05, 0.05, 0.1]}})
    sim = Simulation(sc)
    m = sim.bmass[0]

    def energy():
        w = sim.bomega[0]
        return 0.5 * m * sim.bvel[0] @ sim.bvel[0] + 0.5 * w @ sim.bL[0] + m * 9.81 * sim.bpos[0, 2]
    e0 = energy()
    hit = 0
    for _ in range(4000):
        sim.step()
        hit = max(hit, int((sim.wact == 1).sum()))
    assert hit >= 1
    assert energy() == pytest.approx(e0, rel=2e-3)             # elastic: no energy from double hits
    assert sim.bpos[0, 2] > 0.01                               # bounced off the ridge/apex top


# ------------------------------------------------------------------ long rest, no creep or jitter
def test_long_rest_no_creep_no_jitter():
    tm = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]
    parts = [sphere([0, 0, 1.1e-3 - 8e-7]),
             {"material": "rice", "template": "rice", "position": [0.01, 0, 1.1e-3 - 5e-7],
              "velocity": [0, 0, 0], "angular_velocity": [0, 0, 0]}]
    sc = make_scene(parts, [floor()], effects=["hertz_mindlin", "coulomb_friction", "rolling_friction", "gravity"],
                    templates=tm, dt=1e-5, mur=0.01)
    sim = Simulation(sc)
    sim.step(3000)                                             # settle
    p0 = sim.bpos.copy()
    wmax = 0.0
    signs = []
    for _ in range(20):
        sim.step(500)
        wmax = max(wmax, float(np.abs(sim.bomega).max()))
        signs.append(np.sign(sim.bomega[0, 0]))
    assert np.abs(sim.bpos[:, :2] - p0[:, :2]).max() < 1e-9   # no creep (10^4 steps)
    assert wmax < 1e-6                                          # no rolling-friction jitter
    assert np.abs(sim.bvel).max() < 1e-6


# ------------------------------------------------------------------ moving wall surface velocity
def test_conveyor_plane_drags_sphere_to_two_sevenths():
    """A sphere dropped onto a belt moving at v_b ends rolling at v = 2/7 v_b (rigid-body result)."""
    vb = 0.05
    belt = dict(floor(), motion={"type": "translate", "velocity": [vb, 0, 0]})
    sc = make_scene([sphere([0, 0, 1.1e-3 - 8e-7])], [belt], mu=0.5, dt=1e-5,
                    extra_sim={"domain": {"min": [-0.1, -0.1, -0.1], "max": [0.1, 0.1, 0.1]}})
    sim = Simulation(sc)
    sim.step(4000)
    assert sim.bvel[0, 0] == pytest.approx(2 / 7 * vb, rel=0.01)
    assert sim.bpos[0, 2] == pytest.approx(1.1e-3, abs=2e-6)   # the plane slides in itself


def test_rotating_drum_surface_velocity():
    """A sphere resting at the bottom of a drum rotating about z (gravity along -x) is carried
    along by friction: its contact point must not slip once it rolls (v_contact = v_wall)."""
    R = 0.02
    drum = {"type": "cylinder", "name": "drum", "material": "steel", "point": [0, 0, 0], "axis": [0, 0, 1],
            "radius": R, "side": "inside", "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0],
                                                       "rpm": 5.0}}
    r = 1.1e-3
    sc = make_scene([sphere([-(R - r) + 8e-7, 0, 0])], [drum], mu=0.8, gravity=(-9.81, 0, 0), dt=1e-5,
                    extra_sim={"domain": {"min": [-0.03, -0.03, -0.03], "max": [0.03, 0.03, 0.03]}})
    sim = Simulation(sc)
    sim.step(3000)
    om = 5 * 2 * math.pi / 60
    x = sim.bpos[0]
    n = x / np.linalg.norm(x)
    cp = x + n * r
    v_wall = np.cross([0, 0, om], cp)
    v_cp = sim.bvel[0] + np.cross(sim.bomega[0], n * r)
    assert np.linalg.norm(v_cp - v_wall) < 1e-3 * np.linalg.norm(v_wall)
    assert abs(np.arctan2(x[1], x[0])) < math.pi           # stays in the drum
    assert np.linalg.norm(x) == pytest.approx(R - r, abs=5e-6)


# ------------------------------------------------------------------ history across mesh edges
def _drag_across(tmp_path, kind):
    """A resting sphere dragged slowly along x (velocity set, spin held at zero each step) over
    a floor; on the two-triangle mesh its contact crosses the diagonal x = y at x = 0. The
    spring stays below the Coulomb cap, so F_t grows linearly throughout. Returns F_x per step
    and the triangle in contact per step (-1 on the plane)."""
    R = 1.1e-3
    wall = floor() if kind == "plane" else mesh_wall(tmp_path, grid_mesh(1, 0.04))
    m = 1550 * 4 / 3 * math.pi * R ** 3
    Es = effective_E(2.5e6, 0.25, 1e30, 0.3)
    d_static = (m * 9.81 / (4 / 3 * Es * math.sqrt(R))) ** (2 / 3)
    x0 = -1.5e-7
    sc = make_scene([sphere([x0, 0.0, R - d_static])], [wall], mats=[RICE, RIGID],
                    effects=["hertz_mindlin", "coulomb_friction", "gravity"], e=0.2, mu=0.5,
                    dt=1e-5)
    sim = Simulation(sc, threads=1)
    sim.step(300)                                       # settle at rest (no tangential motion)
    v = 1e-4                                            # 1 nm per step: 300 steps = 0.3 um
    fx, tri = [], []
    for _ in range(300):
        sim.bvel[0, 0], sim.bvel[0, 1] = v, 0.0
        sim.bL[0] = 0.0
        sim.bomega[0] = 0.0
        sim.step()
        fx.append(float(sim.sF[0, 0]))
        act = np.nonzero(sim.wact == 1)[0]
        assert len(act) == 1
        tri.append(int(sim.wc_elem[act[0]]) if kind == "mesh" else -1)
    return np.array(fx), np.array(tri), m * 9.81 * 0.5


def test_tangential_spring_survives_a_mesh_edge(tmp_path):
    fp, _, cap = _drag_across(tmp_path, "plane")
    fm, tri, _ = _drag_across(tmp_path, "mesh")
    assert len(set(tri.tolist())) == 2                  # the contact moved to the other triangle
    k = int(np.argmax(tri != tri[0]))                   # first step on the second triangle
    assert 100 < k < 200
    assert np.all(np.abs(fp) < cap)                     # stuck: the spring never reached mu F_n
    assert abs(fp[-1]) > 50 * abs(fp[0] - fp[1])        # and it grew well past one step's worth
    # the same tangential force as on the plane, before, at and after the crossing (without the
    # history transfer it fell to one step's worth of spring on the new triangle)
    assert np.allclose(fm, fp, rtol=1e-6, atol=1e-6 * abs(fp).max())


def test_list_rebuild_with_overflowing_scratch_rows_gives_the_same_lists(tmp_path):
    """The one-pass scans keep the first W partners / wall candidates of each sphere in
    scratch rows and fall back to a counting pass when a row overflows: both paths must
    give the same lists (the scratch rows are int32)."""
    rng = np.random.default_rng(5)
    R = 1.1e-3
    pts = np.column_stack([rng.uniform(-0.004, 0.004, (40, 2)), rng.uniform(R, 3 * R, 40)])
    parts = [sphere(p.tolist()) for p in pts]
    wall = mesh_wall(tmp_path, grid_mesh(8, 0.01))          # 1.25 mm squares: many candidates
    lists = []
    for width in (64, 1):
        sim = Simulation(make_scene(parts, [wall, floor(z=-0.0001)], mats=[RICE, RIGID],
                                    effects=["hertz"], gravity=(0, 0, 0),
                                    extra_sim={"max_overlap_fraction": 1.9}), threads=1)
        sim.pair_width = sim.wall_width = width
        sim.rebuild_lists()
        lists.append([a.copy() for a in (sim.pstart, sim.pj, sim.wstart, sim.wc_wall, sim.wc_elem)])
        if width == 1:
            assert np.diff(sim.pstart).max() > 1 and np.diff(sim.wstart).max() > 1   # overflowed
    for a, b in zip(*lists):
        assert np.array_equal(a, b)
