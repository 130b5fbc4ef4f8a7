"""The rebuild test (engine/lists.need_rebuild with the bounds of engine/skin.py): it may skip a
rebuild only when no contact missing from the lists can have closed."""
import math

import numpy as np
import pytest

from ricedem import Simulation
from ricedem.engine import lists
from ricedem.geometry import TriMesh
from ricedem.testing import floor, make_scene, sphere

TM = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]


def _listed(sim) -> set:
    rows = np.repeat(np.arange(sim.S), np.diff(sim.pstart))
    return {(min(a, b), max(a, b)) for a, b in zip(rows.tolist(), sim.pj.tolist())}


def _touching(sim) -> set:
    d = np.linalg.norm(sim.spos[:, None] - sim.spos[None], axis=2)
    i, j = np.nonzero(np.triu(d < sim.srad[:, None] + sim.srad[None], 1))
    return set(zip(i.tolist(), j.tolist()))


def _displace(sim, d):
    sim.spos[:] = sim.sref + d
    sim.disp2[:] = (d * d).sum(1)
    sim.dmax2 = float(sim.disp2.max())


def _bed(n=6, gap=0.5e-3, r=1.0e-3, skin=0.5e-3, seed=0):
    """n^3 free spheres on a jittered lattice, surfaces about `gap` apart (some neighbours just
    inside the skin, some just outside), no walls."""
    rng = np.random.default_rng(seed)
    a = 2 * r + gap
    parts = [sphere([i * a, j * a, k * a] + rng.uniform(-0.06e-3, 0.06e-3, 3), r=r)
             for i in range(n) for j in range(n) for k in range(n)]
    span = n * a
    return make_scene(parts, [], gravity=(0, 0, 0), extra_sim={
        "skin": skin, "domain": {"min": [-0.01, -0.01, -0.01], "max": [span + 0.01] * 3}})


def test_bounds_never_miss_a_closing_pair():
    """Random displacements (a shear of the whole bed, a few fast spheres in random directions,
    noise): whenever a pair missing from the lists touches, the test asks for a rebuild; and it
    does skip rebuilds the classic rule (2 max |d| > skin) would make."""
    sim = Simulation(_bed())
    sim.rebuild_lists()
    listed = _listed(sim)
    rng = np.random.default_rng(1)
    skipped = caught = 0
    x = sim.sref.copy()
    for trial in range(300):
        shear = rng.uniform(0, 0.3) * sim.skin / 0.01
        d = np.zeros_like(x)
        d[:, 1] = shear * (x[:, 0] - x[:, 0].mean())                 # neighbours move together
        d += rng.normal(0, rng.uniform(0.01, 0.1) * sim.skin, d.shape)
        fast = rng.choice(sim.S, size=rng.integers(1, 6), replace=False)
        v = rng.normal(size=(len(fast), 3))
        d[fast] += v / np.linalg.norm(v, axis=1)[:, None] * rng.uniform(0.3, 1.6, (len(fast), 1)) * sim.skin
        _displace(sim, d)
        need = lists.need_rebuild(sim)
        missed = _touching(sim) - listed
        if missed:
            caught += 1
            assert need, f"trial {trial}: unlisted pairs {sorted(missed)[:3]} touch, no rebuild asked"
        if not need and 2 * math.sqrt(sim.dmax2) > sim.skin:
            skipped += 1
    assert caught >= 20 and skipped >= 20            # both sides of the test were exercised


def test_one_fast_sphere_among_resting_ones():
    """All spheres at rest but one, moved 1.2 skin straight at a neighbour outside the skin (and
    alone in its cube of the bound): the rebuild is asked for."""
    sim = Simulation(_bed(n=4))
    sim.rebuild_lists()
    listed = _listed(sim)
    x = sim.sref
    i, j = next((i, j) for i in range(sim.S) for j in range(i + 1, sim.S)
                if (i, j) not in listed and np.linalg.norm(x[i] - x[j]) < 2 * sim.rmax + 1.2 * sim.skin)
    d = np.zeros_like(x)
    u = (x[j] - x[i]) / np.linalg.norm(x[j] - x[i])
    d[i] = 1.2 * sim.skin * u
    _displace(sim, d)
    assert (i, j) in _touching(sim)
    assert lists.need_rebuild(sim) is True


def test_a_bed_moving_into_a_static_floor_asks_for_a_rebuild():
    """Spheres just above a floor (outside the skin) all moved down together into it: the pair
    bound is 0, but the floor contacts are missing from the lists, so the test must fire; so it
    does for a falling bed: the relative and the classic test give the same trajectory."""
    r, sk = 1.0e-3, 0.5e-3
    parts = [sphere([0.003 * i, 0.003 * j, r + 1.2 * sk], r=r) for i in range(3) for j in range(3)]
    scene = make_scene(parts, [floor()], gravity=(0, 0, 0), extra_sim={
        "skin": sk, "domain": {"min": [-0.01, -0.01, -0.01], "max": [0.02, 0.02, 0.02]}})
    sim = Simulation(scene)
    sim.rebuild_lists()
    assert len(sim.wc_wall) == 0
    _displace(sim, np.tile([0.0, 0.0, -1.3 * sk], (sim.S, 1)))
    assert lists.need_rebuild(sim) is True
    out = {}
    for rule in ("largest", "relative"):
        parts = [sphere([0.003 * i, 0.003 * j, 0.004 + 0.0025 * k], r=r) for i in range(4) for j in range(4)
                 for k in range(2)]
        sim = Simulation(make_scene(parts, [floor()], extra_sim={
            "skin": sk, "domain": {"min": [-0.01, -0.01, -0.01], "max": [0.03, 0.03, 0.03]}}))
        sim.skin_test = rule
        sim.step(3000)
        out[rule] = sim.bpos.copy()
    assert out["largest"][:, 2].min() < 1.5 * r                    # they reached the floor
    assert np.abs(out["largest"] - out["relative"]).max() < 1e-9


def test_a_bed_moving_as_one_keeps_its_lists_until_the_far_guard():
    """Every sphere moved by the same d: no pair can have closed, so without walls the lists
    stay, until 2 |d| reaches the cube side minus 2 rmax (pairs of cubes further apart)."""
    sim = Simulation(_bed(n=4))
    sim.rebuild_lists()
    side = lists.SKIN_CUBE * sim.h
    for mag, want in ((0.9 * sim.skin, False), (0.49 * (side - 2 * sim.rmax), False),
                      (0.51 * (side - 2 * sim.rmax), True)):
        _displace(sim, np.tile([mag, 0.0, 0.0], (sim.S, 1)))
        assert lists.need_rebuild(sim) is want, mag
        sim.skin_test = "largest"
        assert lists.need_rebuild(sim) is True
        sim.skin_test = "relative"


def _box(lo, hi) -> TriMesh:
    v = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    f = [[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
         [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]]
    return TriMesh(v, np.array(f))


def _paddle_scene(tmp_path, count=40, start=0.0):
    """Grains dropped into a tube onto a floor, where a cross-shaped paddle turns at 900 rpm
    from time `start` on."""
    TriMesh.concat([_box([-0.018, -0.002, 0.0], [0.018, 0.002, 0.008]),
                    _box([-0.002, -0.018, 0.0], [0.002, 0.018, 0.008])]).to_stl(tmp_path / "paddle.stl")
    fac = [{"template": "rice", "material": "rice", "count": count,
            "region": {"type": "cylinder", "center": [0, 0], "radius": 0.02, "z": [0.01, 0.03]}}]
    paddle = {"type": "mesh", "name": "paddle", "material": "steel", "file": str(tmp_path / "paddle.stl"),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 900.0,
                         "start": start}}
    floor = {"type": "plane", "name": "floor", "material": "steel", "point": [0, 0, 0.0], "normal": [0, 0, 1]}
    tube = {"type": "cylinder", "name": "tube", "material": "steel", "point": [0, 0, 0], "axis": [0, 0, 1],
            "radius": 0.022, "side": "inside"}
    return make_scene(walls=[floor, tube, paddle], templates=TM, factories=fac, dt=2e-5,
                      extra_sim={"domain": {"min": [-0.03, -0.03, -0.005], "max": [0.03, 0.03, 0.04]}})


def test_spheres_turning_with_the_mesh_keep_their_wall_lists(tmp_path):
    """Spheres carried round rigidly with a rotating mesh have not moved in its frame: the
    mesh does not ask for a rebuild, though their displacement plus the mesh's exceeds the skin;
    spheres left behind by the same turn do ask for one."""
    sim = Simulation(_paddle_scene(tmp_path))
    sim.step(5)
    sim.rebuild_lists()
    w = sim.moving_idx[0]
    da = 0.9 * sim.skin / sim.wall_rmax[w]          # the mesh's tip moves 0.9 skin
    sim.wall_phase[w] += da
    sim.update_walls(sim.t)
    from ricedem.geometry import rotation_matrix
    R = rotation_matrix((0.0, 0.0, 1.0), da)
    near = np.hypot(sim.sref[:, 0], sim.sref[:, 1]) < 0.5 * sim.wall_rmax[w]
    d = np.zeros_like(sim.sref)
    d[near] = sim.sref[near] @ R.T - sim.sref[near]               # turning with the mesh
    assert np.any(near) and np.linalg.norm(d, axis=1).max() > 0.1 * sim.skin
    _displace(sim, d)
    rel = lists.relative_bound(sim, math.sqrt(sim.dmax2), pairs=False, walls=True)
    assert rel < 1e-12
    # held still while the mesh turned: its tip moved 0.9 skin, so no sphere counts
    _displace(sim, np.zeros_like(d))
    assert lists.relative_bound(sim, 0.0, pairs=False, walls=True) == 0.0
    x = sim.sref.copy()
    d = np.zeros_like(x)
    d[near, 2] = 0.5 * sim.skin                  # lifted while the mesh turned: |d'| adds the turn
    _displace(sim, d)
    rel1 = lists.relative_bound(sim, math.sqrt(sim.dmax2), pairs=False, walls=True)
    rho = np.hypot(x[near, 0], x[near, 1])
    want = np.sqrt((0.5 * sim.skin) ** 2 + (2 * rho * math.sin(da / 2)) ** 2).max()
    assert rel1 == pytest.approx(want, rel=1e-9)


def test_relative_and_largest_rules_give_the_same_run(tmp_path):
    """Resting spheres on a ring that a turning paddle sweeps up (no gravity): both rules give
    the same trajectory to round-off, the relative one with fewer rebuilds. The spheres start
    outside the skin of the paddle, so a rebuild skipped wrongly would let the paddle pass
    through them."""
    _paddle_scene(tmp_path)                               # writes paddle.stl
    ang = np.deg2rad([q * 90.0 + a for q in range(4) for a in (30.0, 45.0, 60.0)])   # between the arms
    ring = [sphere([0.012 * math.cos(a), 0.012 * math.sin(a), 0.004], r=1.0e-3) for a in ang]
    paddle = {"type": "mesh", "name": "paddle", "material": "steel", "file": str(tmp_path / "paddle.stl"),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 900.0}}
    tube = {"type": "cylinder", "name": "tube", "material": "steel", "point": [0, 0, 0], "axis": [0, 0, 1],
            "radius": 0.022, "side": "inside"}
    out = {}
    for rule in ("largest", "relative"):
        sim = Simulation(make_scene(ring, [paddle, tube], gravity=(0, 0, 0), dt=2e-5, extra_sim={
            "domain": {"min": [-0.04, -0.04, -0.02], "max": [0.04, 0.04, 0.03]}}))
        sim.skin_test = rule
        sim.step(1500)
        out[rule] = (sim.bpos.copy(), sim.n_rebuilds, np.linalg.norm(sim.bvel, axis=1))
    a, b = out["largest"], out["relative"]
    assert np.all(a[2] > 0.3)                       # every sphere was hit (tip speed 1.7 m/s)
    assert b[1] < a[1]
    assert np.abs(a[0] - b[0]).max() < 1e-9


def test_a_resumed_run_takes_the_same_rebuild_decisions(tmp_path):
    """Grains stirred by the paddle, checkpointed between two rebuilds: the resumed run makes
    the same rebuilds (its cubes are made afresh from the saved build positions) and ends
    bit for bit where the straight run ends."""
    from ricedem.output.checkpoint import load_checkpoint, save_checkpoint
    b = Simulation(_paddle_scene(tmp_path))
    b.step(1500)
    while b.skin_cubes is None:                  # stop where the finer bounds are in use
        b.step(1)
    n = b.step_count
    save_checkpoint(b, tmp_path / "ck.npz")
    a = Simulation(_paddle_scene(tmp_path))
    a.step(n)
    ra = a.n_rebuilds
    a.step(3000 - n)
    c = Simulation(_paddle_scene(tmp_path))
    load_checkpoint(c, tmp_path / "ck.npz")
    rc = c.n_rebuilds
    c.step(3000 - n)
    assert c.n_rebuilds - rc == a.n_rebuilds - ra > 10
    assert np.array_equal(a.bpos, c.bpos) and np.array_equal(a.bvel, c.bvel)


def test_a_checkpoint_keeps_the_rebuild_test(tmp_path):
    """A run set to the classic rule resumes under it, not under the default."""
    from ricedem.output.checkpoint import load_checkpoint, save_checkpoint
    b = Simulation(_paddle_scene(tmp_path))
    b.skin_test = "largest"
    b.step(50)
    save_checkpoint(b, tmp_path / "ck.npz")
    c = Simulation(_paddle_scene(tmp_path))
    assert c.skin_test == "relative"
    load_checkpoint(c, tmp_path / "ck.npz")
    assert c.skin_test == "largest"
    with np.load(tmp_path / "ck.npz") as z:
        d = {k: z[k] for k in z.files}
    d["skin_test"] = np.array("smallest")
    np.savez(tmp_path / "bad.npz", **d)
    e = Simulation(_paddle_scene(tmp_path))
    with pytest.raises(ValueError, match="state's rebuild test 'smallest' is neither 'relative' nor 'largest'"):
        load_checkpoint(e, tmp_path / "bad.npz")
    assert e.step_count == 0 and e.skin_test == "relative"     # nothing of the bad state taken
