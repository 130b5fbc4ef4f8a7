"""Shared by the force kernels: fast-math flags, wall types, the accumulator layout and the
contact of two surfaces (`contact_force`, inlined into both force kernels)."""
import math

from numba import njit

from ...contact.hertz import normal_force
from ...contact.rolling import rolling_torque
from ...contact.tangential import tangential_force

# Floating-point freedoms of the two force kernels: fused multiply-adds ('contract'),
# x / y as x * (1 / y) ('arcp') and ignoring the sign of zero ('nsz'). Each changes results
# by round-off only. NaN and infinity stay IEEE ('nnan'/'ninf' are not given), so the
# stability guard still sees a NaN.
FASTMATH = {"contract", "arcp", "nsz"}

# wall types and geometry columns
W_PLANE, W_CYL, W_MESH = 0, 1, 2
# plane: px py pz nx ny nz ; cylinder: px py pz ax ay az R side(+1 inside,-1 outside) z0 z1


AC_F = 0            # 0-2: force
AC_T = 3            # 3-5: torque
AC_OVL = 6          # deepest overlap / radius of the pairs in the sphere's own row (each pair
                    # counts once, on its first sphere: the largest over all spheres is the
                    # deepest pair overlap, all the stability guard needs)
AC_WEAR = 7         # sum of F_n |v_t| over the sphere's pair contacts (wear bookkeeping only)
AC_WIDTH = 8


@njit(inline="always", cache=True)
def contact_force(tang, cap, roll, delta, nx, ny, nz, vrx, vry, vrz, wrx, wry, wrz, h0, h1, h2,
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
