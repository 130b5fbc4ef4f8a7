"""Cell lists (counting sort) and Verlet lists for sphere pairs and sphere-wall candidates.

Pairs are stored once (half-shell search, in the row of the sphere that found them) in CSR
form by i (`pstart`, `pj`). The pair kernel adds each pair's force to both spheres; a
`scatter_plan` splits the rows into chunks and gives each chunk "halo" rows for partners outside
it, so chunks run in parallel without write conflicts (`transpose` indexes the halo rows by
sphere for the final sum).
Lists are rebuilt when a contact missing from them may have closed (lists.need_rebuild, with the
bounds of skin.py); contact history is carried over from the old lists by matching (i, j) and
(wall, element).
"""
import math

import numpy as np
from numba import njit, prange

from .kernels.common import W_CYL, W_MESH, W_PLANE
from .kernels.wall import plane_distance


@njit(inline="always", cache=True)
def cell_of(pos, s, lo, inv_h, nx, ny, nz):
    """Cell (z-major index) of point pos[s] in a grid of cells 1 / inv_h wide from lo; points
    outside the grid go to its edge cells."""
    ix = min(max(int((pos[s, 0] - lo[0]) * inv_h), 0), nx - 1)
    iy = min(max(int((pos[s, 1] - lo[1]) * inv_h), 0), ny - 1)
    iz = min(max(int((pos[s, 2] - lo[2]) * inv_h), 0), nz - 1)
    return (iz * ny + iy) * nx + ix


@njit(cache=True)
def cell_sort(spos, sact, lo, inv_h, nx, ny, nz, cell, start, order):
    """Counting sort of the active spheres by cell, into caller-owned arrays (reused between
    rebuilds: fresh ones would be page-faulted in at every rebuild). cell (S,): cell of each
    sphere, -1 if inactive; start (C + 1,): CSR offsets into order; order (S,): sphere indices
    in cell order, its first start[C] entries used. Returns start[C], the active count."""
    S = spos.shape[0]
    C = nx * ny * nz
    start[:] = 0
    for s in range(S):
        if not sact[s]:
            cell[s] = -1
            continue
        c = cell_of(spos, s, lo, inv_h, nx, ny, nz)
        cell[s] = c
        start[c + 1] += 1
    for c in range(C):
        start[c + 1] += start[c]
    # fill pointers: start[c] is advanced while placing, then shifted back by one cell
    for s in range(S):
        c = cell[s]
        if c >= 0:
            order[start[c]] = s
            start[c] += 1
    for c in range(C, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    return start[C]


@njit(parallel=True, cache=True)
def gather_sorted(order, spos, srad, sbody, ps, rs, bs):
    """Copy positions, radii and bodies into cell order (contiguous neighbour scans)."""
    for q in prange(order.shape[0]):
        s = order[q]
        ps[q, 0] = spos[s, 0]
        ps[q, 1] = spos[s, 1]
        ps[q, 2] = spos[s, 2]
        rs[q] = srad[s]
        bs[q] = sbody[s]


@njit(parallel=True, cache=True)
def scan_pairs(fill, ps, rs, bs, order, cell, cstart, nx, ny, nz, skin, counts, pstart, pi, pj, buf):
    """Half-shell cell search: every pair of spheres of different bodies with a gap below the
    skin is found once, by the sphere that comes first in cell order, and stored in that
    sphere's row (so pi[k] is not always < pj[k]). fill=False counts per sphere, fill=True writes
    the pairs at pstart[i]. Rows are in a fixed order for a given configuration.

    One-pass use: with fill=False and a scratch `buf` of shape (S, W) (int32; (0, W) for none),
    the first W partners of sphere i also go to buf[i, :W] (counts[i] is the full count);
    `compact_rows` then builds the CSR lists, and only if a row is longer than W is the
    fill=True pass needed."""
    n = order.shape[0]
    use_buf = (not fill) and buf.shape[0] > 0
    W = buf.shape[1]
    for q in prange(n):
        i = order[q]
        c = cell[i]
        ix = c % nx
        iy = (c // nx) % ny
        iz = c // (nx * ny)
        xi = ps[q, 0]
        yi = ps[q, 1]
        zi = ps[q, 2]
        ri = rs[q] + skin
        bi = bs[q]
        k = 0
        if fill:
            k = pstart[i]
        m = 0
        for dz in range(0, 2):
            jz = iz + dz
            if jz >= nz:
                continue
            for dy in range(-1, 2):
                if dz == 0 and dy < 0:
                    continue
                jy = iy + dy
                if jy < 0 or jy >= ny:
                    continue
                base = (jz * ny + jy) * nx
                x1 = min(ix + 1, nx - 1)
                if dz == 0 and dy == 0:
                    a = q + 1                       # rest of the own cell, then cell ix+1
                else:
                    a = cstart[base + max(ix - 1, 0)]
                for q2 in range(a, cstart[base + x1 + 1]):
                    if bs[q2] == bi:
                        continue
                    ex = ps[q2, 0] - xi
                    ey = ps[q2, 1] - yi
                    ez = ps[q2, 2] - zi
                    cut = ri + rs[q2]
                    if ex * ex + ey * ey + ez * ez < cut * cut:
                        if fill:
                            pi[k] = i
                            pj[k] = order[q2]
                            k += 1
                        elif use_buf and m < W:
                            buf[i, m] = order[q2]
                        m += 1
        if not fill:
            counts[i] = m


@njit(parallel=True, cache=True)
def compact_rows(buf, counts, start, rows, cols):
    """CSR lists from fixed-width scratch rows (every counts[i] <= buf.shape[1])."""
    S = counts.shape[0]
    for i in prange(S):
        k = start[i]
        for m in range(counts[i]):
            rows[k + m] = i
            cols[k + m] = buf[i, m]


@njit(parallel=True, cache=True)
def compact_rows2(buf_a, buf_b, counts, start, out_a, out_b):
    """Two parallel CSR columns (wall, element) from fixed-width scratch rows."""
    S = counts.shape[0]
    for i in prange(S):
        k = start[i]
        for m in range(counts[i]):
            out_a[k + m] = buf_a[i, m]
            out_b[k + m] = buf_b[i, m]


@njit(parallel=True, cache=True)
def permute_rows(old_start, rows, new_start, out_index):
    """For a CSR list re-indexed by a row permutation (new row i = old row rows[i]): the old
    entry index of every new entry (out_index[k_new] = k_old); the caller gathers its columns."""
    n = rows.shape[0]
    for i in prange(n):
        a = old_start[rows[i]]
        k = new_start[i]
        for m in range(new_start[i + 1] - new_start[i]):
            out_index[k + m] = a + m


@njit(cache=True)
def transpose(pj, S, tstart, tlist):
    """Rows by second sphere: tlist[tstart[j]:tstart[j + 1]] are the pair indices k with
    pj[k] == j, in increasing k. Caller-owned outputs: tstart (S + 1,), tlist (len(pj),)."""
    P = pj.shape[0]
    tstart[:] = 0
    for k in range(P):
        tstart[pj[k] + 1] += 1
    for s in range(S):
        tstart[s + 1] += tstart[s]
    for k in range(P):
        j = pj[k]
        tlist[tstart[j]] = k
        tstart[j] += 1
    for s in range(S, 0, -1):
        tstart[s] = tstart[s - 1]
    tstart[0] = 0


# cost of a touching pair in the pair kernel, in units of a listed pair that does not touch
# (30k-sphere drum, one thread: about 60 ns against 11 ns)
TOUCH_WEIGHT = 5


@njit(parallel=True, cache=True)
def row_work(pstart, pj, spos, srad, cum):
    """cum[i + 1] - cum[i]: the pair kernel's expected work on row i (listed pairs, plus
    TOUCH_WEIGHT - 1 more for each that touches now). Returned as the cumulative sum in cum."""
    S = pstart.shape[0] - 1
    cum[0] = 0
    for i in prange(S):
        w = 0
        for k in range(pstart[i], pstart[i + 1]):
            j = pj[k]
            dx = spos[j, 0] - spos[i, 0]
            dy = spos[j, 1] - spos[i, 1]
            dz = spos[j, 2] - spos[i, 2]
            rs = srad[i] + srad[j]
            w += TOUCH_WEIGHT if dx * dx + dy * dy + dz * dz < rs * rs else 1
        cum[i + 1] = w
    for i in range(S):
        cum[i + 1] += cum[i]


def chunk_bounds(cum, nch):
    """Row boundaries of `nch` contiguous chunks of about equal work (cum from `row_work`).
    Contiguous, because each thread then works on its own part of the domain, whose arrays
    stay in its core's cache from one kernel to the next (interleaving the chunks over the
    threads made the 2-thread step 20 % slower)."""
    S = len(cum) - 1
    W = int(cum[-1])
    cb = np.searchsorted(cum, (np.arange(nch + 1, dtype=np.int64) * W) // nch, side="left")
    cb = np.minimum(cb, S).astype(np.int64)
    cb[0] = 0
    cb[-1] = S
    return cb


def n_chunks(P):
    """Chunks of the pair kernel: a function of the list length only (never of the thread
    count), so that results are bitwise the same on any number of threads. 32 keep up to about
    16 threads balanced; more chunks mean more halo rows (30k-sphere drum: 1.9k halo rows with
    8 chunks, 8.9k with 32, 18k with 64; pair and sphere kernels together 1 % and 3 % slower
    than with 8). Small lists get fewer chunks, so that each has some work."""
    return int(min(32, max(1, P // 512)))


@njit(cache=True)
def scatter_plan(pstart, pj, cbound, tgt, hbase, hj, mark, slot):
    """Where the pair kernel adds each pair's share for its second sphere j (kernels.pair_forces).
    In chunk c (rows cbound[c]:cbound[c + 1]) that is j's own row, tgt[k] = j, when j is a row
    of the chunk; otherwise a halo row of the chunk, one per distinct such j, numbered in order
    of first appearance: tgt[k] = S + h, hj[h] = j, with chunk c's halo rows in
    hbase[c]:hbase[c + 1]. Serial and deterministic. `mark`, `slot`: scratch of length S;
    `hj` needs room for len(pj). Returns the number of halo rows."""
    S = pstart.shape[0] - 1
    nch = cbound.shape[0] - 1
    for s in range(S):
        mark[s] = -1
    n = 0
    for c in range(nch):
        i0 = cbound[c]
        i1 = cbound[c + 1]
        hbase[c] = n
        for k in range(pstart[i0], pstart[i1]):
            j = pj[k]
            if j >= i0 and j < i1:
                tgt[k] = j
            else:
                if mark[j] != c:
                    mark[j] = c
                    slot[j] = n
                    hj[n] = j
                    n += 1
                tgt[k] = S + slot[j]
    hbase[nch] = n
    return n


@njit(parallel=True, cache=True)
def transfer_pairs(old_pstart, old_pj, old_hist, old_touch, pstart, pj, hist, touch, reset):
    """Carry each pair's spring history and its `touch` flag (touching at the last step) from
    the old lists to the new ones; new pairs and reset spheres start from zero."""
    S = pstart.shape[0] - 1
    for i in prange(S):
        for k in range(pstart[i], pstart[i + 1]):
            hist[k, 0] = 0.0
            hist[k, 1] = 0.0
            hist[k, 2] = 0.0
            touch[k] = 0
            if reset[i] or reset[pj[k]]:
                continue
            j = pj[k]
            found = False
            for q in range(old_pstart[i], old_pstart[i + 1]):
                if old_pj[q] == j:
                    hist[k, 0] = old_hist[q, 0]
                    hist[k, 1] = old_hist[q, 1]
                    hist[k, 2] = old_hist[q, 2]
                    touch[k] = old_touch[q]
                    found = True
                    break
            if not found:
                # the pair was stored the other way round (j, i): displacement of i w.r.t. j
                # is minus that of j w.r.t. i
                for q in range(old_pstart[j], old_pstart[j + 1]):
                    if old_pj[q] == i:
                        hist[k, 0] = -old_hist[q, 0]
                        hist[k, 1] = -old_hist[q, 1]
                        hist[k, 2] = -old_hist[q, 2]
                        touch[k] = old_touch[q]
                        break


@njit(parallel=True, cache=True)
def bin_triangles(tri_v, tids, lo, inv_h, nx, ny, nz, margin):
    """Cell -> triangle lists for the triangles `tids`; each goes to every cell its AABB
    (+margin) touches. Parallel over z-layers of cells (a layer's cells are written by one
    thread only); within a cell the triangles keep the order of `tids`."""
    T = tids.shape[0]
    C = nx * ny * nz
    rng = np.empty((T, 6), np.int64)
    for q in prange(T):
        t = tids[q]
        for d in range(3):
            mn = min(tri_v[t, 0, d], tri_v[t, 1, d], tri_v[t, 2, d]) - margin
            mx = max(tri_v[t, 0, d], tri_v[t, 1, d], tri_v[t, 2, d]) + margin
            n = nx if d == 0 else (ny if d == 1 else nz)
            a = int(math.floor((mn - lo[d]) * inv_h))
            b = int(math.floor((mx - lo[d]) * inv_h))
            rng[q, 2 * d] = min(max(a, 0), n - 1)
            rng[q, 2 * d + 1] = min(max(b, 0), n - 1)
    # triangles listed per z-layer (counting sort by layer, serial but O(T x layers spanned))
    lc = np.zeros(nz + 1, np.int64)
    for q in range(T):
        for iz in range(rng[q, 4], rng[q, 5] + 1):
            lc[iz + 1] += 1
    for iz in range(nz):
        lc[iz + 1] += lc[iz]
    lf = lc[:nz].copy()
    lt = np.empty(lc[nz], np.int64)
    for q in range(T):
        for iz in range(rng[q, 4], rng[q, 5] + 1):
            lt[lf[iz]] = q
            lf[iz] += 1
    count = np.zeros(C + 1, np.int64)
    for iz in prange(nz):
        for m in range(lc[iz], lc[iz + 1]):
            q = lt[m]
            for iy in range(rng[q, 2], rng[q, 3] + 1):
                for ix in range(rng[q, 0], rng[q, 1] + 1):
                    count[(iz * ny + iy) * nx + ix + 1] += 1
    for c in range(C):
        count[c + 1] += count[c]
    lst = np.empty(count[C], np.int64)
    for iz in prange(nz):
        base = iz * ny * nx
        fill = count[base:base + ny * nx].copy()
        for m in range(lc[iz], lc[iz + 1]):
            q = lt[m]
            t = tids[q]
            for iy in range(rng[q, 2], rng[q, 3] + 1):
                for ix in range(rng[q, 0], rng[q, 1] + 1):
                    c = iy * nx + ix
                    lst[fill[c]] = t
                    fill[c] += 1
    return count, lst


@njit(parallel=True, cache=True)
def merge_bins(a_start, a_lst, b_start, b_lst):
    """Cell lists of two triangle sets in one (per cell: a's triangles, then b's)."""
    C = a_start.shape[0] - 1
    start = np.empty(C + 1, np.int64)
    start[0] = 0
    for c in range(C):
        start[c + 1] = start[c] + (a_start[c + 1] - a_start[c]) + (b_start[c + 1] - b_start[c])
    lst = np.empty(start[C], np.int64)
    for c in prange(C):
        k = start[c]
        for q in range(a_start[c], a_start[c + 1]):
            lst[k] = a_lst[q]
            k += 1
        for q in range(b_start[c], b_start[c + 1]):
            lst[k] = b_lst[q]
            k += 1
    return start, lst


@njit(inline="always", cache=True)
def _tri_dist2(px, py, pz, tri_v, t):
    # squared distance point-triangle (same regions as kernels.closest_on_triangle)
    ax = tri_v[t, 0, 0]
    ay = tri_v[t, 0, 1]
    az = tri_v[t, 0, 2]
    abx = tri_v[t, 1, 0] - ax
    aby = tri_v[t, 1, 1] - ay
    abz = tri_v[t, 1, 2] - az
    acx = tri_v[t, 2, 0] - ax
    acy = tri_v[t, 2, 1] - ay
    acz = tri_v[t, 2, 2] - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    qx = ax
    qy = ay
    qz = az
    done = False
    if d1 <= 0.0 and d2 <= 0.0:
        done = True
    if not done:
        bpx = px - tri_v[t, 1, 0]
        bpy = py - tri_v[t, 1, 1]
        bpz = pz - tri_v[t, 1, 2]
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx = px - tri_v[t, 2, 0]
        cpy = py - tri_v[t, 2, 1]
        cpz = pz - tri_v[t, 2, 2]
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            qx = tri_v[t, 1, 0]
            qy = tri_v[t, 1, 1]
            qz = tri_v[t, 1, 2]
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            v = d1 / (d1 - d3)
            qx = ax + v * abx
            qy = ay + v * aby
            qz = az + v * abz
        elif d6 >= 0.0 and d5 <= d6:
            qx = tri_v[t, 2, 0]
            qy = tri_v[t, 2, 1]
            qz = tri_v[t, 2, 2]
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            w = d2 / (d2 - d6)
            qx = ax + w * acx
            qy = ay + w * acy
            qz = az + w * acz
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            qx = tri_v[t, 1, 0] + w * (tri_v[t, 2, 0] - tri_v[t, 1, 0])
            qy = tri_v[t, 1, 1] + w * (tri_v[t, 2, 1] - tri_v[t, 1, 1])
            qz = tri_v[t, 1, 2] + w * (tri_v[t, 2, 2] - tri_v[t, 1, 2])
        else:
            den = 1.0 / (va + vb + vc)
            v = vb * den
            w = vc * den
            qx = ax + abx * v + acx * w
            qy = ay + aby * v + acy * w
            qz = az + abz * v + acz * w
    ex = px - qx
    ey = py - qy
    ez = pz - qz
    return ex * ex + ey * ey + ez * ez


@njit(inline="always", cache=True)
def near_analytic(px, py, pz, r, skin, wt, geo):
    """True if the centre p of a sphere of radius r is within r + skin of analytic wall geo
    (W_PLANE: signed distance below r + skin, so behind the plane too; W_CYL: the mantle, on
    the side the wall faces, with the centre within skin of its axial extent)."""
    if wt == W_PLANE:
        d = (px - geo[0]) * geo[3] + (py - geo[1]) * geo[4] + (pz - geo[2]) * geo[5]
        return d < r + skin
    # cylinder
    rx = px - geo[0]
    ry = py - geo[1]
    rz = pz - geo[2]
    za = rx * geo[3] + ry * geo[4] + rz * geo[5]
    if za < geo[8] - skin or za > geo[9] + skin:
        return False
    rx -= za * geo[3]
    ry -= za * geo[4]
    rz -= za * geo[5]
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    if geo[7] > 0.0:
        return geo[6] - rho < r + skin
    return rho - geo[6] < r + skin


@njit(parallel=True, cache=True)
def wall_candidates(fill, spos, srad, cell, wall_type, wall_geo, analytic_walls, tcstart, tclist,
                    tri_v, tri_n, skin, wstart, wc_wall, wc_elem, counts, tri_wall, buf_w, buf_e):
    """fill=False: count candidates per sphere into `counts`; fill=True: write the lists.
    One-pass use as `scan_pairs`: fill=False with (S, W) scratch `buf_w`/`buf_e` also keeps
    the first W candidates of each sphere ((0, W) arrays: no scratch). A triangle whose plane
    (unit normal tri_n) is farther than r + skin from the centre is dropped before the
    point-triangle distance: the distance to the triangle is at least that to its plane (in
    the mill 57 % of the triangles binned to a sphere's cell go this way)."""
    S = spos.shape[0]
    use_buf = (not fill) and buf_w.shape[0] > 0
    W = buf_w.shape[1]
    for s in prange(S):
        c = cell[s]
        n = 0
        k = 0
        if fill:
            k = wstart[s]
        if c >= 0:
            px = spos[s, 0]
            py = spos[s, 1]
            pz = spos[s, 2]
            r = srad[s]
            for q in range(analytic_walls.shape[0]):
                w = analytic_walls[q]
                if near_analytic(px, py, pz, r, skin, wall_type[w], wall_geo[w]):
                    if fill:
                        wc_wall[k] = w
                        wc_elem[k] = 0
                        k += 1
                    elif use_buf and n < W:
                        buf_w[s, n] = w
                        buf_e[s, n] = 0
                    n += 1
            cut = r + skin
            for q in range(tcstart[c], tcstart[c + 1]):
                t = tclist[q]
                if abs(plane_distance(px, py, pz, tri_v, tri_n, t)) >= cut:
                    continue
                if _tri_dist2(px, py, pz, tri_v, t) < cut * cut:
                    if fill:
                        wc_wall[k] = tri_wall[t]
                        wc_elem[k] = t
                        k += 1
                    elif use_buf and n < W:
                        buf_w[s, n] = tri_wall[t]
                        buf_e[s, n] = t
                    n += 1
        if not fill:
            counts[s] = n


@njit(parallel=True, cache=True)
def transfer_walls(old_wstart, old_wall, old_elem, old_hist, old_side, old_touch, wstart, wc_wall,
                   wc_elem, whist, wside, wtouch, reset):
    S = wstart.shape[0] - 1
    for s in prange(S):
        for k in range(wstart[s], wstart[s + 1]):
            whist[k, 0] = 0.0
            whist[k, 1] = 0.0
            whist[k, 2] = 0.0
            wside[k] = 0
            wtouch[k] = 0
            if reset[s]:
                continue
            for q in range(old_wstart[s], old_wstart[s + 1]):
                if old_wall[q] == wc_wall[k] and old_elem[q] == wc_elem[k]:
                    whist[k, 0] = old_hist[q, 0]
                    whist[k, 1] = old_hist[q, 1]
                    whist[k, 2] = old_hist[q, 2]
                    wside[k] = old_side[q]
                    wtouch[k] = old_touch[q]
                    break


@njit(inline="always", cache=True)
def _place_triangle(t, tri_v0, tri_n0, R, c, off, tri_v, tri_n):
    for k in range(3):
        x = tri_v0[t, k, 0] - c[0]
        y = tri_v0[t, k, 1] - c[1]
        z = tri_v0[t, k, 2] - c[2]
        tri_v[t, k, 0] = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + c[0] + off[0]
        tri_v[t, k, 1] = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + c[1] + off[1]
        tri_v[t, k, 2] = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + c[2] + off[2]
    x = tri_n0[t, 0]
    y = tri_n0[t, 1]
    z = tri_n0[t, 2]
    tri_n[t, 0] = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z
    tri_n[t, 1] = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z
    tri_n[t, 2] = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z


# below this many triangles a mesh is placed by one thread: a parallel region costs more than
# the work (the mill's 748-triangle screw: 0.02 ms serial; its three rotor meshes took 0.17 ms
# per step on two threads in parallel regions against 0.11 on one)
SERIAL_TRIANGLES = 20000


@njit(cache=True)
def _move_serial(tri_v0, tri_n0, t0, t1, R, c, off, tri_v, tri_n):
    for t in range(t0, t1):
        _place_triangle(t, tri_v0, tri_n0, R, c, off, tri_v, tri_n)


@njit(parallel=True, cache=True)
def _move_parallel(tri_v0, tri_n0, t0, t1, R, c, off, tri_v, tri_n):
    for t in prange(t0, t1):
        _place_triangle(t, tri_v0, tri_n0, R, c, off, tri_v, tri_n)


def move_mesh(tri_v0, tri_n0, t0, t1, R, c, off, tri_v, tri_n):
    """tri_v = R (tri_v0 - c) + c + off and tri_n = R tri_n0 for triangles t0..t1 (the same
    numbers whether one thread or several place them)."""
    fn = _move_serial if t1 - t0 < SERIAL_TRIANGLES else _move_parallel
    fn(tri_v0, tri_n0, t0, t1, R, c, off, tri_v, tri_n)
