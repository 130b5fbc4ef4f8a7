"""Wear geometry: how a worn volume changes a kernel's length and width.

A kernel is an axisymmetric (prolate) spheroid of length L and width W, the
shape of the seed's DEM grain (6.6 x 2.2 mm): semi-axes a = L/2 and
b = c = W/2, volume V0 = 4/3 pi a b^2.  Three geometries:

* ``dem``: the kernel loses volume where its DEM grain lost it.  The DEM's
  wear profile (``wear_profile.csv`` of a ``ricedem`` mill run) gives the
  share of the wear charged to each sphere of the grain's clump; each sphere
  owns a segment of the grain along its long axis (between the midpoints to
  its neighbours, the end spheres reaching the tips; ``segment_lo_rel``,
  ``segment_hi_rel`` as fractions of the half-length, so the same segments
  scale to a kernel of any size).  Archard wear removes material as a local
  recession of the surface along its normal, by the worn volume per unit
  area; within a segment the depth is taken as uniform:
  d_k = s * share_k / A_k, with A_k the segment's surface area.  The scale s
  makes the removed volume equal to the kernel's worn volume, counting each
  segment's shell exactly by Steiner's formula for an inner parallel surface,
  A_k d - M_k d^2 + G_k d^3 / 3 (M_k, G_k the integrals of the mean and the
  Gauss curvature over the segment; exact while d stays below the smallest
  radius of curvature, b^2/a at the tips; the steps between segments of
  different depth are left out, a second-order term).  Each tip recedes by
  its end segment's depth, so L' = L - d_first - d_last; the width is the
  largest diameter of the receded surface.
* ``uniform``: the same depth d everywhere (wear spread over the whole
  surface).  The worn kernel is taken as the spheroid with semi-axes
  (a - d, b - d); d solves 4/3 pi (a - d)(b - d)^2 = V0 - dV; L' = L - 2 d,
  W' = W - 2 d.  Wear with no preferred place; not a bound: wear that
  favours the flanks (as the mill's does, docs/mill.md) shortens less.
* ``tips``: all the wear comes off the two ends as flat cuts (an upper bound
  on the length loss).  Two caps of height h are cut off the long axis; each
  holds pi b^2 (h - (a^3 - (a - h)^3) / (3 a^2)).  L' = L - 2 h, W' = W.

A kernel whose worn volume reaches V0 is worn away (length and width 0).
Pure computation, vectorised, lengths in mm and volumes in mm^3.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GEOMETRIES = ("dem", "uniform", "tips")
DESCRIPTION = {
    "dem": "surface recession where the DEM grain wore (wear share per sphere of the clump along the long "
           "axis, uniform depth within each sphere's segment, Steiner's shell volume)",
    "uniform": "uniform surface recession of an axisymmetric ellipsoid (length x measured width), "
               "length loss = twice the recession depth (wear with no preferred place)",
    "tips": "all wear removed from the two ends of an axisymmetric ellipsoid as flat cuts "
            "(upper bound on length loss)",
}
_NQ = 24   # Gauss-Legendre points per segment (in the ellipse angle)


@dataclass(frozen=True)
class WearProfile:
    """Share of a grain's wear per segment along its long axis.

    ``segments_rel``: (n, 2) bounds as fractions of the half-length, from -1
    to 1, contiguous; ``share``: (n,) non-negative, summing to 1.
    """

    segments_rel: np.ndarray
    share: np.ndarray
    source: str = ""

    def __post_init__(self):
        seg = np.asarray(self.segments_rel, dtype=np.float64).reshape(-1, 2)
        sh = np.asarray(self.share, dtype=np.float64).ravel()
        if len(seg) != len(sh) or len(sh) == 0:
            raise ValueError(f"wear profile: {len(seg)} segments but {len(sh)} shares")
        if not (np.isclose(seg[0, 0], -1.0, atol=1e-6) and np.isclose(seg[-1, 1], 1.0, atol=1e-6)
                and np.allclose(seg[1:, 0], seg[:-1, 1], atol=1e-9) and np.all(seg[:, 1] > seg[:, 0])):
            raise ValueError("wear profile: segments must run contiguously from -1 to 1 along the axis, got "
                             f"{np.round(seg, 4).tolist()}")
        if np.any(~np.isfinite(sh)) or np.any(sh < 0) or not sh.sum() > 0:
            raise ValueError(f"wear profile: shares must be finite, >= 0 and not all 0, got {sh.tolist()}")
        seg = seg.copy()
        seg[0, 0], seg[-1, 1] = -1.0, 1.0
        object.__setattr__(self, "segments_rel", seg)
        object.__setattr__(self, "share", sh / sh.sum())

    @property
    def end_share(self) -> float:
        return float(self.share[0] + self.share[-1]) if len(self.share) > 1 else float(self.share[0])


def ellipsoid_volume(length, width):
    a = np.asarray(length, float) / 2
    b = np.asarray(width, float) / 2
    return 4.0 / 3.0 * np.pi * a * b * b


def zone_area(a, b, u1, u2):
    """Closed-form surface area of a prolate spheroid (a >= b) between x = u1 a and x = u2 a."""
    a, b, u1, u2 = np.broadcast_arrays(*(np.asarray(v, float) for v in (a, b, u1, u2)))
    e = np.sqrt(np.clip(1.0 - (b / a) ** 2, 0.0, None))

    def prim(u):
        t = e * u
        with np.errstate(invalid="ignore", divide="ignore"):
            val = (t * np.sqrt(1 - t * t) + np.arcsin(t)) / (2 * e)
        return np.where(e > 1e-9, val, u)          # sphere: integral of 1 du
    return 2 * np.pi * a * b * (prim(u2) - prim(u1))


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


def _segment_quadrature(a, b, seg):
    """Per kernel and segment: area, integrated mean and Gauss curvature, and
    the quadrature nodes (theta, weights) for the width search.

    Parametrisation x = a cos(theta), rho = b sin(theta); ds = q dtheta with
    q = sqrt(a^2 sin^2 + b^2 cos^2); principal curvatures a b / q^3 (meridian)
    and a / (b q) (parallel).
    """
    gx, gw = np.polynomial.legendre.leggauss(_NQ)
    th_hi = np.arccos(np.clip(seg[:, 0], -1, 1))   # x = a cos(theta): lo x <-> high theta
    th_lo = np.arccos(np.clip(seg[:, 1], -1, 1))
    half = 0.5 * (th_hi - th_lo)
    th = (0.5 * (th_hi + th_lo))[:, None] + half[:, None] * gx[None, :]      # (nseg, nq)
    w = half[:, None] * gw[None, :]
    A_, B_ = a[:, None, None], b[:, None, None]
    s, c = np.sin(th)[None], np.cos(th)[None]
    q = np.sqrt(A_ ** 2 * s ** 2 + B_ ** 2 * c ** 2)
    dA = 2 * np.pi * B_ * s * q * w[None]                                    # (k, nseg, nq)
    km = A_ * B_ / q ** 3
    kp = A_ / (B_ * q)
    area = dA.sum(axis=2)
    mean_c = (0.5 * (km + kp) * dA).sum(axis=2)
    gauss = (km * kp * dA).sum(axis=2)
    return area, mean_c, gauss


def _dem_dimensions(L, W, dv, profile: WearProfile, width: bool = True, block: int = 20000):
    """Length and (when ``width``) width after ``dv``; in blocks of kernels to bound the memory."""
    if len(L) > block:
        parts = [_dem_dimensions(L[i:i + block], W[i:i + block], dv[i:i + block], profile, width, block)
                 for i in range(0, len(L), block)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    a, b = L / 2, W / 2
    seg, share = profile.segments_rel, profile.share
    area, mean_c, gauss = _segment_quadrature(a, b, seg)
    per_vol = share[None, :] / area                                     # depth per unit worn volume
    target = dv

    def removed(s):
        d = s[:, None] * per_vol
        return np.sum(area * d - mean_c * d * d + gauss * d ** 3 / 3.0, axis=1)

    # removed(s) rises from 0 with slope 1 until a depth reaches the smallest curvature radius;
    # bisect on s in [0, s_max] where s_max puts the deepest segment at depth b
    s_max = b / np.max(per_vol, axis=1)
    s = _bisect(removed, np.zeros_like(a), s_max, target, iters=60)
    d = s[:, None] * per_vol                                            # (k, nseg) depths, mm
    new_L = L - d[:, 0] - d[:, -1]
    if not width:
        return new_L, np.full_like(new_L, np.nan)
    # width: the largest distance from the axis of the receded surface, searched on a fine grid
    th = np.linspace(0.0, np.pi, 361)
    x_rel = np.cos(th)
    k_of = np.clip(np.searchsorted(seg[:, 1], x_rel, side="left"), 0, len(share) - 1)
    A_, B_ = a[:, None], b[:, None]
    q = np.sqrt(A_ ** 2 * np.sin(th) ** 2 + B_ ** 2 * np.cos(th) ** 2)
    rho = B_ * np.sin(th) - d[:, k_of] * A_ * np.sin(th) / q
    new_W = 2 * np.max(rho, axis=1)
    return new_L, new_W


def worn_dimensions(length, width, volume_loss, geometry: str = "uniform", profile: WearProfile | None = None,
                    *, need_width: bool = True):
    """(length, width) in mm after losing ``volume_loss`` mm^3 with the given geometry.

    ``need_width=False`` skips the width search of ``dem`` (its widths are then NaN)."""
    if geometry not in GEOMETRIES:
        raise ValueError(f"unknown wear geometry {geometry!r}; choose one of {', '.join(GEOMETRIES)}")
    if geometry == "dem" and profile is None:
        raise ValueError("wear geometry 'dem' needs the DEM's wear profile (wear_profile.csv of the run)")
    L, W, dv = np.broadcast_arrays(np.asarray(length, float), np.asarray(width, float),
                                   np.asarray(volume_loss, float))
    shape = L.shape
    L, W, dv = L.ravel(), W.ravel(), dv.ravel()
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
        out_l, out_w = L - 2 * d, W - 2 * d
    elif geometry == "tips":
        def removed(h):
            return 2 * np.pi * b * b * (h - (a ** 3 - (a - h) ** 3) / (3 * a * a))
        h = _bisect(removed, np.zeros_like(a), a, target, iters=45)
        out_l, out_w = L - 2 * h, W.copy()
    else:
        out_l, out_w = _dem_dimensions(L, W, np.where(gone, 0.0, target), profile, need_width)
    out_l = np.where(gone, 0.0, np.clip(out_l, 0.0, None))
    out_w = np.where(gone | (out_l <= 0), 0.0, np.clip(out_w, 0.0, None))
    return out_l.reshape(shape), out_w.reshape(shape)


def worn_length(length, width, volume_loss, geometry: str = "uniform", profile: WearProfile | None = None):
    """Length (mm) after losing ``volume_loss`` mm^3 with the given geometry."""
    return worn_dimensions(length, width, volume_loss, geometry, profile, need_width=False)[0]
