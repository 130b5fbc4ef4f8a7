"""Velocity Verlet halves for bodies: translation, and rotation of clumps by quaternions."""
import math

import numba
import numpy as np
from numba import njit, prange


@njit(inline="always", cache=True)
def _rotmat(q0, q1, q2, q3):
    return (1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
            2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1),
            2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2))


@njit(inline="always", cache=True)
def _omega_of(r00, r01, r02, r10, r11, r12, r20, r21, r22, Lx, Ly, Lz, u0, u1, u2):
    """omega = R diag(u) R^T L for the rotation matrix R and the inverse principal moments
    u = 1 / I (body frame)."""
    bx = (r00 * Lx + r10 * Ly + r20 * Lz) * u0
    by = (r01 * Lx + r11 * Ly + r21 * Lz) * u1
    bz = (r02 * Lx + r12 * Ly + r22 * Lz) * u2
    return (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
            r20 * bx + r21 * by + r22 * bz)


@njit(inline="always", cache=True)
def _omega_world(q0, q1, q2, q3, Lx, Ly, Lz, u0, u1, u2):
    """omega = R diag(u) R^T L (u = 1 / I, the inverse principal moments in the body frame)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotmat(q0, q1, q2, q3)
    return _omega_of(r00, r01, r02, r10, r11, r12, r20, r21, r22, Lx, Ly, Lz, u0, u1, u2)


@njit(inline="always", cache=True)
def _qrot(q0, q1, q2, q3, wx, wy, wz, h):
    """exp(omega h) (x) q : rotate q by the world angular velocity omega over time h. For a
    half angle a = |omega| h / 2 below 0.02 (a grain at 1300 rad/s and dt = 3e-5 s), cos a and
    sin(a) / |omega| come from their series to a^8, whose remainder (a^10 / 10!) is below 1e-23
    of the result, instead of from cos and sin: the same numbers to the last bit or one ulp, and
    no square root or library call."""
    w2 = wx * wx + wy * wy + wz * wz
    a2 = 0.25 * w2 * h * h
    if a2 < 4e-4:
        c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (1.0 / 40320.0))))
        s = 0.5 * h * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (1.0 / 362880.0)))))
    else:
        w = math.sqrt(w2)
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
    # each body's largest displacement, the largest of all after the loop: as a reduction
    # variable of the loop, Numba's parfor analysis deep-copies the function's whole scope for
    # every statement that feeds it (first_half compiled in 9.7 s, in 3.6 s this way)
    bmx = np.zeros(B)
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
            u0 = 1.0 / binert[b, 0]             # three divisions per body, not nine
            u1 = 1.0 / binert[b, 1]
            u2 = 1.0 / binert[b, 2]
            q0 = bquat[b, 0]
            q1 = bquat[b, 1]
            q2 = bquat[b, 2]
            q3 = bquat[b, 3]
            # implicit-midpoint-like update: omega at the half rotation, then the full rotation
            # (a loop of two, not two copies: half the code for Numba to compile, the same
            # operations)
            h0, h1, h2, h3 = q0, q1, q2, q3
            for it in range(2):
                wx, wy, wz = _omega_world(h0, h1, h2, h3, Lx, Ly, Lz, u0, u1, u2)
                h0, h1, h2, h3 = _qrot(q0, q1, q2, q3, wx, wy, wz, hdt if it == 0 else dt)
            q0, q1, q2, q3 = h0, h1, h2, h3
            bquat[b, 0] = q0
            bquat[b, 1] = q1
            bquat[b, 2] = q2
            bquat[b, 3] = q3
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotmat(q0, q1, q2, q3)
            wx, wy, wz = _omega_of(r00, r01, r02, r10, r11, r12, r20, r21, r22, Lx, Ly, Lz, u0, u1, u2)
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
        bmax = 0.0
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
            bmax = max(bmax, d2)
        bmx[b] = bmax
    dmax2 = 0.0
    for b in range(B):
        dmax2 = max(dmax2, bmx[b])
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
            wx, wy, wz = _omega_world(bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3], Lx, Ly, Lz,
                                      1.0 / binert[b, 0], 1.0 / binert[b, 1], 1.0 / binert[b, 2])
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
