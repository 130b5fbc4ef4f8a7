"""Tangential term: Mindlin no-slip spring with history, EDEM/LIGGGHTS style.

History xi (tangential displacement) is rotated into the current tangent plane each step
(projected and rescaled to its previous length), incremented by v_t dt, and
F_t = -S_t xi - gamma_t v_t,  S_t = 8 G* sqrt(R* d),  gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*).
Coulomb (`cap` true): if the total |F_t| > mu |F_n| it is scaled to mu |F_n| and the history is
truncated so that the spring alone holds that force (no damping while sliding). This caps the
total tangential force as EDEM and the seed's Eq. (2) do; LIGGGHTS caps only the spring part,
which lets the dashpot push |F_t| above mu |F_n| at the onset of a fast sliding contact.
Returns the tangential force on body i (the one whose velocity is v_t relative to j) and the
new history; v_t is the velocity of i relative to j at the contact point.

As in hertz.py the kernel passes sq = sqrt(R* d) and sm = sqrt(sq m*), so S_t = 8 G* sq and
gamma_t = gam_t sm with gam_t = -2 sqrt(5/6) beta sqrt(8 G*) from the pair table (params.GAM_T).
"""
import math

from numba import njit


@njit(inline="always", cache=True)
def tangential_force(h0, h1, h2, nx, ny, nz, vtx, vty, vtz, dt, Gstar, sq, sm, gam_t, mu, fn,
                     cap):
    # rotate the stored displacement into the current tangent plane, keep its length
    hn = h0 * nx + h1 * ny + h2 * nz
    old2 = h0 * h0 + h1 * h1 + h2 * h2
    h0 -= hn * nx
    h1 -= hn * ny
    h2 -= hn * nz
    new2 = h0 * h0 + h1 * h1 + h2 * h2
    if new2 > 0.0 and old2 > 0.0:
        s = math.sqrt(old2 / new2)
        h0 *= s
        h1 *= s
        h2 *= s
    h0 += vtx * dt
    h1 += vty * dt
    h2 += vtz * dt
    kt = 8.0 * Gstar * sq
    gt = gam_t * sm
    fx = -kt * h0 - gt * vtx
    fy = -kt * h1 - gt * vty
    fz = -kt * h2 - gt * vtz
    if cap:
        fc = mu * abs(fn)
        f2 = fx * fx + fy * fy + fz * fz
        if f2 > fc * fc:
            # sliding: total force = mu |F_n| along the trial force; the spring holds all of it
            s = fc / math.sqrt(f2)
            fx *= s
            fy *= s
            fz *= s
            h0 = -fx / kt
            h1 = -fy / kt
            h2 = -fz / kt
    return fx, fy, fz, h0, h1, h2
