"""The pair kernel: forces between spheres of different bodies, one evaluation per pair."""
import math

import numba
from numba import njit, prange

from ...contact.params import E_STAR as _E, G_STAR as _G, GAM_N as _GN, GAM_T as _GT  # table columns
from ...contact.params import MU as _MU, MU_R as _MUR
from .common import AC_F, AC_OVL, AC_T, AC_WEAR, AC_WIDTH, FASTMATH, contact_force


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def pair_forces(tang, cap, roll, wear, share, cbound, tgt, hbase, pstart, pj, hist, spos, srad, sbody,
                smat, svel, bomega, bmass, binvI, tab, attract, dt, acc, povl, pfn, pvt, pvn, pnew,
                ptouch, pshare):
    """Pair contacts, in chunks of rows. Chunk c owns rows i in cbound[c]:cbound[c + 1] and the
    accumulator rows of those spheres, plus its own halo rows hbase[c]:hbase[c + 1] (after the
    S sphere rows). Pair k of row i adds its force on i to acc[i] and its share for j to
    acc[tgt[k]]: j's own row when j is in the chunk, else the chunk's halo row for j. So
    chunks never write the same row, and the chunking depends on the lists only, not on the
    thread count: the sums come out bitwise the same on any number of threads.
    `sphere_forces` then adds the halo rows to their spheres. With `wear`, pfn/pvt/pvn get each
    contact's |F_n|, |v_t| and |v_n|, and pnew 1 on a contact's first step (ptouch, carried
    across list rebuilds, says whether the pair touched at the last step), so |v_n| there is the
    impact speed. With `share` (effect "shared_damping"), pair k's dashpots see the reduced mass
    times pshare[k] (`share_factors`: 1 / the contacts of its body pair) and the touch flags
    are kept as under `wear`."""
    numba.literally(tang)
    numba.literally(cap)
    numba.literally(roll)
    numba.literally(wear)
    numba.literally(share)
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
                    if wear or share:
                        ptouch[k] = 0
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
                if share:
                    mstar *= pshare[k]
                Rstar = ri * rj / rs
                a = smat[i]
                b = smat[j]
                fx, fy, fz, h0, h1, h2, fnm, vtm, vn, rx, ry, rz, ratio = contact_force(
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
                    pnew[k] = 1 - ptouch[k]
                if wear or share:
                    ptouch[k] = 1
            acc[i, AC_F] += sfx
            acc[i, AC_F + 1] += sfy
            acc[i, AC_F + 2] += sfz
            acc[i, AC_T] += stx
            acc[i, AC_T + 1] += sty
            acc[i, AC_T + 2] += stz
            acc[i, AC_OVL] = sov               # only row i's own pairs set it
            if wear:
                acc[i, AC_WEAR] += swp

