"""Wear geometry: how a worn volume shortens a kernel.

A kernel is an axisymmetric (prolate) ellipsoid of length L and width W, the
shape of the seed's DEM grain (6.6 x 2.2 mm): semi-axes a = L/2 and
b = c = W/2, volume V0 = 4/3 pi a b^2.  Two geometries are offered:

* ``uniform``: the surface recedes by the same depth d everywhere (Archard
  wear spread over the whole surface).  The worn kernel is taken as the
  ellipsoid with semi-axes (a - d, b - d, b - d); d solves
  4/3 pi (a - d)(b - d)^2 = V0 - dV.  The length becomes L - 2 d.
* ``tips``: all the wear comes off the two ends (an upper bound on the length
  loss).  Two caps of height h are cut off the long axis; each cap holds
  pi b^2 (h - (a^3 - (a - h)^3) / (3 a^2)).  The length becomes L - 2 h.

A kernel whose worn volume reaches V0 is worn away (length 0).
Pure computation, vectorised, lengths in mm and volumes in mm^3.
"""
from __future__ import annotations

import numpy as np

GEOMETRIES = ("uniform", "tips")
DESCRIPTION = {
    "uniform": "uniform surface recession of an axisymmetric ellipsoid (length x measured width), "
               "length loss = twice the recession depth",
    "tips": "all wear removed from the two ends of an axisymmetric ellipsoid (upper bound on length loss)",
}


def ellipsoid_volume(length, width):
    a = np.asarray(length, float) / 2
    b = np.asarray(width, float) / 2
    return 4.0 / 3.0 * np.pi * a * b * b


def _bisect(f, lo, hi, target, iters: int = 60):
    """Vectorised bisection for an increasing f on [lo, hi]: f(x) = target."""
    lo = np.array(lo, float, copy=True)
    hi = np.array(hi, float, copy=True)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        up = f(mid) < target
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    return 0.5 * (lo + hi)


def worn_length(length, width, volume_loss, geometry: str = "uniform"):
    """Length (mm) after losing ``volume_loss`` mm^3 with the given geometry."""
    if geometry not in GEOMETRIES:
        raise ValueError(f"unknown wear geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
    L, W, dv = np.broadcast_arrays(np.asarray(length, float), np.asarray(width, float),
                                   np.asarray(volume_loss, float))
    if np.any(W > L + 1e-12):
        raise ValueError("wear geometry: a kernel width exceeds its length")
    dv = np.clip(dv, 0.0, None)
    a, b = L / 2, W / 2
    v0 = ellipsoid_volume(L, W)
    gone = dv >= v0
    target = np.minimum(dv, v0)
    if geometry == "uniform":
        # removed(d) = V0 - 4/3 pi (a-d)(b-d)^2 is increasing and concave on [0, b]:
        # Newton from d = 0 climbs monotonically to the root without overshooting
        k = 4.0 / 3.0 * np.pi
        d = np.zeros_like(b)
        for _ in range(12):
            g = v0 - k * (a - d) * (b - d) ** 2 - target
            dg = k * ((b - d) ** 2 + 2 * (a - d) * (b - d))
            step = np.divide(-g, dg, out=np.zeros_like(d), where=dg > 0)
            d = np.minimum(d + step, b)
        out = L - 2 * d
    else:
        def removed(h):
            return 2 * np.pi * b * b * (h - (a ** 3 - (a - h) ** 3) / (3 * a * a))
        h = _bisect(removed, np.zeros_like(a), a, target, iters=45)
        out = L - 2 * h
    return np.where(gone, 0.0, np.clip(out, 0.0, None))
