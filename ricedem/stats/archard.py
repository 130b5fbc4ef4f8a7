"""Archard abrasion, the seed's Eq. (3): V = K * Fn * ds / H.

Sampling the contacts at instants every ``k`` steps and summing
``Fn * |vt|`` over the contacts present gives an unbiased estimate of the
time-averaged wear rate ``dV/dt = K/H * sum_c Fn_c |vt_c|`` (``ds = |vt| dt``
per step).  A particle-particle contact wears both grains, so its volume
counts twice in the mill's total (the seed, section 5.2).
"""
from __future__ import annotations

import numpy as np

from .contacts import PP

K_RICE = 0.04          # Archard coefficient for rice (Mohapatra & Bal 2004, via the seed)
H_RICE = 50e6          # hardness of rice, Pa (Zhang et al. 2010, via the seed)
RHO_RICE = 1550.0      # kg/m3, Table 2


def archard_volume(fn, ds, k: float = K_RICE, h: float = H_RICE):
    """Worn volume (m3) of one contact event: ``K * Fn * ds / H``.

    Negative normal forces (a tensile damping spike at separation) wear
    nothing and are clipped to zero; the sliding distance enters by
    magnitude.
    """
    if not h > 0:
        raise ValueError(f"archard_volume: hardness H must be > 0, got {h}")
    fn = np.clip(np.asarray(fn, dtype=np.float64), 0.0, None)
    return k * fn * np.abs(np.asarray(ds, dtype=np.float64)) / h


def contact_wear_rate(fn, vt, ctype, k: float = K_RICE, h: float = H_RICE):
    """Worn volume per second (m3/s) charged to each contact at one instant.

    ``K/H * Fn * |vt|``, doubled for particle-particle contacts because both
    grains lose material.
    """
    rate = archard_volume(fn, vt, k, h)
    return np.where(np.asarray(ctype) == PP, 2.0 * rate, rate)


def grain_wear_rate(n_grains: int, body_i, body_j, fn, vt, k: float = K_RICE, h: float = H_RICE):
    """Worn volume per second of each grain at one instant, shape (n_grains,).

    Each grain is charged ``K/H * Fn * |vt|`` from every contact it takes part
    in: a pp contact charges both grains, a wall contact its one grain.  The
    sum over grains therefore equals the sum of :func:`contact_wear_rate`.
    """
    rate = archard_volume(fn, vt, k, h)
    body_i = np.asarray(body_i, dtype=np.int64)
    body_j = np.asarray(body_j, dtype=np.int64)
    out = np.bincount(body_i, weights=rate, minlength=n_grains)
    pp = body_j >= 0
    out += np.bincount(body_j[pp], weights=rate[pp], minlength=n_grains)
    if len(out) > n_grains:
        raise ValueError(f"grain_wear_rate: a grain index >= n_grains={n_grains} in the contacts")
    return out


def mass_rate_g_s(volume_rate_m3_s, rho: float = RHO_RICE):
    """m3/s of rice -> g/s."""
    return np.asarray(volume_rate_m3_s) * rho * 1e3


class MeshWear:
    """An observer that charges the sampled wall contacts' wear work to the mesh triangles they
    touch: ``sim.tri_wear`` (J, F_n |v_t| dt summed over the steps each sample stands for), which
    the mesh frames show as cell data. `ricedem simulate` attaches it beside the scene's
    observers, at their sampling interval."""

    def __init__(self, sample_every: int):
        self.sample_every = max(1, int(sample_every))

    def on_sample(self, sim, c) -> None:
        if c is None or not sim.T:
            return
        m = (c.wall >= 0) & (c.element >= 0)
        np.add.at(sim.tri_wear, c.element[m] + sim.tri_offset[c.wall[m]],
                  c.fn[m] * c.vt[m] * sim.dt * self.sample_every)
