"""The rebuild test (engine/lists.need_rebuild, the bounds of engine/skin.py and the rule "touch"
of engine/touch.py): it may skip a rebuild only when no contact missing from the lists can have
closed; under "touch" it rebuilds exactly when one touches (or when a bound it relies on fails)."""
import math

import numpy as np
import pytest

from ricedem import Simulation
from ricedem.engine import lists
from ricedem.engine import touch as TC
from ricedem.engine.kernels import closest_on_triangle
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


def _random_displacement(sim, rng):
    """A shear of the whole bed (neighbours move together), noise, and 1-5 fast spheres moved
    0.3-1.6 skins in random directions."""
    x = sim.sref
    shear = rng.uniform(0, 0.3) * sim.skin / 0.01
    d = np.zeros_like(x)
    d[:, 1] = shear * (x[:, 0] - x[:, 0].mean())
    d += rng.normal(0, rng.uniform(0.01, 0.1) * sim.skin, d.shape)
    fast = rng.choice(sim.S, size=rng.integers(1, 6), replace=False)
    v = rng.normal(size=(len(fast), 3))
    d[fast] += v / np.linalg.norm(v, axis=1)[:, None] * rng.uniform(0.3, 1.6, (len(fast), 1)) * sim.skin
    return d


def test_bounds_never_miss_a_closing_pair():
    """Random displacements (a shear of the whole bed, a few fast spheres in random directions,
    noise): whenever a pair missing from the lists touches, the test asks for a rebuild; and it
    does skip rebuilds the classic rule (2 max |d| > skin) would make."""
    sim = Simulation(_bed())
    sim.skin_test = "relative"
    sim.rebuild_lists()
    listed = _listed(sim)
    rng = np.random.default_rng(1)
    skipped = caught = 0
    for trial in range(300):
        _displace(sim, _random_displacement(sim, rng))
        need = lists.need_rebuild(sim)
        missed = _touching(sim) - listed
        if missed:
            caught += 1
            assert need, f"trial {trial}: unlisted pairs {sorted(missed)[:3]} touch, no rebuild asked"
        if not need and 2 * math.sqrt(sim.dmax2) > sim.skin:
            skipped += 1
    assert caught >= 20 and skipped >= 20            # both sides of the test were exercised


@pytest.mark.parametrize("rule", ["touch", "relative"])
def test_one_fast_sphere_among_resting_ones(rule):
    """All spheres at rest but one, moved 1.2 skin straight at a neighbour outside the skin (and
    alone in its cube of the bound): the rebuild is asked for."""
    sim = Simulation(_bed(n=4))
    sim.skin_test = rule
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
    if rule == "touch":
        assert sim.touch_result == TC.PAIR


def test_a_bed_moving_into_a_static_floor_asks_for_a_rebuild():
    """Spheres just above a floor (outside the skin) all moved down together into it: the pair
    bound is 0, but the floor contacts are missing from the lists, so the test must fire; so it
    does for a falling bed: the relative and the classic test give the same trajectory."""
    r, sk = 1.0e-3, 0.5e-3
    parts = [sphere([0.003 * i, 0.003 * j, r + 1.2 * sk], r=r) for i in range(3) for j in range(3)]
    scene = make_scene(parts, [floor()], gravity=(0, 0, 0), extra_sim={
        "skin": sk, "domain": {"min": [-0.01, -0.01, -0.01], "max": [0.02, 0.02, 0.02]}})
    for rule in ("touch", "relative"):
        sim = Simulation(scene)
        sim.skin_test = rule
        sim.rebuild_lists()
        assert len(sim.wc_wall) == 0
        _displace(sim, np.tile([0.0, 0.0, -1.3 * sk], (sim.S, 1)))
        assert lists.need_rebuild(sim) is True
    out = {}
    for rule in ("largest", "relative", "touch"):
        parts = [sphere([0.003 * i, 0.003 * j, 0.004 + 0.0025 * k], r=r) for i in range(4) for j in range(4)
                 for k in range(2)]
        sim = Simulation(make_scene(parts, [floor()], extra_sim={
            "skin": sk, "domain": {"min": [-0.01, -0.01, -0.01], "max": [0.03, 0.03, 0.03]}}))
        sim.skin_test = rule
        sim.step(3000)
        out[rule] = sim.bpos.copy()
    assert out["largest"][:, 2].min() < 1.5 * r                    # they reached the floor
    assert np.abs(out["largest"] - out["relative"]).max() < 1e-9
    assert np.abs(out["largest"] - out["touch"]).max() < 1e-9


def test_a_bed_moving_as_one_keeps_its_lists_until_the_far_guard():
    """Every sphere moved by the same d: no pair can have closed, so without walls the lists
    stay, until 2 |d| reaches the cube side minus 2 rmax (pairs of cubes further apart)."""
    sim = Simulation(_bed(n=4))
    sim.rebuild_lists()
    side = lists.SKIN_CUBE * sim.h
    for rule in ("touch", "relative"):
        for mag, want in ((0.9 * sim.skin, False), (0.49 * (side - 2 * sim.rmax), False),
                          (0.51 * (side - 2 * sim.rmax), True)):
            sim.skin_test = rule
            _displace(sim, np.tile([mag, 0.0, 0.0], (sim.S, 1)))
            assert lists.need_rebuild(sim) is want, (rule, mag)
            sim.skin_test = "largest"
            assert lists.need_rebuild(sim) is True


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
    sim.skin_test = "relative"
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
    out = {}
    for rule in ("largest", "relative", "touch"):
        sim = _ring_run(tmp_path, rule)
        out[rule] = (sim.bpos.copy(), sim.n_rebuilds, np.linalg.norm(sim.bvel, axis=1))
    a, b, c = out["largest"], out["relative"], out["touch"]
    assert np.all(a[2] > 0.3)                       # every sphere was hit (tip speed 1.7 m/s)
    assert c[1] <= b[1] < a[1]
    assert np.abs(a[0] - b[0]).max() < 1e-9
    assert np.abs(a[0] - c[0]).max() < 1e-9


@pytest.mark.parametrize("rule", ["touch", "relative"])
def test_a_resumed_run_takes_the_same_rebuild_decisions(tmp_path, rule):
    """Grains stirred by the paddle, checkpointed between two rebuilds: the resumed run makes
    the same rebuilds (its cubes are made afresh from the saved build positions) and ends
    bit for bit where the straight run ends."""
    from ricedem.output.checkpoint import load_checkpoint, save_checkpoint
    b = Simulation(_paddle_scene(tmp_path))
    b.skin_test = rule
    b.step(1500)
    while b.skin_cubes is None:                  # stop where the finer bounds are in use
        b.step(1)
    n = b.step_count
    save_checkpoint(b, tmp_path / "ck.npz")
    a = Simulation(_paddle_scene(tmp_path))
    a.skin_test = rule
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
    assert c.skin_test == "touch"
    load_checkpoint(c, tmp_path / "ck.npz")
    assert c.skin_test == "largest"
    with np.load(tmp_path / "ck.npz") as z:
        d = {k: z[k] for k in z.files}
    d["skin_test"] = np.array("smallest")
    np.savez(tmp_path / "bad.npz", **d)
    e = Simulation(_paddle_scene(tmp_path))
    with pytest.raises(ValueError, match="state's rebuild test 'smallest' is not one of touch, relative, largest"):
        load_checkpoint(e, tmp_path / "bad.npz")
    assert e.step_count == 0 and e.skin_test == "touch"     # nothing of the bad state taken


def test_touch_rule_rebuilds_exactly_when_an_unlisted_pair_touches():
    """The rule "touch" on the random displacements of the bound test: past the quick test it asks
    for a rebuild if and only if a pair missing from the lists touches (its bounds and budget
    not reached here), so it skips rebuilds that the relative bound makes."""
    sim = Simulation(_bed())
    sim.rebuild_lists()
    listed = _listed(sim)
    rng = np.random.default_rng(1)
    seen = {TC.NONE: 0, TC.PAIR: 0}
    beyond_relative = 0
    for trial in range(300):
        _displace(sim, _random_displacement(sim, rng))
        sim.touch_result = TC.NONE
        need = lists.need_rebuild(sim)
        missed = _touching(sim) - listed
        if sim.touch_result == lists.TOUCH_FAR:           # 2 (rmax + max |d|) beyond a cube's side
            assert need and 2 * (sim.rmax + math.sqrt(sim.dmax2)) >= lists.SKIN_CUBE * sim.h * (1 - 1e-9)
            continue
        assert sim.touch_result in (TC.NONE, TC.PAIR), trial
        assert need == bool(missed), (trial, sorted(missed)[:3])
        if 2 * math.sqrt(sim.dmax2) > sim.skin:
            seen[sim.touch_result] += 1
            if not need and lists.relative_bound(sim, math.sqrt(sim.dmax2), walls=False) > sim.skin:
                beyond_relative += 1
    assert seen[TC.NONE] >= 20 and seen[TC.PAIR] >= 20 and beyond_relative >= 20


def _wall_bed(tmp_path):
    """Spheres 0.3-0.9 mm (skin 0.5 mm) from the faces of a static box mesh and from a floor
    plane, at least 4.5 mm apart (no pair can touch)."""
    _box([-0.004, -0.004, 0.002], [0.004, 0.004, 0.010]).to_stl(tmp_path / "block.stl")
    r = 1.0e-3
    gaps = (0.3e-3, 0.6e-3, 0.9e-3)
    parts = []
    for f, (ux, uy) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
        for k, t in enumerate((-4.5e-3, 0.0, 4.5e-3)):
            c = 0.004 + r + gaps[(f + k) % 3]
            parts.append(sphere([c * ux - t * uy, c * uy + t * ux, 0.006], r=r))
    for k, (x, y) in enumerate(((0.012, 0.0), (0.0, 0.012), (-0.012, 0.0), (0.0, -0.012), (0.012, 0.012),
                                (-0.012, -0.012))):
        parts.append(sphere([x, y, r + gaps[k % 3]], r=r))
    block = {"type": "mesh", "name": "block", "material": "steel", "file": str(tmp_path / "block.stl")}
    return make_scene(parts, [floor(), block], gravity=(0, 0, 0), extra_sim={
        "skin": 0.5e-3, "domain": {"min": [-0.03, -0.03, -0.01], "max": [0.03, 0.03, 0.03]}})


def _walls_touching(sim) -> set:
    """(sphere, wall, element) of every wall element each sphere touches now (brute force)."""
    out = set()
    fl = next((w.index for w in sim.walls if w.name == "floor"), None)     # the plane z = 0
    for s in range(sim.S):
        p, r = sim.spos[s], sim.srad[s]
        if fl is not None and p[2] < r:
            out.add((s, fl, 0))
        for t in range(sim.T):
            v = sim.tri_v[t]
            q = np.array(closest_on_triangle(*p, *v[0], *v[1], *v[2])[:3])
            if np.linalg.norm(p - q) < r:
                out.add((s, int(sim.tri_wall[t]), t))
    return out


def _walls_listed(sim) -> set:
    rows = np.repeat(np.arange(sim.S), np.diff(sim.wstart))
    return set(zip(rows.tolist(), sim.wc_wall.tolist(), sim.wc_elem.tolist()))


def test_touch_rule_rebuilds_exactly_when_an_unlisted_wall_element_touches(tmp_path):
    """Spheres near a floor and a static mesh, a few moved 0.3-1.8 skins in random directions: the
    rule asks for a rebuild if and only if one touches a wall element it does not list."""
    sim = Simulation(_wall_bed(tmp_path))
    sim.rebuild_lists()
    listed = _walls_listed(sim)
    rng = np.random.default_rng(3)
    seen = {TC.NONE: 0, TC.WALL: 0}
    for trial in range(200):
        d = np.zeros_like(sim.sref)
        k = rng.choice(sim.S, size=rng.integers(1, 8), replace=False)
        x = sim.sref[k]
        toward = np.where((x[:, 2] < 0.003)[:, None], [0.0, 0.0, -1.0],
                          -x * [1, 1, 0] / np.linalg.norm(x[:, :2], axis=1)[:, None])
        v = rng.normal(size=(len(k), 3)) + 2.0 * toward            # mostly at their wall
        d[k] = v / np.linalg.norm(v, axis=1)[:, None] * rng.uniform(0.3, 1.8, (len(k), 1)) * sim.skin
        _displace(sim, d)
        sim.touch_result = TC.NONE
        need = lists.need_rebuild(sim)
        missed = _walls_touching(sim) - listed
        if sim.touch_result == lists.TOUCH_FAR:           # the pairs' bound: rebuilt anyway
            assert need
            continue
        assert need == bool(missed), (trial, sim.touch_result, sorted(missed)[:3])
        if math.sqrt(sim.dmax2) > sim.skin:
            seen[sim.touch_result] += 1
    assert seen[TC.NONE] >= 20 and seen[TC.WALL] >= 20


def test_touch_rule_and_a_turning_mesh(tmp_path):
    """Spheres turned with the paddle keep their lists; spheres held still while it turns ask
    for a rebuild exactly when an arm that they did not list reaches them (brute force over its
    triangles at random angles)."""
    from ricedem.geometry import rotation_matrix
    _paddle_scene(tmp_path)                               # writes paddle.stl
    r = 1.0e-3
    ring = []                  # ahead of each arm (2 mm half-width) by 0.3-1.5 mm, 8-16 mm out
    for q in range(4):
        for k, (rho, g) in enumerate(((0.008, 0.3e-3), (0.011, 0.7e-3), (0.014, 1.1e-3), (0.016, 1.5e-3))):
            a = q * math.pi / 2 + math.asin((0.002 + r + g) / rho)
            ring.append(sphere([rho * math.cos(a), rho * math.sin(a), 0.004], r=r))
    paddle = {"type": "mesh", "name": "paddle", "material": "steel", "file": str(tmp_path / "paddle.stl"),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 900.0}}
    sim = Simulation(make_scene(ring, [paddle], gravity=(0, 0, 0), dt=2e-5, extra_sim={
        "skin": 0.5e-3, "domain": {"min": [-0.04, -0.04, -0.02], "max": [0.04, 0.04, 0.03]}}))
    sim.rebuild_lists()
    listed = _walls_listed(sim)
    w = sim.moving_idx[0]
    phase0 = sim.wall_phase[w]
    rng = np.random.default_rng(5)
    seen = {TC.NONE: 0, TC.WALL: 0}
    for trial in range(60):
        # turned with the mesh: its outermost spheres move up to 2.5 mm; held still: up to a
        # radian, so that a sphere taken into the mesh's reference placement is far from where it is
        da = rng.uniform(0.0, 0.0025 / 0.016) if trial % 2 else rng.uniform(0.0, 1.0)
        sim.wall_phase[w] = phase0 + da
        sim.update_walls(sim.t)
        R = rotation_matrix((0.0, 0.0, 1.0), da)
        d = np.zeros_like(sim.sref)
        if trial % 2:                                       # turned with the mesh: nothing closes
            d = sim.sref @ R.T - sim.sref
        _displace(sim, d)
        sim.touch_result = TC.NONE
        need = lists.need_rebuild(sim)
        missed = {m for m in _walls_touching(sim) - listed if m[1] == w}
        if sim.touch_result == lists.TOUCH_FAR:           # the pairs' bound: rebuilt anyway
            assert need
            continue
        assert need == bool(missed), (trial, sim.touch_result, sorted(missed)[:3])
        if trial % 2:
            assert not need
        seen[sim.touch_result] += 1
    assert seen[TC.NONE] >= 10 and seen[TC.WALL] >= 10


def _ring_run(tmp_path, rule, threads=None, steps=1500):
    """The paddle sweeping up resting spheres (test_relative_and_largest_rules_give_the_same_run)."""
    _paddle_scene(tmp_path)                               # writes paddle.stl
    ang = np.deg2rad([q * 90.0 + a for q in range(4) for a in (30.0, 45.0, 60.0)])
    ring = [sphere([0.012 * math.cos(a), 0.012 * math.sin(a), 0.004], r=1.0e-3) for a in ang]
    paddle = {"type": "mesh", "name": "paddle", "material": "steel", "file": str(tmp_path / "paddle.stl"),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 900.0}}
    tube = {"type": "cylinder", "name": "tube", "material": "steel", "point": [0, 0, 0], "axis": [0, 0, 1],
            "radius": 0.022, "side": "inside"}
    sim = Simulation(make_scene(ring, [paddle, tube], gravity=(0, 0, 0), dt=2e-5, extra_sim={
        "domain": {"min": [-0.04, -0.04, -0.02], "max": [0.04, 0.04, 0.03]}}), threads=threads)
    sim.skin_test = rule
    sim.step(steps)
    return sim


def test_touch_rule_on_any_thread_count(tmp_path):
    """The paddle run under the rule "touch" takes the same rebuilds and ends bit for bit the
    same on 1 and 2 threads (the cubes are searched independently)."""
    a = _ring_run(tmp_path, "touch", threads=1)
    b = _ring_run(tmp_path, "touch", threads=2)
    assert a.n_rebuilds == b.n_rebuilds
    assert np.array_equal(a.bpos, b.bpos) and np.array_equal(a.bvel, b.bvel)


def test_touch_rule_without_a_search_budget_rebuilds(monkeypatch):
    """With no budget for its pair search the rule rebuilds wherever a search is needed
    (result BUDGET), never skipping one that a touching pair needs."""
    monkeypatch.setattr(lists, "TOUCH_BUDGET", 0)
    sim = Simulation(_bed())
    sim.rebuild_lists()
    listed = _listed(sim)
    rng = np.random.default_rng(1)
    n_budget = 0
    for trial in range(100):
        _displace(sim, _random_displacement(sim, rng))
        sim.touch_result = TC.NONE
        need = lists.need_rebuild(sim)
        assert sim.touch_result in (TC.NONE, TC.BUDGET, lists.TOUCH_FAR), trial
        if sim.touch_result == TC.BUDGET:
            n_budget += 1
        assert need == (sim.touch_result != TC.NONE)
        assert need or not (_touching(sim) - listed)
    assert n_budget >= 20


def test_touch_rule_with_a_displacement_that_is_not_finite():
    """A NaN displacement asks for a rebuild (the step's guard then stops the run)."""
    sim = Simulation(_bed(n=4))
    sim.rebuild_lists()
    d = np.zeros_like(sim.sref)
    d[3] = np.nan
    _displace(sim, d)
    assert lists.need_rebuild(sim) is True
    assert sim.touch_result in (TC.NOT_FINITE, lists.TOUCH_FAR)


def test_the_run_summary_names_the_rule():
    from ricedem.output.summary import run_summary
    sim = Simulation(_bed(n=2))
    assert run_summary(sim)["neighbour_rule"] == "touch"
    sim.skin_test = "largest"
    assert run_summary(sim)["neighbour_rule"] == "largest"


def test_compiling_the_touch_kernels_early_changes_nothing(tmp_path):
    """lists.compile_touch (called with an empty Numba cache while the helper compiles the force
    kernels) looks at nothing: a run that called it mid-way ends bit for bit as one that did not."""
    a = _ring_run(tmp_path, "touch", steps=600)
    b = _ring_run(tmp_path, "touch", steps=300)
    lists.compile_touch(b)
    b.step(300)
    assert a.n_rebuilds == b.n_rebuilds
    assert np.array_equal(a.bpos, b.bpos) and np.array_equal(a.bvel, b.bvel)
