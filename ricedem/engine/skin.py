"""Bounds for the rebuild test: how far a contact missing from the neighbour lists may have
closed since the last list build.

A pair missing from the lists was more than `skin` apart (gap between surfaces) at the build,
so it can touch only once |d_i - d_j| > skin, d = displacement since the build. The classic
test bounds that by 2 max |d| (the "half the skin" rule of LAMMPS and LIGGGHTS). In a mill the
fastest spheres are grains that the ribs drag along together with their neighbours, so the
relative displacement of nearby spheres stays well below twice the largest one. `bounds`
bins the spheres by their position at the build into cubes of side L > 2 rmax + skin
(`cube_map`); for two spheres of the same or adjacent cubes |d_i - d_j| is at most the
distance between the boxes that hold the d of each cube. Spheres of cubes further apart were
at least L - 2 rmax apart, which the caller covers with 2 max |d| < L - 2 rmax.

A (sphere, triangle) candidate missing from the lists had a gap above the skin at the build in
the frame of its mesh, where the triangles do not move; `bounds` also gives the largest
displacement of a sphere in the frame of each rigidly moving mesh.

Only spheres that moved far enough to matter are visited, so the test costs little more than
one pass over the displacements. Pure functions of the positions now and at the build: a
resumed run takes the same rebuild decisions.
"""
import math

import numpy as np
from numba import njit

from .neighbors import cell_of


FRAME_WIDTH = 32      # a frame row of `bounds`: c, u, R_now^T (9), off_now, R_ref^T (9), off_ref,
                      # reach, and the |d| below which a sphere cannot have used up the skin
SHAVE = 1.0 - 1e-9    # skin thresholds shaved: a sphere just at one is still counted


@njit(inline="always", cache=True)
def frame_displacement2(px, py, pz, rx, ry, rz, frames, f):
    """(|d'|^2, x): the squared displacement since the build of a sphere now at p (at r at the
    build) in the frame of moving mesh `frames[f]` (a row of `bounds`), and x = p - c - off_now;
    |d'|^2 is -1 when p is `reach` or farther from the mesh's axis (the sphere cannot touch it)."""
    x0 = px - frames[f, 0] - frames[f, 15]
    x1 = py - frames[f, 1] - frames[f, 16]
    x2 = pz - frames[f, 2] - frames[f, 17]
    reach = frames[f, 30]
    if reach < np.inf:
        a = x0 * frames[f, 3] + x1 * frames[f, 4] + x2 * frames[f, 5]
        p0 = x0 - a * frames[f, 3]
        p1 = x1 - a * frames[f, 4]
        p2 = x2 - a * frames[f, 5]
        if p0 * p0 + p1 * p1 + p2 * p2 >= reach * reach:
            return -1.0, x0, x1, x2
    y0 = rx - frames[f, 0] - frames[f, 27]
    y1 = ry - frames[f, 1] - frames[f, 28]
    y2 = rz - frames[f, 2] - frames[f, 29]
    g = 0.0
    for k in range(3):
        d = (frames[f, 6 + 3 * k] * x0 + frames[f, 7 + 3 * k] * x1 + frames[f, 8 + 3 * k] * x2
             - frames[f, 18 + 3 * k] * y0 - frames[f, 19 + 3 * k] * y1 - frames[f, 20 + 3 * k] * y2)
        g += d * d
    return g, x0, x1, x2


@njit(cache=True)
def cube_map(sref, sbody, active, lo, inv_l, nx, ny, nz, cube, slot, occ):
    """The cubes of `bounds`, made once per list build: cube[s] the cube of active sphere s's
    position at the build (-1: inactive), slot[c] a row number for each occupied cube (-1:
    empty), occ[row] its cube. Returns the number of occupied cubes."""
    S = sref.shape[0]
    slot[:] = -1
    n_occ = 0
    for s in range(S):
        cube[s] = -1
        if not active[sbody[s]]:
            continue
        c = cell_of(sref, s, lo, inv_l, nx, ny, nz)
        cube[s] = c
        if slot[c] < 0:
            slot[c] = n_occ
            occ[n_occ] = c
            n_occ += 1
    return n_occ


@njit(cache=True)
def bounds(spos, sref, disp2, cube, slot, occ, nx, ny, nz, slow_pairs, half_skin, frames, box, fast,
           touched):
    """(pair bound, frame bound): how far a contact missing from the lists may have closed.

    Pair bound (0 when slow_pairs < 0): the largest bound of |d_i - d_j| over spheres i, j of
    the same or adjacent cubes, the distance between the boxes holding the displacements d of
    each cube. A pair can close only if |d_i| + |d_j| > skin, so only spheres with |d| above
    `slow_pairs` (skin minus the largest |d|; at 0 every sphere) enter the boxes, and only
    cubes holding a sphere with |d| > half_skin are paired with their neighbours (the caller
    shaves both a little off, so that disp2's rounding cannot drop a sphere that counts).
    Frame bound: the largest displacement of a sphere in the frame of each moving mesh, a row
    of `frames` (FRAME_WIDTH numbers: the mesh placed as x = R (x0 - c) + c + off, now and at
    the build, with the inverse rotations R^T), over the spheres whose centre is now within
    `reach` of the axis (c, unit u; inf: every sphere) and whose |d| exceeds the row's last
    number (below it the sphere cannot have used up the skin in that frame).
    disp2: |d|^2 per sphere (from the integration). Serial: the few fast spheres are the work.
    Scratch, kept empty between calls: box (n_occ, 6) at +inf / -inf, fast (n_occ,) at 0;
    touched (n_occ,)."""
    S = spos.shape[0]
    nf = frames.shape[0]
    # |d|^2 at or below which a sphere counts for nothing (-1: every sphere counts)
    thr2 = np.inf if slow_pairs < 0.0 else (slow_pairs * slow_pairs if slow_pairs > 0.0 else -1.0)
    for f in range(nf):                 # a threshold <= 0: every sphere near the mesh counts
        t = frames[f, 31]
        thr2 = min(thr2, t * t if t > 0.0 else -1.0)
    sp2 = slow_pairs * slow_pairs
    hs2 = half_skin * half_skin
    nt = 0
    bf = 0.0
    for s in range(S):
        e = disp2[s]
        if not e >= 0.0 and cube[s] >= 0:       # NaN: no bound (the step's guard then stops)
            return np.inf, np.inf
        if e <= thr2 or cube[s] < 0:
            continue
        d0 = spos[s, 0] - sref[s, 0]
        d1 = spos[s, 1] - sref[s, 1]
        d2 = spos[s, 2] - sref[s, 2]
        if slow_pairs == 0.0 or (slow_pairs > 0.0 and e > sp2):
            q = slot[cube[s]]
            if box[q, 0] == np.inf:
                touched[nt] = q
                nt += 1
            box[q, 0] = min(box[q, 0], d0)
            box[q, 1] = min(box[q, 1], d1)
            box[q, 2] = min(box[q, 2], d2)
            box[q, 3] = max(box[q, 3], d0)
            box[q, 4] = max(box[q, 4], d1)
            box[q, 5] = max(box[q, 5], d2)
            if e > hs2:
                fast[q] = 1
        for f in range(nf):
            t = frames[f, 31]
            if t > 0.0 and e <= t * t:
                continue
            g, _, _, _ = frame_displacement2(spos[s, 0], spos[s, 1], spos[s, 2], sref[s, 0], sref[s, 1],
                                             sref[s, 2], frames, f)
            bf = max(bf, g)
    bp = 0.0
    for m in range(nt):
        a = touched[m]
        if not fast[a]:
            continue
        ca = occ[a]
        ax = ca % nx
        ay = (ca // nx) % ny
        az = ca // (nx * ny)
        for dz in range(-1, 2):
            bz = az + dz
            if bz < 0 or bz >= nz:
                continue
            for dy in range(-1, 2):
                by = ay + dy
                if by < 0 or by >= ny:
                    continue
                for dx in range(-1, 2):
                    bx = ax + dx
                    if bx < 0 or bx >= nx:
                        continue
                    b = slot[(bz * ny + by) * nx + bx]
                    if b < 0 or box[b, 0] == np.inf:
                        continue
                    g = 0.0
                    for k in range(3):
                        w = max(box[a, 3 + k] - box[b, k], box[b, 3 + k] - box[a, k])
                        g += w * w
                    bp = max(bp, g)
    for m in range(nt):
        a = touched[m]
        fast[a] = 0
        for k in range(3):
            box[a, k] = np.inf
            box[a, 3 + k] = -np.inf
    return math.sqrt(bp), math.sqrt(bf)
