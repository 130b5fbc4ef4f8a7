"""Material pairs -> per-pair coefficient tables read by the kernels."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

# columns of the pair table. GAM_N and GAM_T are the dashpot prefactors with the modulus
# factored out of the square root: -2 sqrt(5/6) beta sqrt(2 E*) and -2 sqrt(5/6) beta sqrt(8 G*),
# so that gamma_n = GAM_N sqrt(sqrt(R* d) m*) and gamma_t = GAM_T sqrt(sqrt(R* d) m*) share one
# square root per contact (contact/hertz.py, contact/tangential.py).
E_STAR, G_STAR, BETA, MU, MU_R, REST, GAM_N, GAM_T = range(8)
NCOL = 8
SQRT_5_6 = math.sqrt(5.0 / 6.0)


def beta_from_e(e: float) -> float:
    """EDEM/LIGGGHTS damping ratio: beta = ln e / sqrt(ln^2 e + pi^2) (0 for e = 1)."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi * math.pi)


def _cor_clipped(beta: float) -> float:
    """Restitution of the Hertz + dashpot contact with F_n clipped at 0 (dimensionless ODE)."""
    from scipy.integrate import solve_ivp
    c = 2.0 * math.sqrt(5.0 / 6.0) * beta

    def f(t, y):
        d, v = y
        if d <= 0:
            return [v, 0.0]
        F = 4.0 / 3.0 * d ** 1.5 - c * math.sqrt(2.0 * math.sqrt(d)) * v
        return [v, -max(F, 0.0)]

    def ev(t, y):
        return y[0]
    ev.terminal, ev.direction = True, -1

    def stop(t, y):          # sticking: the clipped contact can come to rest (very low e)
        return y[1] + 1e-9 if y[0] > 0 else 1.0
    s = solve_ivp(f, [0, 200], [1e-14, 1.0], events=ev, rtol=1e-10, atol=1e-13, max_step=0.02)
    if len(s.t_events[0]) == 0:
        return 0.0
    return -float(s.y_events[0][0][1])


@lru_cache(maxsize=256)
def beta_no_attraction(e: float) -> float:
    """beta that returns restitution e when the normal force is clipped at zero (no attraction).

    The dimensionless contact (m* = 1, E* sqrt(R*) = 1, v_in = 1) has a restitution that depends
    on beta only, so one root solve per e is valid for every material and speed.
    """
    if e >= 1.0:
        return 0.0
    from scipy.optimize import brentq
    lo, hi = -0.9999, 0.0
    if _cor_clipped(lo) > e:
        raise ValueError(f"restitution {e} is below what a clipped Hertz dashpot can give")
    return brentq(lambda b: _cor_clipped(b) - e, lo, hi, xtol=1e-10)


def effective_E(E1, nu1, E2, nu2):
    return 1.0 / ((1 - nu1 ** 2) / E1 + (1 - nu2 ** 2) / E2)


def effective_G(G1, nu1, G2, nu2):
    return 1.0 / ((2 - nu1) / G1 + (2 - nu2) / G2)


def pair_table(materials, interactions, attract=True):
    """materials: list of dicts with E, G, nu; interactions: {(a, b): dict(e, mu, mu_r)} by index.

    Returns (M, M, NCOL) float64; pairs without an interaction hold NaN.
    """
    M = len(materials)
    tab = np.full((M, M, NCOL), np.nan)
    for (a, b), it in interactions.items():
        ma, mb = materials[a], materials[b]
        Es = effective_E(ma["E"], ma["nu"], mb["E"], mb["nu"])
        Gs = effective_G(ma["G"], ma["nu"], mb["G"], mb["nu"])
        e = float(it["restitution"])
        beta = beta_from_e(e) if attract else beta_no_attraction(e)
        gn = -2.0 * SQRT_5_6 * beta * math.sqrt(2.0 * Es)
        gt = -2.0 * SQRT_5_6 * beta * math.sqrt(8.0 * Gs)
        row = np.array([Es, Gs, beta, it["static_friction"], it["rolling_friction"], e, gn, gt])
        tab[a, b] = row
        tab[b, a] = row
    return tab


def rayleigh_time(radius, density, G, nu):
    """Rayleigh wave time pi R sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    return math.pi * radius * math.sqrt(density / G) / (0.1631 * nu + 0.8766)


def hertz_contact_time(Estar, Rstar, mstar, v):
    """Elastic Hertz contact duration 2.9432 d_max / v (Johnson 1985)."""
    dmax = (15.0 * mstar * v * v / (16.0 * Estar * math.sqrt(Rstar))) ** 0.4
    return 2.0 * 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9) * dmax / v
