"""The sphere kernel: wall contacts (planes, cylinders, triangles) and the sum of each sphere's
pair shares into its force, torque and wear."""
import math

import numba
from numba import njit, prange

from ...contact.params import E_STAR as _E, G_STAR as _G, GAM_N as _GN, GAM_T as _GT  # table columns
from ...contact.params import MU as _MU, MU_R as _MUR
from .common import AC_F, AC_OVL, AC_T, AC_WEAR, FASTMATH, W_CYL, W_MESH, W_PLANE, contact_force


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
def plane_distance(px, py, pz, tri_v, tri_n, t):
    """Signed distance of P from the plane of triangle t (unit normal tri_n[t]; 0 for a
    degenerate triangle, whose normal is zero). |it| is at most the distance to the triangle."""
    return ((px - tri_v[t, 0, 0]) * tri_n[t, 0] + (py - tri_v[t, 0, 1]) * tri_n[t, 1]
            + (pz - tri_v[t, 0, 2]) * tri_n[t, 2])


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


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def sphere_forces(tang, cap, roll, wear, share, has_mesh, hstart, hlist, acc,
                  wstart, wc_wall, wc_elem, whist, wside,
                  wall_type, wall_mat, wall_geo, wall_vel, wall_om, wall_pt,
                  tri_v, tri_n, tri_vid, e_d, e_cp, e_feat, e_del,
                  spos, srad, sbody, smat, svel, bomega, bmass, binvI, tab, attract, dt,
                  sF, sT, sovl, wfn, wvt, wvn, wcp, wnrm, wfv, wact, wnew, wtouch, wear_pp_s,
                  wear_pw_s, wshare):
    """Each sphere's total force and torque into sF, sT: its pair sums (acc[s] from
    `pair_forces`), plus the halo rows that hold its share from other chunks
    (acc[S + hlist[q]] for q in hstart[s]:hstart[s + 1], in a fixed order), plus its wall
    contacts (planes, cylinders, meshes). sovl[s]: the deepest overlap / radius of the pairs in
    s's own row and of s's wall contacts; returns the largest, the deepest contact of all.
    With `wear`, wnew[e] is 1 on a wall contact's first step (as pnew in `pair_forces`; a
    contact that slides onto a neighbouring triangle keeps its flag with its spring, so without
    "hertz_mindlin", which has no spring to hand over, each such crossing counts as new).
    With `share`, wall contact e's dashpots see the body mass times wshare[e] (`share_factors`)."""
    numba.literally(tang)
    numba.literally(cap)
    numba.literally(roll)
    numba.literally(wear)
    numba.literally(share)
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
            # pass 1: closest points on the candidate triangles. A triangle whose plane is at
            # least r away cannot touch: e_d gets that plane distance (>= r, all that passes 2
            # and 3 ask of a contact that is not one), and its closest point is not needed
            for e in range(e0, e1):
                w = wc_wall[e]
                if wall_type[w] != W_MESH:
                    continue
                t = wc_elem[e]
                dn = abs(plane_distance(px, py, pz, tri_v, tri_n, t))
                if dn >= r:
                    e_d[e] = dn
                    continue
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
                    sd = plane_distance(px, py, pz, tri_v, tri_n, t)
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
                        if wear or share:
                            wtouch[e] = wtouch[m]
                            wtouch[m] = 0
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
                if wear or share:
                    wtouch[e] = 0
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
            mw = bmass[b]
            if share:
                mw *= wshare[e]
            cfx, cfy, cfz, h0, h1, h2, fnm, vtm, vn, rx, ry, rz, ratio = contact_force(
                tang, cap, roll, delta, nx, ny, nz, vrx, vry, vrz,
                wix - wall_om[w, 0], wiy - wall_om[w, 1], wiz - wall_om[w, 2],
                whist[e, 0], whist[e, 1], whist[e, 2],
                tab[a, c, _E], tab[a, c, _G], tab[a, c, _GN], tab[a, c, _GT], tab[a, c, _MU],
                tab[a, c, _MUR],
                r, mw, arm, arm, binvI[b], 0.0, attract, dt)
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
                wnew[e] = 1 - wtouch[e]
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
            if wear or share:
                wtouch[e] = 1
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


