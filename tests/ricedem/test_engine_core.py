"""Engine core: templates, neighbour lists, determinism, checkpoints, guards, specialisation."""
import math

import numba
import numpy as np
import pytest

from ricedem import InstabilityError, Simulation, TimeStepError, TriMesh
from ricedem.particles import ellipsoid_template, spheres_template, union_mass_properties
from ricedem.output.checkpoint import load_checkpoint, save_checkpoint
from ricedem.testing import EFF, floor, lattice_bed, make_scene, sphere


# ------------------------------------------------------------------ templates
def test_ellipsoid_clump_dimensions_and_union_mass():
    t = ellipsoid_template("rice", 6.6e-3, 2.2e-3, 5)
    ext = t.offsets[:, 0] + t.radii
    assert ext.max() == pytest.approx(3.3e-3, rel=1e-12)            # tips at +-long/2
    assert (t.offsets[:, 0] - t.radii).min() == pytest.approx(-3.3e-3, rel=1e-12)
    assert t.radii.max() == pytest.approx(1.1e-3, rel=1e-12)          # width = short
    vsum = sum(4 / 3 * math.pi * r ** 3 for r in t.radii)
    assert t.volume < 0.9 * vsum                                       # overlaps counted once
    ell = 4 / 3 * math.pi * 3.3e-3 * 1.1e-3 ** 2
    assert 0.85 * ell < t.volume < 1.05 * ell
    # exact axis integration agrees with the general voxel integration
    c = np.column_stack([t.offsets[:, 0], np.zeros(5), np.zeros(5)])
    V1, com1, I1 = union_mass_properties(c, t.radii, "axis")
    V2, com2, I2 = union_mass_properties(c, t.radii, "voxel", n=200)
    assert V2 == pytest.approx(V1, rel=2e-3)
    assert np.allclose(np.diag(I2), np.diag(I1), rtol=5e-3)
    assert t.inertia_unit[0] < t.inertia_unit[1] == pytest.approx(t.inertia_unit[2])


def test_two_disjoint_spheres_union_is_sum():
    c = np.array([[0, 0, 0], [0.01, 0, 0]])
    r = np.array([0.002, 0.002])
    V, com, I = union_mass_properties(c, r, "axis")
    v1 = 4 / 3 * math.pi * 0.002 ** 3
    assert V == pytest.approx(2 * v1, rel=1e-9)
    assert com[0] == pytest.approx(0.005, rel=1e-9)
    assert I[1, 1] == pytest.approx(2 * (0.4 * v1 * 0.002 ** 2 + v1 * 0.005 ** 2), rel=1e-9)


# ------------------------------------------------------------------ neighbour list
def test_neighbour_list_finds_every_touching_pair():
    rng = np.random.default_rng(0)
    n = 300
    pos = rng.uniform(0, 0.02, (n, 3))
    parts = [sphere(p, r=rng.uniform(0.6e-3, 1.1e-3)) for p in pos]
    sim = Simulation(make_scene(parts, effects=["hertz"], gravity=(0, 0, 0),
                                extra_sim={"max_overlap_fraction": 1.9}))
    sim.rebuild_lists()
    got = {(min(a, b), max(a, b)) for a, b in zip(sim.pi.tolist(), sim.pj.tolist())}
    assert len(got) == len(sim.pi)                       # each pair stored once
    d = np.linalg.norm(sim.spos[:, None] - sim.spos[None], axis=2)
    cut = sim.srad[:, None] + sim.srad[None] + sim.skin
    want = {(i, j) for i in range(n) for j in range(i + 1, n) if d[i, j] < cut[i, j]}
    assert got == want
    _check_scatter_plan(sim)


def _check_scatter_plan(sim):
    """Every pair's share for its second sphere j goes to j's own row when j is a row of the
    pair's chunk, else to one of the chunk's halo rows, which `hlist` files under j."""
    S, P = sim.S, len(sim.pj)
    cb = sim.cbound
    assert cb[0] == 0 and cb[-1] == S and np.all(np.diff(cb) >= 0)
    chunk_of_row = np.searchsorted(cb, np.arange(S), side="right") - 1
    H = int(sim.hbase[-1])
    assert len(sim.hlist) == H and np.array_equal(np.sort(sim.hlist), np.arange(H))
    halo_sphere = np.empty(H, np.int64)
    halo_sphere[sim.hlist] = np.repeat(np.arange(S), np.diff(sim.hstart))
    halo_chunk = np.searchsorted(sim.hbase, np.arange(H), side="right") - 1
    for k in range(P):
        t, i, j = int(sim.tgt[k]), int(sim.pi[k]), int(sim.pj[k])
        c = chunk_of_row[i]
        if t < S:
            assert t == j and chunk_of_row[j] == c
        else:
            assert halo_sphere[t - S] == j and halo_chunk[t - S] == c and chunk_of_row[j] != c
    # one halo row per (chunk, sphere)
    assert len(set(zip(halo_chunk.tolist(), halo_sphere.tolist()))) == H
    # chunks are cut by expected work: listed pairs, touching ones weighted more
    from ricedem.engine import neighbors as NB
    cum = np.full(S + 1, -7, np.int64)
    NB.row_work(sim.pstart, sim.pj, sim.spos, sim.srad, cum)
    d = np.linalg.norm(sim.spos[sim.pj] - sim.spos[sim.pi], axis=1)
    w = np.where(d < sim.srad[sim.pi] + sim.srad[sim.pj], NB.TOUCH_WEIGHT, 1)
    assert np.array_equal(np.diff(cum), np.bincount(sim.pi, weights=w, minlength=S).astype(np.int64))


def test_cell_sort_and_transpose_match_numpy_into_reused_buffers():
    """The counting sorts write into caller-owned arrays that the engine reuses between
    rebuilds: stale contents (here: garbage) must not leak into the result."""
    from ricedem.engine import neighbors as NB
    rng = np.random.default_rng(3)
    S, nx, ny, nz = 500, 4, 3, 5
    lo, inv_h = np.zeros(3), 100.0
    spos = rng.uniform(-0.002, 0.052, (S, 3))            # some outside the grid: clamped
    sact = rng.random(S) > 0.2
    cell = np.full(S, 77, np.int64)
    start = np.full(nx * ny * nz + 1, -5, np.int64)
    order = np.full(S, 999, np.int64)
    n = NB.cell_sort(spos, sact, lo, inv_h, nx, ny, nz, cell, start, order)
    ijk = np.clip(np.floor((spos - lo) * inv_h).astype(int), 0, [nx - 1, ny - 1, nz - 1])
    want_cell = np.where(sact, (ijk[:, 2] * ny + ijk[:, 1]) * nx + ijk[:, 0], -1)
    assert n == sact.sum()
    assert np.array_equal(cell, want_cell)
    act = np.nonzero(sact)[0]
    assert np.array_equal(order[:n], act[np.argsort(want_cell[act], kind="stable")])
    assert np.array_equal(start, np.searchsorted(np.sort(want_cell[act]), np.arange(nx * ny * nz + 1)))
    pj = rng.integers(0, 50, 400)
    tstart = np.full(51, 3, np.int64)
    tlist = np.full(400, -1, np.int64)
    NB.transpose(pj, 50, tstart, tlist)
    assert np.array_equal(tlist, np.argsort(pj, kind="stable"))
    assert np.array_equal(tstart, np.searchsorted(np.sort(pj), np.arange(51)))


# ------------------------------------------------------------------ determinism / resume
def _bed(effects=EFF):
    parts, walls = lattice_bed()
    return make_scene(parts, walls, effects=effects, dt=1e-5, mur=0.01)


def test_pair_kernel_chunks_give_the_same_forces(monkeypatch):
    """The pair kernel's chunks (and their halo rows) change only the order of the sums: one
    chunk and many chunks give the same trajectory to round-off."""
    from ricedem.engine import neighbors as NB
    out = []
    for nch in (1, 7, 64):
        monkeypatch.setattr(NB, "n_chunks", lambda P, nch=nch: nch)
        sim = Simulation(_bed(EFF + ["rolling_friction"]), threads=1)
        sim.step(200)
        assert len(sim.cbound) == nch + 1
        if nch > 1:
            assert sim.hbase[-1] > 0                       # halo rows are in use
            _check_scatter_plan(sim)
        out.append((sim.bpos.copy(), sim.bomega.copy(), sim.sF.copy()))
    scale = np.abs(out[0][2]).max()
    for b in out[1:]:
        assert np.allclose(b[0], out[0][0], rtol=0, atol=1e-12)
        assert np.allclose(b[1], out[0][1], rtol=1e-6, atol=1e-9)
        assert np.allclose(b[2], out[0][2], rtol=0, atol=1e-9 * scale)


def test_same_result_for_1_and_2_threads():
    res = []
    for th in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
        sim = Simulation(_bed(EFF + ["rolling_friction"]), threads=th)
        sim.step(400)
        assert numba.get_num_threads() == th
        res.append((sim.bpos.copy(), sim.bomega.copy()))
    assert np.array_equal(res[0][0], res[1][0]) and np.array_equal(res[0][1], res[1][1])


def test_checkpoint_resume_is_exact(tmp_path, monkeypatch):
    # several pair-kernel chunks, so that the resumed run must also cut them as the first did
    from ricedem.engine import neighbors as NB
    monkeypatch.setattr(NB, "n_chunks", lambda P: 7)
    a = Simulation(_bed())
    a.step(300)
    b = Simulation(_bed())
    b.step(150)
    save_checkpoint(b, tmp_path / "ck.npz")
    c = Simulation(_bed())
    load_checkpoint(c, tmp_path / "ck.npz")
    assert np.array_equal(c.cbound, b.cbound)          # the same chunks, not cut afresh
    c.step(150)
    assert c.step_count == 300
    assert np.array_equal(a.bpos, c.bpos) and np.array_equal(a.bvel, c.bvel)


def test_specialised_kernel_agrees_with_general():
    """A kernel with extra terms that contribute nothing (mu_r = 0, wear bookkeeping) must give
    the same trajectory as the specialised one without them."""
    parts, walls = lattice_bed()
    s1 = Simulation(make_scene(parts, walls, effects=EFF, mur=0.0))
    s2 = Simulation(make_scene(parts, walls, effects=EFF + ["rolling_friction", "wear"], mur=0.0))
    s1.step(300)
    s2.step(300)
    assert np.allclose(s1.bpos, s2.bpos, rtol=0, atol=1e-15)
    assert np.allclose(s1.bvel, s2.bvel, rtol=0, atol=1e-13)
    c = s2.contacts()
    assert c is not None and len(c) == s2.n_contacts() > 0
    assert s1.contacts() is None                      # no wear: no bookkeeping at all
    assert len(s1.pfn) == 0


# ------------------------------------------------------------------ guards
def test_dt_above_rayleigh_is_refused_unless_forced():
    sc = make_scene([sphere([0, 0, 0.01])], [floor()], dt=1e-4)
    with pytest.raises(TimeStepError, match="Rayleigh"):
        Simulation(sc)
    Simulation(make_scene([sphere([0, 0, 0.01])], [floor()], dt=1e-4, extra_sim={"force_dt": True}))


def test_instability_names_step_body_and_cause():
    # a far too large (forced) time step: the sphere sinks deep into the floor
    sc = make_scene([sphere([0, 0, 0.05], vel=(0, 0, -3.0))], [floor()], dt=4e-4,
                    extra_sim={"force_dt": True})
    sim = Simulation(sc)
    with pytest.raises(InstabilityError) as ei:
        sim.step(100)
    msg = str(ei.value)
    assert "step" in msg and "body 0" in msg and "dt too large" in msg
    assert ei.value.last_good is not None and ei.value.last_good["step_count"] < ei.value.step


def test_leaving_domain_stops_or_removes():
    base = dict(extra_sim={"domain": {"min": [-0.01, -0.01, -0.01], "max": [0.01, 0.01, 0.01]}})
    sim = Simulation(make_scene([sphere([0, 0, 0], vel=(5, 0, 0))], **base, gravity=(0, 0, 0)))
    with pytest.raises(InstabilityError, match="left the domain"):
        sim.step(2000)
    base["extra_sim"]["on_leave"] = "remove"
    sim = Simulation(make_scene([sphere([0, 0, 0], vel=(5, 0, 0)), sphere([0, 0.005, 0])], **base,
                                gravity=(0, 0, 0)))
    sim.step(2000)
    assert sim.n_active == 1


# ------------------------------------------------------------------ API pieces
def test_relocate_resets_history_and_rebuilds():
    sim = Simulation(make_scene([sphere([0, 0, 1.1e-3 - 8e-7], vel=(0.1, 0, 0))], [floor()]))
    sim.step(20)
    assert np.abs(sim.whist).sum() > 0
    sim.relocate([0], [[0, 0, 0.004]], [[0, 0, 0]])
    assert sim.force_rebuild
    sim.step(1)
    assert np.abs(sim.whist).sum() == 0 and sim.bpos[0, 2] < 0.004


def test_stl_roundtrip_welds_vertices(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    m = TriMesh(v, [[0, 1, 2], [0, 2, 3]], "sq")
    for binary in (False, True):
        m.to_stl(tmp_path / "a.stl", binary=binary)
        m2 = TriMesh.from_stl(tmp_path / "a.stl")
        assert len(m2.vertices) == 4 and m2.n_faces == 2
        assert np.allclose(m2.normals, [[0, 0, 1], [0, 0, 1]])


def test_factory_inserts_without_overlap():
    fac = [{"template": "rice", "material": "rice", "count": 60,
            "region": {"type": "cylinder", "center": [0, 0], "radius": 0.012, "z": [0.002, 0.03]}}]
    tm = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]
    sim = Simulation(make_scene(walls=[floor()], templates=tm, factories=fac))
    assert sim.n_active == 60 and sim.S == 300
    d = np.linalg.norm(sim.spos[:, None] - sim.spos[None], axis=2)
    cut = sim.srad[:, None] + sim.srad[None]
    other = sim.sbody[:, None] != sim.sbody[None]
    assert not np.any((d < cut) & other)
    sim.step(200)                                         # and it runs


def test_history_survives_neighbour_rebuilds():
    """Rebuilding the lists every step (pairs found in another order or orientation) must carry
    the tangential springs over exactly: same trajectory as the normal rebuild schedule."""
    a = Simulation(_bed(EFF + ["rolling_friction"]))
    b = Simulation(_bed(EFF + ["rolling_friction"]))
    for _ in range(300):
        a.step()
        b.force_rebuild = True
        b.step()
    assert b.n_rebuilds == 300 and a.n_rebuilds < 100
    assert np.abs(np.abs(a.phist).sum() - np.abs(b.phist).sum()) < 1e-9 * max(np.abs(a.phist).sum(), 1e-30)
    assert np.allclose(a.bpos, b.bpos, rtol=0, atol=1e-12)
    assert np.allclose(a.bomega, b.bomega, rtol=1e-9, atol=1e-9)


def test_triangle_bins_match_brute_force():
    """Cell lists of triangles (parallel over z-layers) against a plain Python binning, and
    static + moving bins merged per cell as the engine does."""
    from ricedem.engine import neighbors as NB
    rng = np.random.default_rng(3)
    T = 600
    tv = rng.uniform(0, 0.04, (T, 1, 3)) + rng.uniform(-0.003, 0.003, (T, 3, 3))
    lo, inv_h, n, mg = np.zeros(3), 1 / 0.0026, (16, 15, 17), 0.0015

    def brute(tids):
        nx, ny, nz = n
        lists = [[] for _ in range(nx * ny * nz)]
        for t in tids:
            a = np.clip(np.floor((tv[t].min(0) - mg - lo) * inv_h).astype(int), 0, np.array(n) - 1)
            b = np.clip(np.floor((tv[t].max(0) + mg - lo) * inv_h).astype(int), 0, np.array(n) - 1)
            for iz in range(a[2], b[2] + 1):
                for iy in range(a[1], b[1] + 1):
                    for ix in range(a[0], b[0] + 1):
                        lists[(iz * ny + iy) * nx + ix].append(t)
        return lists

    ids_a = np.arange(0, T, 3, dtype=np.int64)
    ids_b = np.setdiff1d(np.arange(T), ids_a).astype(np.int64)
    A = NB.bin_triangles(tv, ids_a, lo, inv_h, *n, mg)
    B = NB.bin_triangles(tv, ids_b, lo, inv_h, *n, mg)
    M = NB.merge_bins(A[0], A[1], B[0], B[1])
    la, lb = brute(ids_a), brute(ids_b)
    for c in range(len(la)):
        assert A[1][A[0][c]:A[0][c + 1]].tolist() == la[c]
        assert M[1][M[0][c]:M[0][c + 1]].tolist() == la[c] + lb[c]


# ------------------------------------------------------------------ memory order (sort_every)
def _pile(sort_every=0, count=80):
    fac = [{"template": "rice", "material": "rice", "count": count, "velocity": [0.0, 0.0, -1.0],
            "region": {"type": "cylinder", "center": [0, 0], "radius": 0.012, "z": [0.002, 0.04]}}]
    tm = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]
    walls = [floor(), {"type": "cylinder", "name": "cup", "material": "steel", "radius": 0.0125,
                       "side": "inside"}]
    return make_scene(walls=walls, templates=tm, factories=fac, dt=2e-5,
                      effects=EFF + ["rolling_friction", "wear"],
                      extra_sim={"sort_every": sort_every,
                                 "domain": {"min": [-0.02, -0.02, -0.005], "max": [0.02, 0.02, 0.06]}})


def test_wall_candidates_are_the_triangles_within_the_skin():
    """Every triangle of a sphere's cell within r + skin of its centre, and no other, in bin
    order, whether the plane pre-test or the point-triangle distance decides (both passes)."""
    from ricedem.engine import kernels as K
    from ricedem.engine import neighbors as NB
    rng = np.random.default_rng(5)
    T, S = 300, 4000
    tv = rng.uniform(0.005, 0.035, (T, 1, 3)) + rng.uniform(-0.004, 0.004, (T, 3, 3))
    tv[:5] = tv[:1]                                 # degenerate triangles: zero normal
    tv[1:5, 1:] = tv[1:5, :1]
    nrm = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
    ln = np.linalg.norm(nrm, axis=1)
    nrm = nrm / np.where(ln > 0, ln, 1.0)[:, None]
    lo, h, n, skin = np.zeros(3), 0.003, (14, 14, 14), 0.0008
    rad = rng.uniform(0.0008, 0.0011, S)
    pos = tv[rng.integers(0, T, S), rng.integers(0, 3, S)] + rng.normal(0, 0.002, (S, 3))
    pos = np.clip(pos, 1e-4, 0.0419)
    c = np.floor((pos - lo) / h).astype(np.int64)
    cell = (c[:, 2] * n[1] + c[:, 1]) * n[0] + c[:, 0]
    bins = NB.bin_triangles(tv, np.arange(T, dtype=np.int64), lo, 1 / h, *n, 0.0011 + skin)
    want, kept = [], 0
    for s in range(S):
        row = []
        for t in bins[1][bins[0][cell[s]]:bins[0][cell[s] + 1]]:
            q = K.closest_on_triangle(*pos[s], *tv[t].ravel())[:3]
            if np.sum((pos[s] - np.array(q)) ** 2) < (rad[s] + skin) ** 2:
                row.append(int(t))
            elif abs(np.dot(pos[s] - tv[t, 0], nrm[t])) >= rad[s] + skin:
                kept += 1
        want.append(row)
    assert sum(map(len, want)) > 1000 and kept > 1000     # both outcomes exercised
    tri_wall = np.zeros(T, np.int64)
    none = np.zeros(0, np.int64)
    wt, geo = np.array([K.W_MESH], np.int64), np.zeros((1, 10))
    counts = np.zeros(S, np.int64)
    bw = np.full((S, 64), -1, np.int32)
    be = np.full((S, 64), -1, np.int32)
    NB.wall_candidates(False, pos, rad, cell, wt, geo, none, bins[0], bins[1], tv, nrm, skin,
                       none, none, none, counts, tri_wall, bw, be)
    start = np.concatenate([[0], np.cumsum(counts)])
    elem, wall = np.zeros(start[-1], np.int64), np.zeros(start[-1], np.int64)
    nb = np.zeros((0, 1), np.int32)
    NB.wall_candidates(True, pos, rad, cell, wt, geo, none, bins[0], bins[1], tv, nrm, skin,
                       start, wall, elem, counts, tri_wall, nb, nb)
    for s in range(S):
        assert elem[start[s]:start[s + 1]].tolist() == want[s]
        assert be[s, :counts[s]].tolist() == want[s]


def test_morton_key_interleaves_the_cell_bits():
    from ricedem.engine.lists import morton_key
    rng = np.random.default_rng(3)
    c = rng.integers(0, 1 << 21, size=(500, 3))
    c[:3] = [[0, 0, 0], [(1 << 21) - 1] * 3, [1, 2, 4]]
    want = np.zeros(len(c), np.int64)
    for b in range(21):
        for d in range(3):
            want |= ((c[:, d] >> b) & 1) << (3 * b + d)
    got = morton_key(c)
    assert np.array_equal(got, want)
    assert got[0] == 0 and got[1] == (1 << 63) - 1 and got[2] == 0b100010001
    # a run of 512 consecutive keys of a 16^3 grid is one 8 x 8 x 8 block
    g = np.stack(np.meshgrid(*[np.arange(16)] * 3, indexing="ij"), -1).reshape(-1, 3)
    first = g[np.argsort(morton_key(g))[:512]]
    assert np.array_equal(first.max(0), [7, 7, 7])


def test_sorted_memory_order_gives_the_same_physics(tmp_path):
    a = Simulation(_pile(0), threads=1)
    b = Simulation(_pile(40), threads=1)
    a.step(2500)
    b.step(2500)
    assert b.n_sorts >= 3 and not np.array_equal(b.body_id, np.arange(b.B))
    assert np.array_equal(np.sort(b.body_id), np.arange(b.B))
    sl = b.slots_of(np.arange(b.B))
    assert np.array_equal(b.body_id[sl], np.arange(b.B))
    # the same bodies in other slots: only the summation order of forces differs
    assert np.abs(b.bpos[sl] - a.bpos).max() < 1e-10
    assert np.abs(b.bvel[sl] - a.bvel).max() < 1e-7
    # spheres follow their body, contact samples and outputs speak in body ids
    for s in (a, b):
        assert np.array_equal(np.diff(s.bs_start), np.full(s.B, 5))
        assert np.array_equal(s.sbody, np.repeat(np.arange(s.B), 5))
    ca, cb = a.contacts(), b.contacts()
    def key(c):      # a pair may be stored from either side
        return sorted((min(i, j), max(i, j), w) if j >= 0 else (i, j, w)
                      for i, j, w in zip(c.body_i.tolist(), c.body_j.tolist(), c.wall.tolist()))
    assert key(ca) == key(cb) and len(ca) > 50
    from ricedem.output import write_particles_csv
    write_particles_csv(a, tmp_path / "a.csv")
    write_particles_csv(b, tmp_path / "b.csv")
    ra = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1)
    rb = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    assert np.array_equal(ra[:, 0], rb[:, 0]) and np.abs(ra[:, 1:4] - rb[:, 1:4]).max() < 1e-9


def test_sorted_run_resumes_exactly(tmp_path):
    a = Simulation(_pile(40), threads=1)
    a.step(400)
    b = Simulation(_pile(40), threads=1)
    b.step(170)
    assert b.n_sorts >= 1
    save_checkpoint(b, tmp_path / "ck.npz")
    c = Simulation(_pile(40), threads=1)
    load_checkpoint(c, tmp_path / "ck.npz")
    assert np.array_equal(c.body_id, b.body_id) and np.array_equal(c.bmass, b.bmass)
    c.step(230)
    assert np.array_equal(a.body_id, c.body_id)
    assert np.array_equal(a.bpos, c.bpos) and np.array_equal(a.bomega, c.bomega)


# ------------------------------------------------------------------ thread pool
def test_openmp_thread_pool_is_preferred_where_available():
    """One TBB parallel region cost 80-400 us to start on this project's machine, OpenMP's
    2 us: the engine asks Numba for OpenMP first unless the user chose a layer."""
    import os
    import subprocess
    import sys
    code = ("import numba\n"
            "try:\n    import numba.np.ufunc.omppool\n    have = True\n"
            "except ImportError:\n    have = False\n"
            "from ricedem import Simulation\n"
            "from ricedem.testing import EFF, lattice_bed, make_scene\n"
            "parts, walls = lattice_bed()\n"
            "Simulation(make_scene(parts, walls, effects=EFF, dt=1e-5), threads=2).step(3)\n"
            "print(have, numba.threading_layer())\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_THREADING_LAYER")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out[1] == ("omp" if out[0] == "True" else out[1])
    env["NUMBA_THREADING_LAYER"] = "workqueue"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out[1] == "workqueue"                         # the user's choice is kept


def _bed_job(seed, threads=None):
    parts, walls = lattice_bed()
    sim = Simulation(make_scene(parts, walls, effects=EFF, dt=1e-5), threads=threads)
    sim.bvel[:, 0] += 0.01 * seed
    sim.step(50)
    return sim.bpos.copy()


def test_process_pool_after_parallel_kernels_in_the_parent():
    """GNU OpenMP is not fork-safe: a forked child of a process that has run a parallel kernel
    aborts. The pool starts its workers with spawn, so this works and agrees with serial."""
    from ricemill.jobs import run_jobs
    want = {s: _bed_job(s, threads=2) for s in (1, 2)}  # the thread pool runs in this process
    got = {i + 1: r for i, r, e in run_jobs(_bed_job, [1, 2], backend="process", jobs=2)
           if e is None}
    assert sorted(got) == [1, 2]
    for s in (1, 2):
        assert np.array_equal(got[s], want[s])


# ------------------------------------------------------------------ progress
def test_progress_in_a_log_is_plain_lines():
    """A tqdm bar in a file is one line of carriage returns; a log gets one line per interval."""
    import io

    from ricedem.engine.progress import LineProgress, make_progress
    log = io.StringIO()
    bar = make_progress(200, stream=log)
    assert isinstance(bar, LineProgress)
    bar.every = 0.0
    for _ in range(4):
        bar.set_postfix_str("t=0.1s 1e+06 particle-steps/s")    # the run loop sets it first
        bar.update(50)
    bar.close()
    bar.close()                                          # closing twice writes one final line
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) == 5
    assert lines[0].startswith("ricedem:  25.0 % 50/200 steps,") and lines[0].endswith("particle-steps/s")
    assert lines[-1].startswith("ricedem: 100.0 % 200/200 steps")


def test_motion_changed_between_steps_takes_effect():
    """update_walls caches each motion's constants; a caller that changes rpm or start in the
    scene between steps (as the benchmarks do) must still get the new motion."""
    drum = {"type": "cylinder", "name": "drum", "material": "steel", "point": [0, 0, 0],
            "axis": [0, 0, 1], "radius": 0.02, "side": "inside",
            "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 60.0}}
    sim = Simulation(make_scene([sphere([0.0, 0.0, 0.0])], [drum], gravity=(0, 0, 0), dt=1e-5,
                                extra_sim={"domain": {"min": [-0.03] * 3, "max": [0.03] * 3}}))
    sim.step(10)
    assert sim.wall_om[0, 2] == pytest.approx(2 * math.pi)
    mot = sim.scene.data["walls"][0]["motion"]
    mot["rpm"] = 120.0
    sim.step(1)
    assert sim.wall_om[0, 2] == pytest.approx(4 * math.pi)
    mot["start"] = 1.0                                  # not started yet: at rest, angle 0
    sim.step(1)
    assert sim.wall_om[0, 2] == 0.0 and sim.wall_state[0, 0] == 0.0


def test_wall_contact_force_vector_at_rest_and_sliding():
    """ContactSample.force (wall contacts, "wear" effect): a sphere at rest on a floor feels m g
    up; one sliding along +x feels the Coulomb force mu Fn against the sliding, Fn = m g."""
    from ricedem.testing import floor, make_scene, sphere
    r, rho, g, mu = 1.1e-3, 1550.0, 9.81, 0.15
    m = rho * 4 / 3 * np.pi * r ** 3
    rest = Simulation(make_scene([sphere([0, 0, r])], [floor()], effects=EFF + ["wear"], dt=2e-6, mu=mu))
    rest.step(40000)                                          # 0.08 s: the bounce has died away
    c = rest.contacts()
    assert len(c) == 1 and c.wall[0] == 0
    assert c.force[0] == pytest.approx([0.0, 0.0, m * g], rel=1e-3, abs=1e-12 * m * g)
    slide = Simulation(make_scene([sphere([0, 0, r - 0.5e-6], vel=(0.3, 0, 0))], [floor()],
                                  effects=EFF + ["wear"], dt=2e-6, mu=mu, e=0.1,
                                  extra_sim={"domain": {"min": [-0.05, -0.01, -0.01], "max": [0.05, 0.01, 0.01]}}))
    slide.step(20000)          # 0.04 s: still sliding (rolling sets in at 2 v0 / (7 mu g) = 0.058 s)
    c = slide.contacts()
    assert c.force[0, 0] == pytest.approx(-mu * c.fn[0], rel=1e-6)
    assert c.fn[0] == pytest.approx(m * g, rel=0.02)


def test_axial_torque_of_wall_forces_is_r_cross_minus_f():
    from ricedem.stats import ContactStatistics, Regions
    cs = ContactStatistics(Regions(z0=0.0, dz=0.01, n=1), ["shaft", "ribs"], 1, 1e-4,
                           torque_parts={"shaft": [0], "ribs": [1]},
                           torque_axis=((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    # a grain at radius 10 mm pushed by the shaft along +y (the grain feels +y, the shaft -y)
    pts = np.array([[0.01, 0.0, 0.005], [0.0, 0.02, 0.005]])
    f_on_grain = np.array([[0.0, 2.0, 5.0], [1.0, 0.0, 0.0]])
    cs.add_sample(0.0, [0, 0], [-1, -1], [0, 1], pts, [1.0, 1.0], [0.0, 0.0], [0.0, 0.0], force=f_on_grain)
    tq = cs.result()["torque_N_m"]
    # shaft: r x (-F) . z = 0.01 * (-2) = -0.02 N m; ribs: (0, 0.02) x (-1, 0) . z = 0.02 N m
    assert [tq["shaft"], tq["ribs"], tq["total"]] == pytest.approx([-0.02, 0.02, 0.0])


@pytest.mark.parametrize("half_angle", [0.0005, 0.0199, 0.0201, 0.1])
def test_a_clump_spinning_about_a_principal_axis_turns_by_omega_t(half_angle):
    """A two-sphere clump spinning about a principal axis keeps its spin, and its orientation
    turns by |omega| t, both where the integration takes cos and sin of the half angle per step
    from their series (below 0.02) and where it calls them (the quaternion rotation of
    kernels/integrate.py)."""
    dt = 1e-5
    w = 2.0 * half_angle / dt
    tpl = [{"name": "pair", "type": "spheres", "spheres": [[-0.002, 0, 0, 0.001], [0.002, 0, 0, 0.001]]}]
    part = {"material": "rice", "template": "pair", "position": [0, 0, 0], "velocity": [0, 0, 0],
            "angular_velocity": [0, 0, w]}
    sim = Simulation(make_scene([part], [], gravity=(0, 0, 0), dt=dt, templates=tpl,
                                extra_sim={"domain": {"min": [-0.01] * 3, "max": [0.01] * 3}}))
    q0 = sim.bquat[0].copy()
    n = 300
    sim.step(n)
    q = sim.bquat[0]
    # relative rotation q q0^-1 (w, x, y, z): its angle about z
    rw = q[0] * q0[0] + q[1] * q0[1] + q[2] * q0[2] + q[3] * q0[3]
    rz = -q[0] * q0[3] + q[3] * q0[0] - q[1] * q0[2] + q[2] * q0[1]
    turned = 2.0 * math.atan2(rz, rw)
    want = math.remainder(w * n * dt, 2 * math.pi)
    assert abs(math.remainder(turned - want, 2 * math.pi)) < 1e-11 * max(1.0, abs(w * n * dt))
    assert np.allclose(sim.bomega[0], [0, 0, w], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("clumps", [True, False])
def test_half_kick_returns_the_largest_displacement_of_the_active_spheres(clumps):
    """first_half returns max |d|^2 over the spheres of active bodies, the number the rebuild
    test starts from, and writes every such sphere's |d|^2; an inactive body's spheres keep
    whatever disp2 they had (here larger than any active one), and its state is not moved."""
    from ricedem.engine import kernels as K
    rng = np.random.default_rng(7)
    B, per = 500, (5 if clumps else 1)
    S = B * per
    active = rng.random(B) < 0.8
    bpos = rng.random((B, 3))
    bvel = rng.normal(size=(B, 3))
    bL = rng.normal(size=(B, 3)) * 1e-9
    bomega = np.zeros((B, 3))
    q = rng.normal(size=(B, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    bF = rng.normal(size=(B, 3)) * 1e-3
    bT = rng.normal(size=(B, 3)) * 1e-7
    bmass = np.full(B, 2e-5)
    binert = np.tile([1e-11, 5e-11, 5.2e-11], (B, 1))
    bs_start = np.arange(0, S + 1, per)
    soff = rng.normal(size=(S, 3)) * 1e-3 if clumps else np.zeros((S, 3))
    spos = np.zeros((S, 3))
    svel = np.zeros((S, 3))
    sref = bpos.repeat(per, axis=0) + rng.normal(size=(S, 3)) * 1e-3
    disp2 = np.zeros(S)
    sphere_active = active.repeat(per)
    disp2[~sphere_active] = 1.0                  # stale, far above any active |d|^2 here
    before = bpos[~active].copy()
    got = K.first_half(clumps, True, active, bpos, bvel, bL, bomega, q, bF, bT, bmass, binert,
                       bs_start, soff, spos, svel, sref, disp2, np.array([0.0, 0.0, -9.81]), 3e-5)
    d2 = ((spos - sref) ** 2).sum(axis=1)
    assert np.array_equal(disp2[sphere_active], d2[sphere_active])
    assert np.all(disp2[~sphere_active] == 1.0)
    assert got == d2[sphere_active].max() and got > 0.0
    assert np.array_equal(bpos[~active], before)
