"""Porosity per region, the seed's Eq. (6): P = (Vr - N Vp) / Vr.

``N`` is the time-averaged number of grains whose centre of mass lies in
the region, ``Vp`` the volume of one grain and ``Vr`` the free volume of the
region (screen cross-section minus shaft and ribs, times the region height).
Counting whole grains by their centre is the seed's (and Liu et al.'s)
approximation: a grain straddling a boundary counts fully on one side.
"""
from __future__ import annotations

import numpy as np


def porosity(mean_count, region_volume, particle_volume):
    """Eq. (6), elementwise.  Raises on a non-positive region volume."""
    vr = np.asarray(region_volume, dtype=np.float64)
    if np.any(vr <= 0):
        raise ValueError(f"porosity: region volume must be > 0, got {vr}")
    if not particle_volume > 0:
        raise ValueError(f"porosity: particle volume must be > 0, got {particle_volume}")
    n = np.asarray(mean_count, dtype=np.float64)
    return (vr - n * particle_volume) / vr
