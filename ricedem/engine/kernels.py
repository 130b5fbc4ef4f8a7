"""Numba kernels of one time step. Flat arrays in, arrays written in place; no Python objects.

Compile-time flags (``numba.literally``), one cached specialisation per combination:
  tang  -- tangential Mindlin spring ("hertz_mindlin")
  cap   -- Coulomb cap on it ("coulomb_friction")
  roll  -- 0 none, 1 EDEM type A ("rolling_friction"), 2 LIGGGHTS cdt ("rolling_friction_cdt")
  wear  -- per-contact F_n, |v_t|, |v_n| bookkeeping and work sums ("wear")
  grav  -- gravity ("gravity")
  clumps -- multi-sphere bodies present (quaternion integration, sphere offsets)
A term whose flag is off is pruned at compile time, so it runs no code. (Whether mesh walls
exist is a run-time branch: it is geometry, not a force term.)

All prange loops are in gather form (iteration i writes only slot i), so results are bitwise
identical for any thread count.
"""
import hashlib
import math
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange


def _invalidate_stale_cache():
    """Numba's cache of this module does not notice edits of the inlined contact terms in
    ../contact/*.py; drop our cached kernels when those files (or this one) change."""
    here = Path(__file__).resolve()
    deps = [here] + sorted((here.parent.parent / "contact").glob("*.py"))
    h = hashlib.sha1(b"".join(p.read_bytes() for p in deps)).hexdigest()
    cache = here.parent / "__pycache__"
    stamp = cache / "kernels.deps"
    try:
        if stamp.exists() and stamp.read_text() == h:
            return
        cache.mkdir(exist_ok=True)
        for f in cache.glob("kernels.*.nb[ic]"):
            f.unlink()
        stamp.write_text(h)
    except OSError:
        pass


_invalidate_stale_cache()


def _prefer_openmp():
    """Numba picks its thread pool at the first parallel call: TBB first by default. On this
    project's 2-core machine one TBB parallel region cost 80-400 us to start on 2 threads,
    OpenMP's 2 us (docs/performance.md), and a mill step starts a dozen. So OpenMP comes
    first, then TBB, then Numba's own pool, unless the user chose (NUMBA_THREADING_LAYER or
    NUMBA_THREADING_LAYER_PRIORITY). Numba's OpenMP layer is not fork-safe: our process
    pools start their workers with 'spawn' (ricemill/jobs.py)."""
    import os
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    if numba.config.THREADING_LAYER == "default":
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


_prefer_openmp()

from ..contact.hertz import normal_force
from ..contact.params import E_STAR as _E, G_STAR as _G, GAM_N as _GN, GAM_T as _GT  # table columns
from ..contact.params import MU as _MU, MU_R as _MUR
from ..contact.rolling import rolling_torque
from ..contact.tangential import tangential_force

# Floating-point freedoms of the two force kernels: fused multiply-adds ('contract'),
# x / y as x * (1 / y) ('arcp') and ignoring the sign of zero ('nsz'). Each changes results
# by round-off only. NaN and infinity stay IEEE ('nnan'/'ninf' are not given), so the
# stability guard still sees a NaN.
_FM = {"contract", "arcp", "nsz"}

# wall types and geometry columns
W_PLANE, W_CYL, W_MESH = 0, 1, 2
# plane: px py pz nx ny nz ; cylinder: px py pz ax ay az R side(+1 inside,-1 outside) z0 z1


@njit(inline="always", cache=True)
def _contact(tang, cap, roll, delta, nx, ny, nz, vrx, vry, vrz, wrx, wry, wrz, h0, h1, h2,
             Estar, Gstar, gam_n, gam_t, mu, mur, Rstar, mstar, arm_i, arm_j, inv_ii, inv_ij,
             attract, dt):
    """Force on i, new history, |F_n|, |v_t|, v_n, rolling torque on i and the j/i torque ratio.

    The two square roots that the normal and tangential terms share are taken here, once:
    sq = sqrt(R* d) (both stiffnesses) and sm = sqrt(sq m*) (both dashpots)."""
    vn = vrx * nx + vry * ny + vrz * nz
    vtx = vrx - vn * nx
    vty = vry - vn * ny
    vtz = vrz - vn * nz
    sq = math.sqrt(Rstar * delta)
    sm = math.sqrt(sq * mstar)
    fn, fel = normal_force(delta, vn, Estar, sq, sm, gam_n, attract)
    fx = -fn * nx
    fy = -fn * ny
    fz = -fn * nz
    if tang:
        tx, ty, tz, h0, h1, h2 = tangential_force(h0, h1, h2, nx, ny, nz, vtx, vty, vtz, dt,
                                                  Gstar, sq, sm, gam_t, mu, fn, cap)
        fx += tx
        fy += ty
        fz += tz
    rx = 0.0
    ry = 0.0
    rz = 0.0
    ratio = 0.0
    if roll == 1:
        rx, ry, rz = rolling_torque(wrx, wry, wrz, nx, ny, nz, mur * abs(fn) * arm_i, dt,
                                    inv_ii, inv_ij)
        ratio = arm_j / arm_i
    elif roll == 2:
        rx, ry, rz = rolling_torque(wrx, wry, wrz, nx, ny, nz, mur * abs(fel) * Rstar, dt,
                                    inv_ii, inv_ij)
        ratio = 1.0
    vt = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
    return fx, fy, fz, h0, h1, h2, max(fn, 0.0), vt, vn, rx, ry, rz, ratio


# Per-sphere accumulator row, one 64-byte cache line (the array is 64-byte aligned). The pair
# kernel adds each pair's share for its second sphere j straight into j's row: newton's third
# law, one force evaluation per pair, and no per-pair output array to write and read back.
# Rows 0..S-1 belong to the spheres; rows S.. are "halo" rows (see `neighbors.scatter_plan`).
AC_F = 0            # 0-2: force
AC_T = 3            # 3-5: torque
AC_OVL = 6          # deepest overlap / radius of the pairs in the sphere's own row (each pair
                    # counts once, on its first sphere: the largest over all spheres is the
                    # deepest pair overlap, all the stability guard needs)
AC_WEAR = 7         # sum of F_n |v_t| over the sphere's pair contacts (wear bookkeeping only)
AC_WIDTH = 8


@njit(parallel=True, cache=True, fastmath=_FM)
def pair_forces(tang, cap, roll, wear, cbound, tgt, hbase, pstart, pj, hist, spos, srad, sbody,
                smat, svel, bomega, bmass, binvI, tab, attract, dt, acc, povl, pfn, pvt, pvn):
    """Pair contacts, in chunks of rows. Chunk c owns rows i in cbound[c]:cbound[c + 1] and the
    accumulator rows of those spheres, plus its own halo rows hbase[c]:hbase[c + 1] (after the
    S sphere rows). Pair k of row i adds its force on i to acc[i] and its share for j to
    acc[tgt[k]]: j's own row when j is in the chunk, else the chunk's halo row for j. So
    chunks never write the same row, and the chunking depends on the lists only, not on the
    thread count: the sums come out bitwise the same on any number of threads.
    `sphere_forces` then adds the halo rows to their spheres."""
    numba.literally(tang)
    numba.literally(cap)
    numba.literally(roll)
    numba.literally(wear)
    S = pstart.shape[0] - 1
    nch = cbound.shape[0] - 1
    for c in prange(nch):
        i0 = cbound[c]
        i1 = cbound[c + 1]
        for i in range(i0, i1):
            for m in range(AC_WIDTH):
                acc[i, m] = 0.0
        for h in range(S + hbase[c], S + hbase[c + 1]):
            for m in range(AC_WIDTH):
                acc[h, m] = 0.0
        for i in range(i0, i1):
            sfx = 0.0
            sfy = 0.0
            sfz = 0.0
            stx = 0.0
            sty = 0.0
            stz = 0.0
            sov = 0.0
            swp = 0.0
            xi = spos[i, 0]
            yi = spos[i, 1]
            zi = spos[i, 2]
            ri = srad[i]
            bi = sbody[i]
            for k in range(pstart[i], pstart[i + 1]):
                j = pj[k]
                dx = spos[j, 0] - xi
                dy = spos[j, 1] - yi
                dz = spos[j, 2] - zi
                d2 = dx * dx + dy * dy + dz * dz
                rj = srad[j]
                rs = ri + rj
                if d2 >= rs * rs or d2 == 0.0:
                    # not touching: reset the spring
                    hist[k, 0] = 0.0
                    hist[k, 1] = 0.0
                    hist[k, 2] = 0.0
                    povl[k] = 0.0
                    continue
                dist = math.sqrt(d2)
                delta = rs - dist
                nx = dx / dist
                ny = dy / dist
                nz = dz / dist
                ai = ri - 0.5 * delta
                aj = rj - 0.5 * delta
                bj = sbody[j]
                wix = bomega[bi, 0]
                wiy = bomega[bi, 1]
                wiz = bomega[bi, 2]
                wjx = bomega[bj, 0]
                wjy = bomega[bj, 1]
                wjz = bomega[bj, 2]
                # velocity of the contact point on i and on j (arm vectors +a_i n and -a_j n)
                vix = svel[i, 0] + ai * (wiy * nz - wiz * ny)
                viy = svel[i, 1] + ai * (wiz * nx - wix * nz)
                viz = svel[i, 2] + ai * (wix * ny - wiy * nx)
                vjx = svel[j, 0] - aj * (wjy * nz - wjz * ny)
                vjy = svel[j, 1] - aj * (wjz * nx - wjx * nz)
                vjz = svel[j, 2] - aj * (wjx * ny - wjy * nx)
                mi = bmass[bi]
                mj = bmass[bj]
                mstar = mi * mj / (mi + mj)
                Rstar = ri * rj / rs
                a = smat[i]
                b = smat[j]
                fx, fy, fz, h0, h1, h2, fnm, vtm, vn, rx, ry, rz, ratio = _contact(
                    tang, cap, roll, delta, nx, ny, nz, vix - vjx, viy - vjy, viz - vjz,
                    wix - wjx, wiy - wjy, wiz - wjz, hist[k, 0], hist[k, 1], hist[k, 2],
                    tab[a, b, _E], tab[a, b, _G], tab[a, b, _GN], tab[a, b, _GT], tab[a, b, _MU],
                    tab[a, b, _MUR], Rstar, mstar, ai, aj, binvI[bi], binvI[bj], attract, dt)
                hist[k, 0] = h0
                hist[k, 1] = h1
                hist[k, 2] = h2
                # torque on i: (a_i n) x F_i ; on j: (-a_j n) x (-F_i) = a_j n x F_i
                cx = ny * fz - nz * fy
                cy = nz * fx - nx * fz
                cz = nx * fy - ny * fx
                ov = delta / min(ri, rj)
                povl[k] = ov
                t = tgt[k]
                acc[t, AC_F] -= fx
                acc[t, AC_F + 1] -= fy
                acc[t, AC_F + 2] -= fz
                acc[t, AC_T] += aj * cx - ratio * rx
                acc[t, AC_T + 1] += aj * cy - ratio * ry
                acc[t, AC_T + 2] += aj * cz - ratio * rz
                sfx += fx
                sfy += fy
                sfz += fz
                stx += ai * cx + rx
                sty += ai * cy + ry
                stz += ai * cz + rz
                if ov > sov:
                    sov = ov
                if wear:
                    acc[t, AC_WEAR] += fnm * vtm
                    swp += fnm * vtm
                    pfn[k] = fnm
                    pvt[k] = vtm
                    pvn[k] = abs(vn)
            acc[i, AC_F] += sfx
            acc[i, AC_F + 1] += sfy
            acc[i, AC_F + 2] += sfz
            acc[i, AC_T] += stx
            acc[i, AC_T + 1] += sty
            acc[i, AC_T + 2] += stz
            acc[i, AC_OVL] = sov               # only row i's own pairs set it
            if wear:
                acc[i, AC_WEAR] += swp


@njit(inline="always", cache=True)
def closest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point on triangle ABC to P (Ericson, Real-Time Collision Detection 5.1.5).

    feature: 0 face, 1 edge AB, 2 edge BC, 3 edge CA, 4 vertex A, 5 vertex B, 6 vertex C.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 4
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 5
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 1
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 6
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 3
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 2
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0


@njit(inline="always", cache=True)
def _feature_in(t, feat, tri_vid, tq):
    """True if triangle tq contains the vertices of feature `feat` of triangle t."""
    a = tri_vid[t, 0]
    b = tri_vid[t, 1]
    c = tri_vid[t, 2]
    u = -1
    v = -1
    if feat == 1:
        u = a
        v = b
    elif feat == 2:
        u = b
        v = c
    elif feat == 3:
        u = c
        v = a
    elif feat == 4:
        u = a
    elif feat == 5:
        u = b
    elif feat == 6:
        u = c
    q0 = tri_vid[tq, 0]
    q1 = tri_vid[tq, 1]
    q2 = tri_vid[tq, 2]
    hu = (u == q0) or (u == q1) or (u == q2)
    if v < 0:
        return hu
    hv = (v == q0) or (v == q1) or (v == q2)
    return hu and hv


@njit(inline="always", cache=True)
def _share_vertex(t, q, tri_vid):
    """True if triangles t and q have a vertex in common (the mesh is welded on load)."""
    for a in range(3):
        v = tri_vid[t, a]
        if v == tri_vid[q, 0] or v == tri_vid[q, 1] or v == tri_vid[q, 2]:
            return True
    return False


@njit(parallel=True, cache=True, fastmath=_FM)
def sphere_forces(tang, cap, roll, wear, has_mesh, hstart, hlist, acc,
                  wstart, wc_wall, wc_elem, whist, wside,
                  wall_type, wall_mat, wall_geo, wall_vel, wall_om, wall_pt,
                  tri_v, tri_n, tri_vid, e_d, e_cp, e_feat, e_del,
                  spos, srad, sbody, smat, svel, bomega, bmass, binvI, tab, attract, dt,
                  sF, sT, sovl, wfn, wvt, wvn, wcp, wnrm, wfv, wact, wear_pp_s, wear_pw_s):
    """Each sphere's total force and torque into sF, sT: its pair sums (acc[s] from
    `pair_forces`), plus the halo rows that hold its share from other chunks
    (acc[S + hlist[q]] for q in hstart[s]:hstart[s + 1], in a fixed order), plus its wall
    contacts (planes, cylinders, meshes). sovl[s]: the deepest overlap / radius of the pairs in
    s's own row and of s's wall contacts; returns the largest, the deepest contact of all."""
    numba.literally(tang)
    numba.literally(cap)
    numba.literally(roll)
    numba.literally(wear)
    S = spos.shape[0]
    omax = 0.0
    for s in prange(S):
        fx = acc[s, AC_F]
        fy = acc[s, AC_F + 1]
        fz = acc[s, AC_F + 2]
        tx = acc[s, AC_T]
        ty = acc[s, AC_T + 1]
        tz = acc[s, AC_T + 2]
        ovl = acc[s, AC_OVL]
        wpp = acc[s, AC_WEAR] if wear else 0.0
        for q in range(hstart[s], hstart[s + 1]):
            h = S + hlist[q]
            fx += acc[h, AC_F]
            fy += acc[h, AC_F + 1]
            fz += acc[h, AC_F + 2]
            tx += acc[h, AC_T]
            ty += acc[h, AC_T + 1]
            tz += acc[h, AC_T + 2]
            if wear:
                wpp += acc[h, AC_WEAR]
        # ---------------------------------------------------------------- walls
        px = spos[s, 0]
        py = spos[s, 1]
        pz = spos[s, 2]
        r = srad[s]
        e0 = wstart[s]
        e1 = wstart[s + 1]
        if has_mesh:
            # pass 1: closest points on the candidate triangles
            for e in range(e0, e1):
                w = wc_wall[e]
                if wall_type[w] != W_MESH:
                    continue
                t = wc_elem[e]
                qx, qy, qz, feat = closest_on_triangle(
                    px, py, pz, tri_v[t, 0, 0], tri_v[t, 0, 1], tri_v[t, 0, 2],
                    tri_v[t, 1, 0], tri_v[t, 1, 1], tri_v[t, 1, 2],
                    tri_v[t, 2, 0], tri_v[t, 2, 1], tri_v[t, 2, 2])
                e_cp[e, 0] = qx
                e_cp[e, 1] = qy
                e_cp[e, 2] = qz
                e_feat[e] = feat
                ddx = px - qx
                ddy = py - qy
                ddz = pz - qz
                e_d[e] = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
            # pass 2: which mesh contacts are real (one per surface point: face, edge, vertex)
            started = False                    # a contact with no history yet
            ended = False                      # a contact with history that ends now
            for e in range(e0, e1):
                w = wc_wall[e]
                if wall_type[w] != W_MESH:
                    continue
                delta = -1.0
                nx = 0.0
                ny = 0.0
                nz = 0.0
                t = wc_elem[e]
                feat = e_feat[e]
                d = e_d[e]
                keep = d < r
                if keep and feat == 0:
                    # signed distance to the face plane; remember the side a contact starts on
                    sd = ((px - tri_v[t, 0, 0]) * tri_n[t, 0] + (py - tri_v[t, 0, 1]) * tri_n[t, 1]
                          + (pz - tri_v[t, 0, 2]) * tri_n[t, 2])
                    sgn = wside[e]
                    if sgn == 0:
                        sgn = 1 if sd >= 0.0 else -1
                    d = sd * sgn               # negative once the centre is past the face
                    nx = -sgn * tri_n[t, 0]
                    ny = -sgn * tri_n[t, 1]
                    nz = -sgn * tri_n[t, 2]
                    wside[e] = sgn
                elif keep:
                    # edge / vertex: drop it if a triangle sharing that feature is closer
                    # (then this point is not a local minimum of the distance) or equally close
                    # (the same contact seen twice) as a face contact or with a lower index. A
                    # face always wins a tie: a sphere within round-off of an edge sees the face
                    # of one triangle and the edge of the other at the same distance
                    for m in range(e0, e1):
                        if m == e or wall_type[wc_wall[m]] != W_MESH:
                            continue
                        dm = e_d[m]
                        if dm >= r:
                            continue
                        tm = wc_elem[m]
                        if not _feature_in(t, feat, tri_vid, tm):
                            continue
                        if dm < d - 1e-12 * r or (abs(dm - d) <= 1e-12 * r
                                                  and (e_feat[m] == 0 or tm < t)):
                            keep = False
                            break
                    if keep and d > 0.0:
                        nx = (e_cp[e, 0] - px) / d
                        ny = (e_cp[e, 1] - py) / d
                        nz = (e_cp[e, 2] - pz) / d
                    else:
                        keep = False
                if keep:
                    delta = r - d
                else:
                    wside[e] = 0
                if tang:
                    fresh = whist[e, 0] == 0.0 and whist[e, 1] == 0.0 and whist[e, 2] == 0.0
                    if keep and fresh:
                        started = True
                    elif not keep and not fresh:
                        ended = True
                e_del[e] = delta
                e_cp[e, 0] = nx
                e_cp[e, 1] = ny
                e_cp[e, 2] = nz
            if tang and started and ended:
                # pass 3: a contact that moved onto a neighbouring triangle of the same mesh
                # keeps its tangential spring. A new contact (zero history) takes the history of
                # a contact of this sphere that ended this step on a triangle sharing a vertex
                # with it (history is non-zero only while a contact lasts)
                for e in range(e0, e1):
                    w = wc_wall[e]
                    if wall_type[w] != W_MESH or e_del[e] <= 0.0:
                        continue
                    if whist[e, 0] != 0.0 or whist[e, 1] != 0.0 or whist[e, 2] != 0.0:
                        continue
                    for m in range(e0, e1):
                        if m == e or wc_wall[m] != w or e_del[m] > 0.0:
                            continue
                        if whist[m, 0] == 0.0 and whist[m, 1] == 0.0 and whist[m, 2] == 0.0:
                            continue
                        if not _share_vertex(wc_elem[e], wc_elem[m], tri_vid):
                            continue
                        whist[e, 0] = whist[m, 0]
                        whist[e, 1] = whist[m, 1]
                        whist[e, 2] = whist[m, 2]
                        whist[m, 0] = 0.0
                        whist[m, 1] = 0.0
                        whist[m, 2] = 0.0
                        break
        b = sbody[s]
        for e in range(e0, e1):
            w = wc_wall[e]
            wt = wall_type[w]
            delta = -1.0
            nx = 0.0
            ny = 0.0
            nz = 0.0
            if wt == W_PLANE:
                d = ((px - wall_geo[w, 0]) * wall_geo[w, 3] + (py - wall_geo[w, 1]) * wall_geo[w, 4]
                     + (pz - wall_geo[w, 2]) * wall_geo[w, 5])
                delta = r - d
                nx = -wall_geo[w, 3]
                ny = -wall_geo[w, 4]
                nz = -wall_geo[w, 5]
            elif wt == W_CYL:
                rx = px - wall_geo[w, 0]
                ry = py - wall_geo[w, 1]
                rz = pz - wall_geo[w, 2]
                ax = wall_geo[w, 3]
                ay = wall_geo[w, 4]
                az = wall_geo[w, 5]
                za = rx * ax + ry * ay + rz * az
                if za >= wall_geo[w, 8] and za <= wall_geo[w, 9]:
                    rx -= za * ax
                    ry -= za * ay
                    rz -= za * az
                    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
                    if rho > 0.0:
                        side = wall_geo[w, 7]
                        R = wall_geo[w, 6]
                        if side > 0.0:
                            delta = r - (R - rho)
                            nx = rx / rho
                            ny = ry / rho
                            nz = rz / rho
                        else:
                            delta = r - (rho - R)
                            nx = -rx / rho
                            ny = -ry / rho
                            nz = -rz / rho
            elif has_mesh:
                delta = e_del[e]                   # from pass 2; e_cp holds the normal now
                nx = e_cp[e, 0]
                ny = e_cp[e, 1]
                nz = e_cp[e, 2]
            if delta <= 0.0:
                whist[e, 0] = 0.0
                whist[e, 1] = 0.0
                whist[e, 2] = 0.0
                wact[e] = 0
                continue
            arm = r - 0.5 * delta
            cx = px + arm * nx
            cy = py + arm * ny
            cz = pz + arm * nz
            wix = bomega[b, 0]
            wiy = bomega[b, 1]
            wiz = bomega[b, 2]
            # surface velocity of the wall at the contact point
            qx = cx - wall_pt[w, 0]
            qy = cy - wall_pt[w, 1]
            qz = cz - wall_pt[w, 2]
            wvx = wall_vel[w, 0] + wall_om[w, 1] * qz - wall_om[w, 2] * qy
            wvy = wall_vel[w, 1] + wall_om[w, 2] * qx - wall_om[w, 0] * qz
            wvz = wall_vel[w, 2] + wall_om[w, 0] * qy - wall_om[w, 1] * qx
            vrx = svel[s, 0] + arm * (wiy * nz - wiz * ny) - wvx
            vry = svel[s, 1] + arm * (wiz * nx - wix * nz) - wvy
            vrz = svel[s, 2] + arm * (wix * ny - wiy * nx) - wvz
            a = smat[s]
            c = wall_mat[w]
            cfx, cfy, cfz, h0, h1, h2, fnm, vtm, vn, rx, ry, rz, ratio = _contact(
                tang, cap, roll, delta, nx, ny, nz, vrx, vry, vrz,
                wix - wall_om[w, 0], wiy - wall_om[w, 1], wiz - wall_om[w, 2],
                whist[e, 0], whist[e, 1], whist[e, 2],
                tab[a, c, _E], tab[a, c, _G], tab[a, c, _GN], tab[a, c, _GT], tab[a, c, _MU],
                tab[a, c, _MUR],
                r, bmass[b], arm, arm, binvI[b], 0.0, attract, dt)
            whist[e, 0] = h0
            whist[e, 1] = h1
            whist[e, 2] = h2
            wact[e] = 1
            fx += cfx
            fy += cfy
            fz += cfz
            tx += arm * (ny * cfz - nz * cfy) + rx
            ty += arm * (nz * cfx - nx * cfz) + ry
            tz += arm * (nx * cfy - ny * cfx) + rz
            o = delta / r
            if o > ovl:
                ovl = o
            if wear:
                wfn[e] = fnm
                wvt[e] = vtm
                wvn[e] = abs(vn)
                wcp[e, 0] = cx
                wcp[e, 1] = cy
                wcp[e, 2] = cz
                wnrm[e, 0] = nx
                wnrm[e, 1] = ny
                wnrm[e, 2] = nz
                wfv[e, 0] = cfx                    # the force on the sphere (the wall gets -wfv)
                wfv[e, 1] = cfy
                wfv[e, 2] = cfz
                wear_pw_s[s, w] += fnm * vtm * dt
        sF[s, 0] = fx
        sF[s, 1] = fy
        sF[s, 2] = fz
        sT[s, 0] = tx
        sT[s, 1] = ty
        sT[s, 2] = tz
        sovl[s] = ovl
        omax = max(omax, ovl)
        if wear:
            wear_pp_s[s] += wpp * dt
    return omax


@njit(inline="always", cache=True)
def _rotmat(q0, q1, q2, q3):
    return (1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
            2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1),
            2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2))


@njit(inline="always", cache=True)
def _omega_world(q0, q1, q2, q3, Lx, Ly, Lz, i0, i1, i2):
    """omega = R diag(1/I) R^T L (principal moments I in the body frame)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotmat(q0, q1, q2, q3)
    bx = (r00 * Lx + r10 * Ly + r20 * Lz) / i0
    by = (r01 * Lx + r11 * Ly + r21 * Lz) / i1
    bz = (r02 * Lx + r12 * Ly + r22 * Lz) / i2
    return (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
            r20 * bx + r21 * by + r22 * bz)


@njit(inline="always", cache=True)
def _qrot(q0, q1, q2, q3, wx, wy, wz, h):
    """exp(omega h) (x) q : rotate q by the world angular velocity omega over time h."""
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if w * h < 1e-300:
        return q0, q1, q2, q3
    a = 0.5 * w * h
    c = math.cos(a)
    s = math.sin(a) / w
    p0 = c
    p1 = s * wx
    p2 = s * wy
    p3 = s * wz
    n0 = p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3
    n1 = p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2
    n2 = p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1
    n3 = p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0
    nn = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    return n0 * nn, n1 * nn, n2 * nn, n3 * nn


@njit(parallel=True, cache=True)
def first_half(clumps, grav, active, bpos, bvel, bL, bomega, bquat, bF, bT, bmass, binert,
               bs_start, soff, spos, svel, sref, disp2, g, dt):
    """Half kick, drift, rotate, place the spheres (velocity Verlet, first half). Returns the
    largest squared sphere displacement since the last list build (max of disp2)."""
    numba.literally(clumps)
    numba.literally(grav)
    B = bpos.shape[0]
    hdt = 0.5 * dt
    dmax2 = 0.0
    for b in prange(B):
        if not active[b]:
            continue
        im = 1.0 / bmass[b]
        vx = bvel[b, 0] + hdt * bF[b, 0] * im
        vy = bvel[b, 1] + hdt * bF[b, 1] * im
        vz = bvel[b, 2] + hdt * bF[b, 2] * im
        if grav:
            vx += hdt * g[0]
            vy += hdt * g[1]
            vz += hdt * g[2]
        bvel[b, 0] = vx
        bvel[b, 1] = vy
        bvel[b, 2] = vz
        x = bpos[b, 0] + dt * vx
        y = bpos[b, 1] + dt * vy
        z = bpos[b, 2] + dt * vz
        bpos[b, 0] = x
        bpos[b, 1] = y
        bpos[b, 2] = z
        Lx = bL[b, 0] + hdt * bT[b, 0]
        Ly = bL[b, 1] + hdt * bT[b, 1]
        Lz = bL[b, 2] + hdt * bT[b, 2]
        bL[b, 0] = Lx
        bL[b, 1] = Ly
        bL[b, 2] = Lz
        if clumps:
            i0 = binert[b, 0]
            i1 = binert[b, 1]
            i2 = binert[b, 2]
            q0 = bquat[b, 0]
            q1 = bquat[b, 1]
            q2 = bquat[b, 2]
            q3 = bquat[b, 3]
            # implicit-midpoint-like update: omega at the half rotation, then the full rotation
            wx, wy, wz = _omega_world(q0, q1, q2, q3, Lx, Ly, Lz, i0, i1, i2)
            h0, h1, h2, h3 = _qrot(q0, q1, q2, q3, wx, wy, wz, hdt)
            wx, wy, wz = _omega_world(h0, h1, h2, h3, Lx, Ly, Lz, i0, i1, i2)
            q0, q1, q2, q3 = _qrot(q0, q1, q2, q3, wx, wy, wz, dt)
            bquat[b, 0] = q0
            bquat[b, 1] = q1
            bquat[b, 2] = q2
            bquat[b, 3] = q3
            wx, wy, wz = _omega_world(q0, q1, q2, q3, Lx, Ly, Lz, i0, i1, i2)
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotmat(q0, q1, q2, q3)
        else:
            ii = 1.0 / binert[b, 0]
            wx = Lx * ii
            wy = Ly * ii
            wz = Lz * ii
            r00 = 1.0
            r01 = 0.0
            r02 = 0.0
            r10 = 0.0
            r11 = 1.0
            r12 = 0.0
            r20 = 0.0
            r21 = 0.0
            r22 = 1.0
        bomega[b, 0] = wx
        bomega[b, 1] = wy
        bomega[b, 2] = wz
        for s in range(bs_start[b], bs_start[b + 1]):
            if clumps:
                ox = soff[s, 0]
                oy = soff[s, 1]
                oz = soff[s, 2]
                rx = r00 * ox + r01 * oy + r02 * oz
                ry = r10 * ox + r11 * oy + r12 * oz
                rz = r20 * ox + r21 * oy + r22 * oz
            else:
                rx = 0.0
                ry = 0.0
                rz = 0.0
            sx = x + rx
            sy = y + ry
            sz = z + rz
            spos[s, 0] = sx
            spos[s, 1] = sy
            spos[s, 2] = sz
            svel[s, 0] = vx + wy * rz - wz * ry
            svel[s, 1] = vy + wz * rx - wx * rz
            svel[s, 2] = vz + wx * ry - wy * rx
            ddx = sx - sref[s, 0]
            ddy = sy - sref[s, 1]
            ddz = sz - sref[s, 2]
            d2 = ddx * ddx + ddy * ddy + ddz * ddz
            disp2[s] = d2
            dmax2 = max(dmax2, d2)
    return dmax2


@njit(parallel=True, cache=True)
def second_half(clumps, grav, active, bpos, bvel, bL, bomega, bquat, bF, bT, bmass, binert,
                bs_start, spos, sF, sT, g, dt, lo, hi, flag):
    """Sum sphere forces per body, second half kick; flag 1 = NaN, 2 = outside the domain.
    Returns the largest flag."""
    numba.literally(clumps)
    numba.literally(grav)
    B = bpos.shape[0]
    hdt = 0.5 * dt
    fmax = 0
    for b in prange(B):
        flag[b] = 0
        if not active[b]:
            continue
        x = bpos[b, 0]
        y = bpos[b, 1]
        z = bpos[b, 2]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for s in range(bs_start[b], bs_start[b + 1]):
            fx += sF[s, 0]
            fy += sF[s, 1]
            fz += sF[s, 2]
            tx += sT[s, 0]
            ty += sT[s, 1]
            tz += sT[s, 2]
            if clumps:
                rx = spos[s, 0] - x
                ry = spos[s, 1] - y
                rz = spos[s, 2] - z
                tx += ry * sF[s, 2] - rz * sF[s, 1]
                ty += rz * sF[s, 0] - rx * sF[s, 2]
                tz += rx * sF[s, 1] - ry * sF[s, 0]
        bF[b, 0] = fx
        bF[b, 1] = fy
        bF[b, 2] = fz
        bT[b, 0] = tx
        bT[b, 1] = ty
        bT[b, 2] = tz
        im = 1.0 / bmass[b]
        vx = bvel[b, 0] + hdt * fx * im
        vy = bvel[b, 1] + hdt * fy * im
        vz = bvel[b, 2] + hdt * fz * im
        if grav:
            vx += hdt * g[0]
            vy += hdt * g[1]
            vz += hdt * g[2]
        bvel[b, 0] = vx
        bvel[b, 1] = vy
        bvel[b, 2] = vz
        Lx = bL[b, 0] + hdt * tx
        Ly = bL[b, 1] + hdt * ty
        Lz = bL[b, 2] + hdt * tz
        bL[b, 0] = Lx
        bL[b, 1] = Ly
        bL[b, 2] = Lz
        if clumps:
            wx, wy, wz = _omega_world(bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3],
                                      Lx, Ly, Lz, binert[b, 0], binert[b, 1], binert[b, 2])
        else:
            ii = 1.0 / binert[b, 0]
            wx = Lx * ii
            wy = Ly * ii
            wz = Lz * ii
        bomega[b, 0] = wx
        bomega[b, 1] = wy
        bomega[b, 2] = wz
        sm = x + y + z + vx + vy + vz + wx + wy + wz
        fb = 0
        if not math.isfinite(sm):
            fb = 1
        elif x < lo[0] or y < lo[1] or z < lo[2] or x > hi[0] or y > hi[1] or z > hi[2]:
            fb = 2
        flag[b] = fb
        fmax = max(fmax, fb)
    return fmax


# ---------------------------------------------------------------------------------------------
# Calling a literal-specialised kernel through its dispatcher costs ~10-500 ms per call (numba
# re-resolves the literal types every time). `call` dispatches once per flag combination (which
# compiles, or loads the on-disk cache) and from then on calls the compiled entry point directly.
_ENTRY = {}


def call(kernel, nflags, *args):
    key = (kernel.py_func.__name__,) + tuple(args[:nflags])
    ep = _ENTRY.get(key)
    if ep is not None:
        return ep(*args)
    out = kernel(*args)
    for sig, cres in kernel.overloads.items():
        ok = True
        for i in range(nflags):
            lv = getattr(sig[i], "literal_value", None)
            if lv is None or lv != args[i] or type(lv) is not type(args[i]):
                ok = False
                break
        if ok:
            _ENTRY[key] = cres.entry_point
            break
    return out
