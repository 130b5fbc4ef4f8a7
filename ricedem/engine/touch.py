"""The rebuild rule "touch": the neighbour lists are rebuilt when a contact missing from them
touches, not when a bound says that one might.

Lists stay valid as long as every contact of the step is in them. The bounds of skin.py say
when that may no longer hold; this rule uses them only as filters and checks the contacts that
get past them one by one:

* a sphere pair missing from the lists was more than `skin` apart at the build, so it can
  touch only if |d_i - d_j| > skin (d = displacement since the build). The spheres are binned
  by their position at the build into the cubes of skin.cube_map; `cube_pass` makes each
  cube's box of displacements, and `pair_pass` looks, for each cube holding a sphere that
  moved more than half the skin, at the cubes around it whose boxes allow a relative
  displacement above the skin: there, at each sphere pair that could have closed, whether it
  touches now and is not listed. Spheres of cubes that are not neighbours were at least a
  cube's side apart at the build, which the caller covers (2 (rmax + max |d|) below it);
* a (sphere, wall element) pair missing from the lists was more than `skin` apart: a sphere
  that moved more than the skin is checked against the analytic walls and the static triangles
  binned to its cell, and a sphere that moved more than the skin in the frame of a moving mesh
  against that mesh's triangles binned at their reference placement, at the cell of the
  sphere's centre taken into that placement.

A contact counts as touching within a relative margin of MARGIN - 1, so that the rounding of
the force kernels cannot make a contact this test missed. The search has a budget (pairs
looked at, per cube that needs it): past it, the lists are rebuilt instead (result BUDGET).
Everything is a function of the positions now and at the build and of the lists, and the
cubes are worked on independently: a resumed run, and a run on any thread count, takes the
same decisions.
"""
import numpy as np
from numba import njit, prange

from .kernels.wall import closest_on_triangle, plane_distance
from .neighbors import cell_of, near_analytic
from .skin import frame_displacement2

MARGIN = 1.0 + 1e-9      # a contact within this factor of touching counts as touching
NONE, PAIR, WALL, NOT_FINITE, BUDGET = 0, 1, 2, 3, 4     # results; all but NONE: rebuild
# `pair_pass` deals the cubes to search out to BLOCKS blocks in turn: they (those of the spheres
# that moved far; in the mill, the chamber's) lie together in the cubes' order, and the threads
# take contiguous parts of a parallel loop, so one thread would get them all. Each cube's
# result depends on that cube alone: the same on any thread count.
BLOCKS = 64


@njit(cache=True)
def cube_members(cube, slot, n_occ, start, members):
    """The spheres of each occupied cube (row slot[cube[s]] of skin.cube_map) in CSR form,
    members[start[q]:start[q + 1]], in increasing sphere index. Once per list build."""
    S = cube.shape[0]
    start[:] = 0
    for s in range(S):
        if cube[s] >= 0:
            start[slot[cube[s]] + 1] += 1
    for q in range(n_occ):
        start[q + 1] += start[q]
    fill = start[:n_occ].copy()
    for s in range(S):
        if cube[s] >= 0:
            q = slot[cube[s]]
            members[fill[q]] = s
            fill[q] += 1


@njit(cache=True)
def _unlisted_triangle(s, px, py, pz, r, c, tcstart, tclist, tri_v, tri_n, tri_wall, wstart, wc_wall,
                       wc_elem):
    """True if sphere s (centre p, radius r) touches a triangle binned to cell c that is not
    among its wall candidates."""
    lim = r * MARGIN
    for q in range(tcstart[c], tcstart[c + 1]):
        t = tclist[q]
        if abs(plane_distance(px, py, pz, tri_v, tri_n, t)) >= lim:
            continue
        qx, qy, qz, _ = closest_on_triangle(px, py, pz, tri_v[t, 0, 0], tri_v[t, 0, 1], tri_v[t, 0, 2],
                                            tri_v[t, 1, 0], tri_v[t, 1, 1], tri_v[t, 1, 2],
                                            tri_v[t, 2, 0], tri_v[t, 2, 1], tri_v[t, 2, 2])
        ex = px - qx
        ey = py - qy
        ez = pz - qz
        if ex * ex + ey * ey + ez * ez >= lim * lim:
            continue
        w = tri_wall[t]
        listed = False
        for e in range(wstart[s], wstart[s + 1]):
            if wc_elem[e] == t and wc_wall[e] == w:
                listed = True
                break
        if not listed:
            return True
    return False


@njit(cache=True)
def _unlisted_analytic(s, px, py, pz, r, analytic, wall_type, wall_geo, wstart, wc_wall):
    for k in range(analytic.shape[0]):
        w = analytic[k]
        if near_analytic(px, py, pz, r, r * (MARGIN - 1.0), wall_type[w], wall_geo[w]):
            listed = False
            for e in range(wstart[s], wstart[s + 1]):
                if wc_wall[e] == w:
                    listed = True
                    break
            if not listed:
                return True
    return False


@njit(inline="always", cache=True)
def _unlisted_mesh(s, px, py, pz, r, e, sref, frames, sk2, lo, inv_h, gx, gy, gz, mb_start, mb_list,
                   tri_v, tri_n, tri_wall, wstart, wc_wall, wc_elem):
    """True if sphere s moved more than the skin in the frame of a moving mesh (a row of
    `frames`, skin.bounds) and touches one of its triangles that is not listed."""
    for f in range(frames.shape[0]):
        t = frames[f, 31]
        if t > 0.0 and e <= t * t:
            continue
        g, x0, x1, x2 = frame_displacement2(px, py, pz, sref[s, 0], sref[s, 1], sref[s, 2], frames, f)
        if g <= sk2:                 # within the skin in that frame, or beyond its reach (-1)
            continue
        # the centre in the mesh's reference placement: R_now^T (x - c - off_now) + c
        lx = frames[f, 6] * x0 + frames[f, 7] * x1 + frames[f, 8] * x2 + frames[f, 0]
        ly = frames[f, 9] * x0 + frames[f, 10] * x1 + frames[f, 11] * x2 + frames[f, 1]
        lz = frames[f, 12] * x0 + frames[f, 13] * x1 + frames[f, 14] * x2 + frames[f, 2]
        ix = min(max(int((lx - lo[0]) * inv_h), 0), gx - 1)
        iy = min(max(int((ly - lo[1]) * inv_h), 0), gy - 1)
        iz = min(max(int((lz - lo[2]) * inv_h), 0), gz - 1)
        if _unlisted_triangle(s, px, py, pz, r, (iz * gy + iy) * gx + ix, mb_start, mb_list, tri_v, tri_n,
                              tri_wall, wstart, wc_wall, wc_elem):
            return True
    return False


@njit(parallel=True, cache=True)
def cube_pass(spos, sref, disp2, srad, start, members, thr2, sp2, hs2, sk2, static_walls, lo, inv_h,
              gx, gy, gz, sb_start, sb_list, analytic, wall_type, wall_geo, frames, mb_start, mb_list,
              tri_v, tri_n, tri_wall, wstart, wc_wall, wc_elem, box, fast, res):
    """Per cube q (rows of `start`): box[q] the box of the displacements of its spheres with
    |d|^2 > sp2 (sp2 < 0: every sphere; the box empty, +inf / -inf, when none), fast[q] = 1 if
    one has |d|^2 > hs2; res[q] WALL if one touches a wall element it does not list (static
    walls when static_walls and |d|^2 > sk2; moving meshes, `_unlisted_mesh`), NOT_FINITE for
    a displacement that is not finite. Spheres with |d|^2 <= thr2 are skipped. Returns the
    largest res and the number of cubes with fast = 1."""
    for q in prange(start.shape[0] - 1):
        b0 = np.inf
        b1 = np.inf
        b2 = np.inf
        b3 = -np.inf
        b4 = -np.inf
        b5 = -np.inf
        fq = 0
        rq = NONE
        for m in range(start[q], start[q + 1]):
            s = members[m]
            e = disp2[s]
            if not e >= 0.0:
                rq = NOT_FINITE
                break
            if e <= thr2:
                continue
            px = spos[s, 0]
            py = spos[s, 1]
            pz = spos[s, 2]
            r = srad[s]
            if e > sp2:
                d0 = px - sref[s, 0]
                d1 = py - sref[s, 1]
                d2 = pz - sref[s, 2]
                b0 = min(b0, d0)
                b1 = min(b1, d1)
                b2 = min(b2, d2)
                b3 = max(b3, d0)
                b4 = max(b4, d1)
                b5 = max(b5, d2)
                if e > hs2:
                    fq = 1
            if static_walls and e > sk2:
                if _unlisted_analytic(s, px, py, pz, r, analytic, wall_type, wall_geo, wstart, wc_wall):
                    rq = WALL
                    break
                c = cell_of(spos, s, lo, inv_h, gx, gy, gz)
                if _unlisted_triangle(s, px, py, pz, r, c, sb_start, sb_list, tri_v, tri_n, tri_wall, wstart,
                                      wc_wall, wc_elem):
                    rq = WALL
                    break
            if _unlisted_mesh(s, px, py, pz, r, e, sref, frames, sk2, lo, inv_h, gx, gy, gz, mb_start, mb_list,
                              tri_v, tri_n, tri_wall, wstart, wc_wall, wc_elem):
                rq = WALL
                break
        box[q, 0] = b0
        box[q, 1] = b1
        box[q, 2] = b2
        box[q, 3] = b3
        box[q, 4] = b4
        box[q, 5] = b5
        fast[q] = fq
        res[q] = rq
    code = NONE
    n_fast = 0
    for q in range(start.shape[0] - 1):
        code = max(code, res[q])
        n_fast += fast[q]
    return code, n_fast


@njit(inline="always", cache=True)
def _listed(i, j, pstart, pj):
    for k in range(pstart[i], pstart[i + 1]):
        if pj[k] == j:
            return True
    for k in range(pstart[j], pstart[j + 1]):
        if pj[k] == i:
            return True
    return False


@njit(cache=True)
def _cube_pairs(a, spos, sref, disp2, srad, sbody, start, members, occ, slot, nx, ny, nz, sp2, hs2, sk2,
                box, pstart, pj, budget):
    """PAIR if a sphere of cube a that moved more than half the skin touches an unlisted sphere
    of a neighbouring cube (or of a) that could have closed on it, BUDGET if more than `budget`
    pairs would have to be looked at to tell, else NONE."""
    ca = occ[a]
    ax = ca % nx
    ay = (ca // nx) % ny
    az = ca // (nx * ny)
    work = 0
    for bz in range(max(az - 1, 0), min(az + 1, nz - 1) + 1):
        for by in range(max(ay - 1, 0), min(ay + 1, ny - 1) + 1):
            for bx in range(max(ax - 1, 0), min(ax + 1, nx - 1) + 1):
                b = slot[(bz * ny + by) * nx + bx]
                if b < 0 or box[b, 0] == np.inf:
                    continue
                g = 0.0
                for k in range(3):
                    w = max(box[a, 3 + k] - box[b, k], box[b, 3 + k] - box[a, k])
                    g += w * w
                if g <= sk2:
                    continue
                for m in range(start[a], start[a + 1]):
                    i = members[m]
                    if not disp2[i] > hs2 or not disp2[i] > sp2:
                        continue
                    di0 = spos[i, 0] - sref[i, 0]
                    di1 = spos[i, 1] - sref[i, 1]
                    di2 = spos[i, 2] - sref[i, 2]
                    # the farthest point of b's box from d_i: within the skin, no sphere of b
                    w0 = max(abs(di0 - box[b, 0]), abs(di0 - box[b, 3]))
                    w1 = max(abs(di1 - box[b, 1]), abs(di1 - box[b, 4]))
                    w2 = max(abs(di2 - box[b, 2]), abs(di2 - box[b, 5]))
                    if w0 * w0 + w1 * w1 + w2 * w2 <= sk2:
                        continue
                    for n in range(start[b], start[b + 1]):
                        j = members[n]
                        if j == i or not disp2[j] > sp2:
                            continue
                        work += 1
                        u0 = di0 - (spos[j, 0] - sref[j, 0])
                        u1 = di1 - (spos[j, 1] - sref[j, 1])
                        u2 = di2 - (spos[j, 2] - sref[j, 2])
                        if u0 * u0 + u1 * u1 + u2 * u2 <= sk2:
                            continue
                        e0 = spos[j, 0] - spos[i, 0]
                        e1 = spos[j, 1] - spos[i, 1]
                        e2 = spos[j, 2] - spos[i, 2]
                        rr = (srad[i] + srad[j]) * MARGIN
                        if (e0 * e0 + e1 * e1 + e2 * e2 < rr * rr and sbody[j] != sbody[i]
                                and not _listed(i, j, pstart, pj)):
                            return PAIR
                    if work > budget:
                        return BUDGET
    return NONE


@njit(parallel=True, cache=True)
def pair_pass(spos, sref, disp2, srad, sbody, start, members, occ, slot, nx, ny, nz, sp2, hs2, sk2, box,
              fast, pstart, pj, budget, res):
    """res[a] = _cube_pairs(a) for every cube with fast[a] (the others untouched). Returns PAIR
    if a cube found one, else the largest of their results."""
    todo = np.flatnonzero(fast)
    for k in prange(BLOCKS):           # the cubes to search dealt out in turn
        for m in range(k, todo.shape[0], BLOCKS):
            a = todo[m]
            res[a] = _cube_pairs(a, spos, sref, disp2, srad, sbody, start, members, occ, slot, nx, ny, nz,
                                 sp2, hs2, sk2, box, pstart, pj, budget)
    code = NONE
    for a in range(start.shape[0] - 1):
        if fast[a]:
            if res[a] == PAIR:
                return PAIR
            code = max(code, res[a])
    return code
