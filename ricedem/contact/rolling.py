"""Rolling resistance terms (torque on body i; body j gets the opposite sign).

w = (omega_i - omega_j) with its component along the contact normal removed (rolling only;
twisting is not resisted), w_hat = w/|w|.

* EDEM type A, constant directional torque: T_i = -mu_r |F_n| a_i w_hat, a_i = the distance
  from i's sphere centre to the contact point (R_i - d/2). `rolling_friction` in `effects`.
* LIGGGHTS `cdt`: T_i = -mu_r (k_n d) R* w_hat, k_n d the elastic normal force.
  `rolling_friction_cdt` in `effects`.

Both are limited so that one step of the torque cannot reverse the relative rolling spin:
|T| <= |w| / (dt (1/I_i + 1/I_j)). Without that limit a constant torque makes a body at rest
flip its spin every step (jitter); with it the body comes to rest exactly.
"""
import math

from numba import njit


@njit(inline="always", cache=True)
def rolling_torque(wx, wy, wz, nx, ny, nz, mag, dt, inv_ii, inv_ij):
    """Torque on i opposing the relative rolling spin w (normal part removed), magnitude `mag`."""
    wn = wx * nx + wy * ny + wz * nz
    wx -= wn * nx
    wy -= wn * ny
    wz -= wn * nz
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if w <= 0.0 or mag <= 0.0:
        return 0.0, 0.0, 0.0
    # limited when mag > lim = w / (dt (1/I_i + 1/I_j)); then T = -lim w_hat = -w / (dt (...)),
    # else T = -mag w_hat: one division either way
    c = dt * (inv_ii + inv_ij)
    if mag * c > w:
        s = -1.0 / c
    else:
        s = -mag / w
    return s * wx, s * wy, s * wz
