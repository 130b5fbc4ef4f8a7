"""Neighbour lists: when to rebuild, the rebuild itself, and the pair kernel's scatter plan.

Pairs come from a cell sort with cells of 2 rmax + skin; wall candidates from the analytic
walls and from triangles binned in the same cells (static meshes once, moving ones at every
rebuild). Every array of size S or P comes from the state's `Pool` (buffers.py). Works on an
`EngineState` and its pool.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import kernels as K
from . import neighbors as NB
from . import skin as SK
from . import touch as TC
from .walls import mesh_frames, wall_disp

# side of the cubes of the relative-displacement bound, in list cells (2 rmax + skin): above 1,
# so that spheres of cubes further apart than adjacent were more than the skin apart
SKIN_CUBE = 1.5
# rule "touch": the sphere pairs its search may look at, per sphere of the scene, split evenly
# over the cubes that need a search (past it the lists are rebuilt): about what a rebuild's pair
# scan looks at (the warm-fast mill: 49 candidates per sphere), so a search never costs much
# more than the rebuild it saves
TOUCH_BUDGET = 50
TOUCH_FAR = -1           # st.touch_result when a bound of touch_rebuild called the rebuild
_NO_FRAMES = np.zeros((0, SK.FRAME_WIDTH))
_SHAVE = SK.SHAVE          # thresholds shaved: a sphere just at one is still counted


def need_rebuild(st) -> bool:
    """True when a contact missing from the lists may have closed since the last build, or a
    change (insertion, removal, relocation) asked for one.

    The quick test is the classic one: no sphere moved more than half the skin, and no sphere
    (plus wall point, for moving walls) more than the skin. When it fails and `st.skin_test` is
    "relative" (the default), the finer bounds of `skin.py` decide: spheres nearby that moved
    together, and spheres that moved along with a rigid mesh, do not use up the skin
    ("largest": the quick test alone)."""
    if st.force_rebuild:
        return True
    dmax = math.sqrt(st.dmax2)           # max of disp2, from first_half
    pairs_ok = 2.0 * dmax <= st.skin
    # static walls: the sphere's own displacement; moving walls: plus the wall's
    walls_ok = (not st.W or dmax <= st.skin) and (not st.moving_walls or dmax + wall_disp(st) <= st.skin)
    if pairs_ok and walls_ok:
        return False
    if st.skin_test == "touch":
        return touch_rebuild(st, dmax, not pairs_ok, not walls_ok)
    if st.skin_test != "relative":
        return True
    return relative_bound(st, dmax, not pairs_ok, not walls_ok) > st.skin


def touch_rebuild(st, dmax: float, pairs: bool = True, walls: bool = True) -> bool:
    """The rule "touch" of `need_rebuild` (touch.py): rebuild when a sphere pair or a (sphere,
    wall element) missing from the lists touches now, when its search would cost more than
    TOUCH_BUDGET pairs per sphere, or when a bound that it relies on no longer holds (moving
    planes and cylinders: their displacement plus the sphere's within the skin; sphere pairs:
    2 (rmax + max |d|) below a cube's side). `pairs` / `walls`: which the quick test left open.
    The result code is kept in st.touch_result (touch.NONE, PAIR, WALL, NOT_FINITE, BUDGET;
    FAR for a bound)."""
    st.touch_result = TOUCH_FAR
    frames = _NO_FRAMES
    static = False
    if walls:
        if st.moving_walls:
            if any(st.wall_type[i] != K.W_MESH for i in st.moving_idx):     # moving planes, cylinders
                if dmax + wall_disp(st, meshes=False) > st.skin:
                    return True
            frames = mesh_frames(st, st.skin * _SHAVE)
        static = st.W > len(st.moving_idx) and dmax > st.skin * _SHAVE
    side = SKIN_CUBE * st.h
    if pairs and 2.0 * (st.rmax + dmax) >= side * _SHAVE:
        return True
    if not pairs and not len(frames) and not static:
        st.touch_result = TC.NONE
        return False
    slow = max(st.skin - dmax, 0.0) * _SHAVE
    sp2 = (slow * slow if slow > 0.0 else -1.0) if pairs else math.inf
    sk2 = (st.skin * _SHAVE) ** 2
    thr2 = min(sp2, sk2 if static else math.inf)
    for t in frames[:, 31]:
        thr2 = min(thr2, t * t if t > 0.0 else -1.0)
    code = _touch_search(st, thr2, sp2, (0.5 * st.skin * _SHAVE) ** 2, sk2, static, frames)
    st.touch_result = code
    return code != TC.NONE


def _touch_search(st, thr2, sp2, hs2, sk2, static, frames, compile_only=False) -> int:
    """touch.cube_pass with these thresholds, then touch.pair_pass where a cube needs a search
    (`compile_only`: always, with no cube marked, so that both kernels are compiled and look at
    nothing). Returns the result code."""
    if st.skin_cubes is None:                  # reset by every rebuild and restore
        st.skin_cubes = _skin_cubes(st, SKIN_CUBE * st.h)
    c = st.skin_cubes
    sb_start, sb_list = _static_bins(st)
    mb_start, mb_list = _reference_bins(st)
    gx, gy, gz = st.nc
    code, n_fast = TC.cube_pass(st.spos, st.sref, st.disp2, st.srad, c.start, c.members, thr2, sp2, hs2,
                                sk2, static, st.lo, st.inv_h, gx, gy, gz, sb_start, sb_list, st.analytic_walls,
                                st.wall_type, st.wall_geo, frames, mb_start, mb_list, st.tri_v, st.tri_n,
                                st.tri_wall, st.wstart, st.wc_wall, st.wc_elem, c.touch_box, c.touch_fast,
                                c.touch_res)
    if compile_only:
        c.touch_fast[:] = 0
    if (code == TC.NONE and n_fast) or compile_only:
        code = TC.pair_pass(st.spos, st.sref, st.disp2, st.srad, st.sbody, c.start, c.members, c.occ, c.slot,
                            c.n[0], c.n[1], c.n[2], sp2, hs2, sk2, c.touch_box, c.touch_fast, st.pstart, st.pj,
                            int(TOUCH_BUDGET * st.S) // max(n_fast, 1), c.touch_res)
    return int(code)


def compile_touch(st) -> None:
    """Compile (or load) the kernels of the rule "touch" now, by calling them on the current
    lists with thresholds that make them look at nothing: with an empty Numba cache the
    engine does this while its helper process compiles the force kernels (warmup.py), instead
    of a few steps later while nothing else compiles. Changes no state the rule reads (its
    cubes are those it would make for these lists)."""
    inf = math.inf
    _touch_search(st, inf, inf, inf, inf, False, _NO_FRAMES, compile_only=True)


def _static_bins(st) -> tuple:
    """Cell -> triangle lists of the static meshes (binned once, margin rmax + skin)."""
    if st.static_bins is None:
        nx, ny, nz = st.nc
        st.static_bins = NB.bin_triangles(st.tri_v, st.tri_static, st.lo, st.inv_h, nx, ny, nz,
                                          st.rmax + st.skin)
    return st.static_bins


def _reference_bins(st) -> tuple:
    """Cell -> triangle lists of the moving meshes at their reference placement (tri_v0),
    binned once with a margin of rmax, for the rule "touch": a sphere touching a moving
    triangle lies, taken into the mesh's reference placement, in a cell it is binned to."""
    if st.reference_bins is None:
        nx, ny, nz = st.nc
        st.reference_bins = NB.bin_triangles(st.tri_v0, st.tri_moving, st.lo, st.inv_h, nx, ny, nz,
                                             st.rmax * TC.MARGIN)
    return st.reference_bins


def relative_bound(st, dmax: float, pairs: bool = True, walls: bool = True) -> float:
    """How far a contact missing from the lists may have closed since the last build, for
    `need_rebuild` (a conservative bound, see skin.py; above the skin: rebuild): of the sphere
    pairs (`pairs`) and of the spheres and walls (`walls`; the other is known to be within)."""
    b = 0.0
    frames = _NO_FRAMES
    if walls:
        if st.W and dmax > st.skin:            # static walls: the sphere's own displacement
            return dmax
        if st.moving_walls:
            if any(st.wall_type[i] != K.W_MESH for i in st.moving_idx):     # moving planes, cylinders
                b = dmax + wall_disp(st, meshes=False)
                if b > st.skin:
                    return b
            frames = mesh_frames(st, st.skin * _SHAVE)
    side = SKIN_CUBE * st.h
    if pairs and 2.0 * dmax >= side - 2.0 * st.rmax:     # spheres of cubes further apart
        return 2.0 * dmax
    if not pairs and not len(frames):
        return b
    if st.skin_cubes is None:                  # reset by every rebuild and restore
        st.skin_cubes = _skin_cubes(st, side)
    c = st.skin_cubes
    slow = max(st.skin - dmax, 0.0) * _SHAVE if pairs else -1.0      # -1: no pair bound
    bp, bf = SK.bounds(st.spos, st.sref, st.disp2, c.cube, c.slot, c.occ, c.n[0], c.n[1], c.n[2], slow,
                       0.5 * st.skin * _SHAVE, frames, c.box, c.fast, c.touched)
    return max(b, bp, bf)


class SkinCubes(NamedTuple):
    """The cubes of the current lists' build positions (skin.cube_map) and the scratch of the
    rules on them: `box`, `fast`, `touched` of skin.bounds (kept empty between calls), the
    members in CSR form (touch.cube_members) and `touch_box`, `touch_fast`, `touch_res` of
    touch.cube_pass (filled whole at every call)."""
    n: list
    cube: np.ndarray
    slot: np.ndarray
    occ: np.ndarray
    box: np.ndarray
    fast: np.ndarray
    touched: np.ndarray
    start: np.ndarray
    members: np.ndarray
    touch_box: np.ndarray
    touch_fast: np.ndarray
    touch_res: np.ndarray


def _skin_cubes(st, side: float) -> SkinCubes:
    """The cubes of the rebuild rules for the current lists and their scratch, the boxes empty
    (made at the first test after a build; `bounds` leaves them empty again)."""
    n = [max(1, int(math.ceil((st.hi[k] - st.lo[k]) / side))) for k in range(3)]
    pool = st.pool
    cube = pool.get("skin_cube", st.S, (), np.int64)
    slot = pool.get("skin_slot", n[0] * n[1] * n[2], (), np.int64)
    occ = pool.get("skin_occ", st.S, (), np.int64)
    n_occ = SK.cube_map(st.sref, st.sbody, st.active, st.lo, 1.0 / side, n[0], n[1], n[2], cube, slot, occ)
    box = pool.get("skin_box", n_occ, (6,))
    box[:, :3] = np.inf
    box[:, 3:] = -np.inf
    start = pool.get("skin_start", n_occ + 1, (), np.int64)
    members = pool.get("skin_members", st.S, (), np.int64)
    TC.cube_members(cube, slot, n_occ, start, members)
    return SkinCubes(n, cube, slot, occ[:n_occ], box, pool.get("skin_fast", n_occ, (), np.int8, fill=0),
                     pool.get("skin_touched", n_occ, (), np.int64), start, members,
                     pool.get("touch_box", n_occ, (6,)), pool.get("touch_fast", n_occ, (), np.int8),
                     pool.get("touch_res", n_occ, (), np.int64))


def scratch_width(seen: int, width: int) -> int:
    """Width of the one-pass scratch rows for the next rebuild: grows (to 1.5 x the longest row
    seen) after an overflow, never shrinks below 8; memory S x width x 4-8 bytes, transient."""
    if seen > width:
        return int(max(8, math.ceil(1.5 * seen)))
    return width


def alloc_pair_out(st, pool, P: int) -> None:
    st.povl = pool.get("povl", P)
    n = P if st.f_wear else 0
    st.pfn = pool.get("pfn", n)
    st.pvt = pool.get("pvt", n)
    st.pvn = pool.get("pvn", n)
    st.pnew = pool.get("pnew", n, (), np.int8)


def alloc_wall_out(st, pool, E: int) -> None:
    st.e_d = pool.get("e_d", E)
    st.e_cp = pool.get("e_cp", E, (3,))
    st.e_feat = pool.get("e_feat", E, (), np.int64)
    st.e_del = pool.get("e_del", E)
    st.wact = pool.get("wact", E, (), np.int8)
    n = E if st.f_wear else 0
    st.wfn = pool.get("wfn", n)
    st.wvt = pool.get("wvt", n)
    st.wvn = pool.get("wvn", n)
    st.wnew = pool.get("wnew", n, (), np.int8)
    st.wcp = pool.get("wcp", n, (3,))
    st.wnrm = pool.get("wnrm", n, (3,))
    st.wfv = pool.get("wfv", n, (3,))


def plan_scatter(st, pool, cbound=None) -> None:
    """Chunks and halo rows of the pair kernel for the current lists (neighbors.scatter_plan),
    and the accumulator: one 64-byte row per sphere (kernels.AC_*) plus one per halo row.
    Made after every rebuild, with chunks cut by the work at that moment, and on restore
    with the saved chunk bounds `cbound` (the order of the force sums depends on them, so
    a resumed run continues bit for bit)."""
    S = st.S
    P = len(st.pj)
    if cbound is None:
        cum = pool.get("row_work", S + 1, (), np.int64)
        NB.row_work(st.pstart, st.pj, st.spos, st.srad, cum)
        cbound = NB.chunk_bounds(cum, NB.n_chunks(P))
    st.cbound = cbound
    st.tgt = pool.get("tgt", P, (), np.int64)
    st.hbase = pool.get("hbase", len(st.cbound), (), np.int64)
    hj = pool.get("hj", P, (), np.int64)
    H = int(NB.scatter_plan(st.pstart, st.pj, st.cbound, st.tgt, st.hbase, hj,
                            pool.get("plan_mark", S, (), np.int64),
                            pool.get("plan_slot", S, (), np.int64)))
    st.hstart = pool.get("hstart", S + 1, (), np.int64)
    st.hlist = pool.get("hlist", H, (), np.int64)
    NB.transpose(hj[:H], S, st.hstart, st.hlist)
    st.acc = pool.rows("acc", S + H, K.AC_WIDTH)


def _spread3(v):
    """The low 21 bits of v with two zero bits after each (bit b moves to bit 3 b)."""
    v = v & 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


def morton_key(c):
    """Z-order (Morton) index of integer cell coordinates c (N x 3, each below 2**21): cells
    close in space get close keys in all three directions, so a run of consecutive keys is a
    compact block, not a thin slab as in row-major order."""
    c = np.asarray(c, np.int64)
    return _spread3(c[:, 0]) | (_spread3(c[:, 1]) << 1) | (_spread3(c[:, 2]) << 2)


def sort_bodies(st) -> None:
    """Reorder bodies (and their spheres) in memory by the cell of their centre, in Z-order
    (`morton_key`), so that neighbours sit close together in every array the force kernels read
    (as LAMMPS' atom sort) and each chunk of rows of the pair kernel is a compact block of the
    bed, with few partners in other chunks (halo rows). Inactive bodies go last in their old
    order, so factories insert the same ids."""
    st.last_sort_step = st.step_count
    nx, ny, nz = st.nc
    c = np.floor((st.bpos - st.lo) * st.inv_h).astype(np.int64)
    c = np.clip(c, 0, np.array([nx - 1, ny - 1, nz - 1]))
    key = morton_key(c)
    key = np.where(st.active, key, np.iinfo(np.int64).max)
    bp = np.argsort(key, kind="stable")
    if np.array_equal(bp, np.arange(st.B)):
        return
    st.permute_bodies(bp)
    st.n_sorts += 1


def rebuild(st, pool, sort_every: int = 0) -> None:
    """New pair and wall-candidate lists (and, every `sort_every` steps, a memory reorder)."""
    if sort_every and st.step_count - st.last_sort_step >= sort_every:
        sort_bodies(st)
    S = st.S
    par = st.n_rebuilds
    sact = st.active[st.sbody]
    nx, ny, nz = st.nc
    cell = pool.get("cell", S, (), np.int64)
    cstart = pool.get("cstart", nx * ny * nz + 1, (), np.int64)
    order = pool.get("order", S, (), np.int64)
    no = int(NB.cell_sort(st.spos, sact, st.lo, st.inv_h, nx, ny, nz, cell, cstart, order))
    order = order[:no]
    counts = pool.get("counts", S, (), np.int64, fill=0)
    ps = pool.get("ps", no, (3,))
    rs = pool.get("rs", no)
    bs = pool.get("bs", no, (), np.int64)
    NB.gather_sorted(order, st.spos, st.srad, st.sbody, ps, rs, bs)
    dummy = np.zeros(0, np.int64)
    nobuf = np.zeros((0, 1), np.int32)
    # one pass into fixed-width scratch rows; the second (fill) pass only when a row overflowed
    buf = pool.get("pair_rows", S, (st.pair_width,), np.int32)
    NB.scan_pairs(False, ps, rs, bs, order, cell, cstart, nx, ny, nz, st.skin, counts,
                  dummy, dummy, dummy, buf)
    pstart = pool.double("pstart", par, S + 1)
    pstart[0] = 0
    np.cumsum(counts, out=pstart[1:])
    P = int(pstart[-1])
    pi = pool.double("pi", par, P)
    pj = pool.double("pj", par, P)
    cmax = int(counts.max()) if S else 0
    if cmax <= st.pair_width:
        NB.compact_rows(buf, counts, pstart, pi, pj)
    else:
        NB.scan_pairs(True, ps, rs, bs, order, cell, cstart, nx, ny, nz, st.skin, counts,
                      pstart, pi, pj, nobuf)
    st.pair_width = scratch_width(cmax, st.pair_width)
    hist = pool.double("phist", par, P, (3,), np.float64)
    touch = pool.double("ptouch", par, P, (), np.int8)
    NB.transfer_pairs(st.pstart, st.pj, st.phist, st.ptouch, pstart, pj, hist, touch, st.reset)
    st.pstart, st.pi, st.pj, st.phist, st.ptouch = pstart, pi, pj, hist, touch
    alloc_pair_out(st, pool, P)
    plan_scatter(st, pool)
    if st.W:
        _rebuild_walls(st, pool, cell, par)
    st.sref[:] = st.spos
    st.disp2[:] = 0.0
    st.wall_state_ref[:] = st.wall_state
    st.wall_geo_ref = st.wall_geo.copy()
    st.reset[:] = False
    st.skin_cubes = None
    st.force_rebuild = False
    st.n_rebuilds += 1


def _rebuild_walls(st, pool, cell, par) -> None:
    """Wall-candidate lists: every (sphere, wall or triangle) within the skin."""
    S = st.S
    nx, ny, nz = st.nc
    if st.T:
        # static meshes are binned once; moving ones at every rebuild
        static_bins = _static_bins(st)
        if len(st.tri_moving):
            mb = NB.bin_triangles(st.tri_v, st.tri_moving, st.lo, st.inv_h, nx, ny, nz, st.rmax + st.skin)
            tcstart, tclist = NB.merge_bins(static_bins[0], static_bins[1], mb[0], mb[1])
        else:
            tcstart, tclist = static_bins
    else:
        tcstart = np.zeros(nx * ny * nz + 1, np.int64)
        tclist = np.zeros(0, np.int64)
    wc = pool.get("wcounts", S, (), np.int64)      # written for every sphere
    dummy_i = np.zeros(0, np.int64)
    bw = pool.get("wall_rows", S, (st.wall_width,), np.int32)   # int32: half the memory
    be = pool.get("elem_rows", S, (st.wall_width,), np.int32)
    NB.wall_candidates(False, st.spos, st.srad, cell, st.wall_type, st.wall_geo,
                       st.analytic_walls, tcstart, tclist, st.tri_v, st.tri_n, st.skin,
                       st.wstart, dummy_i, dummy_i, wc, st.tri_wall, bw, be)
    wstart = pool.double("wstart", par, S + 1)
    wstart[0] = 0
    np.cumsum(wc, out=wstart[1:])
    E = int(wstart[-1])
    wc_wall = pool.double("wc_wall", par, E)
    wc_elem = pool.double("wc_elem", par, E)
    wmax = int(wc.max()) if S else 0
    if wmax <= st.wall_width:
        NB.compact_rows2(bw, be, wc, wstart, wc_wall, wc_elem)
    else:
        nb = np.zeros((0, 1), np.int32)
        NB.wall_candidates(True, st.spos, st.srad, cell, st.wall_type, st.wall_geo,
                           st.analytic_walls, tcstart, tclist, st.tri_v, st.tri_n, st.skin,
                           wstart, wc_wall, wc_elem, wc, st.tri_wall, nb, nb)
    st.wall_width = scratch_width(wmax, st.wall_width)
    whist = pool.double("whist", par, E, (3,), np.float64)
    wside = pool.double("wside", par, E)
    wtouch = pool.double("wtouch", par, E, (), np.int8)
    NB.transfer_walls(st.wstart, st.wc_wall, st.wc_elem, st.whist, st.wside, st.wtouch,
                      wstart, wc_wall, wc_elem, whist, wside, wtouch, st.reset)
    st.wstart, st.wc_wall, st.wc_elem, st.whist, st.wside = wstart, wc_wall, wc_elem, whist, wside
    st.wtouch = wtouch
    alloc_wall_out(st, pool, E)
