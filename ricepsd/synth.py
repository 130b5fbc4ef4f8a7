"""Synthetic photographs of rice kernels with exact ground truth.

The generator imitates the seed paper's set-up (kernels spread on a dark
surface beside a 15 x 15 mm white paper square, phone camera looking straight
down, no flash) and writes, for every kernel, the exact geometry of the
polygon it rendered.  The truth is computed from the polygon itself, never
from the raster, so a measuring program can be scored against it.

Coordinate convention (used everywhere in this module, in the truth tables
and in ``meta``):

* ``x`` runs along image columns (to the right), ``y`` along rows (down).
* Pixel ``(row i, column j)`` is the unit square ``[j, j+1] x [i, i+1]``; its
  centre is at ``(x, y) = (j + 0.5, i + 0.5)``.  A centroid computed from
  pixel centres this way is directly comparable with ``x_px, y_px``.  To get
  array-index coordinates (cv2 / scikit-image ``regionprops``, where the
  centre of pixel ``j`` is ``j``), subtract 0.5.
* ``angle_deg`` is the orientation of the major axis in ``[0, 180)``,
  counter-clockwise **as seen on the screen** from the +x axis (ImageJ's
  convention; because y points down, this is ``-atan`` of the image-frame
  slope).

Shape measures (all exact for the polygon):

* ``area``: shoelace area.
* ``major``/``minor``: axes of the equal-second-moment ellipse, i.e. the
  ellipse whose normalised central second moments ``mu_pq / A`` equal the
  polygon's.  With ``mu20, mu02, mu11`` the central moments (area integrals)
  and ``A`` the area, the eigenvalues of the normalised moment matrix are
  ``l1,2 = (mu20 + mu02 +- sqrt((mu20 - mu02)^2 + 4 mu11^2)) / (2 A)``, and an
  ellipse with semi-axes ``a, b`` has ``l1 = a^2 / 4``, ``l2 = b^2 / 4``, so
  ``major = 4 sqrt(l1) = 2 sqrt(2 (mu20 + mu02 + sqrt(...)) / A)`` and
  ``minor = 4 sqrt(l2)``.  This ellipse does not in general have the area of
  the shape.
* ``major_ij``/``minor_ij``: what ImageJ's *Fit Ellipse* reports: the same
  axis ratio, rescaled so that ``pi/4 * major_ij * minor_ij = A``
  (ImageJ's ``EllipseFitter`` "equalises areas").  For an exact ellipse the
  two conventions agree; for a rice outline ``major_ij`` is typically 1-2 %
  smaller than ``major``.
* ``feret``: maximum caliper (largest distance between two vertices of the
  convex hull); ``min_feret``: minimum caliper width (rotating calipers).

Rendering is by exact area coverage: each polygon's coverage of every pixel
is computed analytically (signed-area accumulation, as in font rasterisers),
so the summed coverage equals the polygon area to rounding error, and object
colours are blended with the background in proportion to coverage.
"""
from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from numba import njit

from .synth_wear import abrade, kernel_axis, revolved_volume

__all__ = [
    "SynthPhoto",
    "kernel_outline",
    "break_outline",
    "ellipse_polygon",
    "rectangle_polygon",
    "polygon_area",
    "polygon_truth",
    "feret_diameters",
    "convex_hull",
    "coverage",
    "render_coverage",
    "kernel_labels",
    "polygons_intersect",
    "make_photo",
    "wear_kernels",
    "write_photo",
    "read_truth",
    "sample_set_specs",
    "hard_case_specs",
    "make_sample_set",
    "COLOURS",
    "BACKGROUNDS",
]

# RGB colours (0-255) of the scene's materials, before illumination.
COLOURS: dict[str, tuple[float, float, float]] = {
    "brown": (192.0, 146.0, 92.0),      # tan brown (dehulled) rice
    "white": (222.0, 221.0, 206.0),     # milled white rice
    "background": (17.0, 16.0, 20.0),   # dark board / black cloth
    "paper": (244.0, 244.0, 238.0),     # white paper reference
    "coin": (150.0, 150.0, 146.0),      # greyish metallic reference disc
    "distractor_coin": (88.0, 94.0, 82.0),
    "cap": (186.0, 62.0, 34.0),         # red bottle cap
    "label": (232.0, 224.0, 190.0),     # cream label
    "dust": (238.0, 236.0, 230.0),
}


# Background surfaces (RGB): the seed's dark surface, the black cloth and the
# blue paper of the real photos in ../shared/real_photos/.
BACKGROUNDS: dict[str, tuple[float, float, float]] = {
    "dark": COLOURS["background"],
    "black_cloth": (5.0, 5.0, 7.0),
    "blue_paper": (58.0, 77.0, 180.0),
}


# ---------------------------------------------------------------------------
# Polygons and their exact geometry
# ---------------------------------------------------------------------------

def _as_poly(poly) -> np.ndarray:
    p = np.asarray(poly, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError("a polygon is an (N, 2) array with N >= 3")
    return p


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _ccw(p: np.ndarray) -> np.ndarray:
    """Return the polygon with positive signed area in (x, y)."""
    return p if _signed_area(p) >= 0 else p[::-1].copy()


def polygon_area(poly) -> float:
    """Shoelace area of a simple polygon (absolute value)."""
    return abs(_signed_area(_as_poly(poly)))


def ellipse_polygon(a: float, b: float, n: int = 256, *, angle: float = 0.0,
                    center=(0.0, 0.0)) -> np.ndarray:
    """Polygon inscribed in the ellipse with semi-axes a (along ``angle``, rad)
    and b; vertices at equal parameter steps, positive orientation."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    p = np.column_stack([a * np.cos(t), b * np.sin(t)])
    return _transform(p, angle, center)


def rectangle_polygon(length: float, width: float, *, angle: float = 0.0,
                      center=(0.0, 0.0)) -> np.ndarray:
    """Rectangle ``length`` (along ``angle``, rad) x ``width``."""
    hl, hw = 0.5 * length, 0.5 * width
    p = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]], dtype=np.float64)
    return _transform(p, angle, center)


def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _transform(p: np.ndarray, angle: float, center, scale: float = 1.0) -> np.ndarray:
    return (p @ _rot(angle).T) * scale + np.asarray(center, dtype=np.float64)


def convex_hull(poly) -> np.ndarray:
    """Convex hull (vertices of the input, positive orientation)."""
    p = _as_poly(poly)
    idx = cv2.convexHull(p.astype(np.float32), returnPoints=False).ravel()
    return _ccw(p[idx])


def _diameter(h: np.ndarray) -> tuple[float, int, int]:
    """Largest vertex distance of a convex polygon (CCW): brute force for
    small polygons, rotating calipers (antipodal pairs) for large ones."""
    n = len(h)
    if n <= 1500:
        d = h[:, None, :] - h[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", d, d)
        i, j = np.unravel_index(int(np.argmax(d2)), d2.shape)
        return math.sqrt(float(d2[i, j])), int(i), int(j)
    best, bi, bj = -1.0, 0, 0
    j = 1
    for i in range(n):
        ni = (i + 1) % n
        e = h[ni] - h[i]
        for _ in range(n):
            nj = (j + 1) % n
            f = h[nj] - h[j]
            if e[0] * f[1] - e[1] * f[0] > 0:
                j = nj
            else:
                break
        for a in (i, ni):
            dd = float(np.sum((h[a] - h[j]) ** 2))
            if dd > best:
                best, bi, bj = dd, a, j
    return math.sqrt(best), bi, bj


def feret_diameters(poly) -> dict[str, float]:
    """Exact maximum and minimum caliper of a polygon.

    Returns ``feret`` (max distance between two vertices of the convex
    hull), ``feret_angle_deg`` (its direction, screen-CCW like
    ``angle_deg``) and ``min_feret`` (the smallest width over all
    directions; for a polygon it is attained perpendicular to a hull edge)."""
    p = _as_poly(poly)
    h = convex_hull(p)
    feret, i, j = _diameter(h)
    v = h[j] - h[i]
    ang = math.degrees(math.atan2(-v[1], v[0])) % 180.0
    e = np.roll(h, -1, axis=0) - h
    ln = np.hypot(e[:, 0], e[:, 1])
    ok = ln > 0
    nrm = np.column_stack([-e[ok, 1], e[ok, 0]]) / ln[ok, None]
    if len(h) * len(p) <= 4_000_000:
        proj = nrm @ p.T
        widths = proj.max(axis=1) - proj.min(axis=1)
    else:
        widths = np.array([np.ptp(p @ nv) for nv in nrm])
    return {"feret": feret, "feret_angle_deg": ang, "min_feret": float(widths.min())}


def _centroid(p: np.ndarray) -> np.ndarray:
    o = p.mean(axis=0)
    q = p - o
    x0, y0 = q[:, 0], q[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
    a = 0.5 * c.sum()
    return o + np.array([((x0 + x1) * c).sum(), ((y0 + y1) * c).sum()]) / (6.0 * a)


def polygon_truth(poly) -> dict[str, float]:
    """Exact shape measures of a simple polygon (units of its coordinates).

    Keys: ``area``, ``cx``, ``cy`` (centroid), ``mu20``, ``mu02``, ``mu11``
    (central second moments, area integrals), ``major``, ``minor`` (equal
    second-moment ellipse), ``major_ij``, ``minor_ij`` (ImageJ's area-
    equalised Fit Ellipse), ``angle_deg`` (screen-CCW, [0, 180)),
    ``feret``, ``feret_angle_deg``, ``min_feret``, ``perimeter``,
    ``hull_area``, ``solidity``."""
    p = _ccw(_as_poly(poly))
    o = p.mean(axis=0)              # work about a nearby origin for accuracy
    q = p - o
    x0, y0 = q[:, 0], q[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    c = x0 * y1 - x1 * y0
    a = 0.5 * c.sum()
    if a <= 0:
        raise ValueError("degenerate polygon (zero area)")
    sx = ((x0 + x1) * c).sum() / 6.0
    sy = ((y0 + y1) * c).sum() / 6.0
    sxx = ((x0 * x0 + x0 * x1 + x1 * x1) * c).sum() / 12.0
    syy = ((y0 * y0 + y0 * y1 + y1 * y1) * c).sum() / 12.0
    sxy = ((x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0) * c).sum() / 24.0
    cx, cy = sx / a, sy / a
    mu20 = sxx - a * cx * cx
    mu02 = syy - a * cy * cy
    mu11 = sxy - a * cx * cy
    root = math.sqrt((mu20 - mu02) ** 2 + 4.0 * mu11 ** 2)
    l1 = (mu20 + mu02 + root) / (2.0 * a)
    l2 = max((mu20 + mu02 - root) / (2.0 * a), 0.0)
    major = 4.0 * math.sqrt(l1)
    minor = 4.0 * math.sqrt(l2)
    # ImageJ: keep the ratio, make pi/4 * major * minor equal the area
    if minor > 0:
        s = math.sqrt(a / (math.pi / 4.0 * major * minor))
    else:
        s = float("nan")
    phi = 0.5 * math.atan2(2.0 * mu11, mu20 - mu02)     # image frame, y down
    angle = math.degrees(-phi) % 180.0
    fer = feret_diameters(p)
    hull = convex_hull(p)
    hull_area = polygon_area(hull)
    per = float(np.sum(np.hypot(x1 - x0, y1 - y0)))
    return {
        "area": float(a), "cx": float(cx + o[0]), "cy": float(cy + o[1]),
        "mu20": float(mu20), "mu02": float(mu02), "mu11": float(mu11),
        "major": major, "minor": minor,
        "major_ij": major * s, "minor_ij": minor * s,
        "angle_deg": angle, "perimeter": per,
        "hull_area": hull_area, "solidity": float(a / hull_area),
        **fer,
    }


def _clip_halfplane(p: np.ndarray, n: np.ndarray, c: float) -> np.ndarray:
    """Sutherland-Hodgman: keep the part of a convex polygon with n.x <= c."""
    out = []
    m = len(p)
    d = p @ n - c
    for k in range(m):
        a, b = p[k], p[(k + 1) % m]
        da, db = d[k], d[(k + 1) % m]
        if da <= 0:
            out.append(a)
        if (da < 0 < db) or (db < 0 < da):
            t = da / (da - db)
            out.append(a + t * (b - a))
    return np.array(out, dtype=np.float64)


def kernel_outline(length: float, width: float, *, n_vertices: int = 256,
                   tip_exponent: float = 2.1, germ_exponent: float = 2.5,
                   germ_bevel: float = 0.06, rng: np.random.Generator | None = None
                   ) -> np.ndarray:
    """Closed, convex, rice-shaped polygon, long axis along +x, centroid at 0.

    The outline is two superellipse halves ``|x/a|^n + |y/b|^n = 1`` joined at
    the widest point: a rounder apical tip (``x < 0``, exponent
    ``tip_exponent``) and a blunter germ end (``x > 0``, ``germ_exponent``),
    with the germ corner on the +y side cut obliquely (``germ_bevel`` = the
    fraction of the length removed there; 0 = no bevel).  The polygon is
    then scaled so that its extent along x is exactly ``length`` and along y
    exactly ``width`` (so ``length`` is the caliper along the kernel's own
    axis, ``width`` across it; the true Feret is reported by
    :func:`polygon_truth`).  With ``rng`` the exponents and bevel are
    jittered a little per kernel.
    """
    if not (length > 0 and width > 0):
        raise ValueError("length and width must be positive")
    if rng is not None:
        tip_exponent = float(np.clip(tip_exponent + rng.normal(0, 0.1), 1.8, 2.6))
        germ_exponent = float(np.clip(germ_exponent + rng.normal(0, 0.12), 2.1, 3.2))
        germ_bevel = float(np.clip(germ_bevel + rng.normal(0, 0.02), 0.0, 0.12))
    t = np.linspace(0.0, 2.0 * np.pi, int(n_vertices), endpoint=False)
    c, s = np.cos(t), np.sin(t)
    ex = np.where(c >= 0, germ_exponent, tip_exponent)
    x = np.sign(c) * np.abs(c) ** (2.0 / ex)
    y = np.sign(s) * np.abs(s) ** (2.0 / ex)
    p = np.column_stack([x, y])
    if germ_bevel > 0:
        # oblique cut of the germ corner: a line through (1 - bevel*2, 1)
        # direction at 35 degrees from the long axis
        beta = math.radians(55.0)
        nrm = np.array([math.cos(beta), math.sin(beta)])
        # in units where the half-length is 1, remove 2*bevel of the tip extent
        # along x at y ~ 0.3; choose c so the cut passes through the outline
        cval = float((p @ nrm).max()) - 2.0 * germ_bevel * nrm[0] * 1.6
        p = _clip_halfplane(p, nrm, cval)
    xmin, ymin = p.min(axis=0)
    xmax, ymax = p.max(axis=0)
    p = np.column_stack([(p[:, 0] - 0.5 * (xmin + xmax)) * (length / (xmax - xmin)),
                         (p[:, 1] - 0.5 * (ymin + ymax)) * (width / (ymax - ymin))])
    return _ccw(p - _centroid(p))


def break_outline(poly, rng: np.random.Generator, *, keep: str = "larger",
                  position: tuple[float, float] = (0.3, 0.7),
                  max_tilt_deg: float = 20.0) -> np.ndarray:
    """A broken kernel: the outline cut by a random chord.

    The chord crosses the long axis (x, in the kernel frame of
    :func:`kernel_outline`) at a fraction drawn uniformly from ``position``
    of the length, tilted by up to ``max_tilt_deg`` from the perpendicular.
    ``keep`` is ``"larger"``, ``"smaller"`` or ``"random"``.  The piece keeps
    the coordinates of the whole kernel (it is not re-centred)."""
    p = _ccw(_as_poly(poly))
    xmin, xmax = p[:, 0].min(), p[:, 0].max()
    f = rng.uniform(*position)
    x_cut = xmin + f * (xmax - xmin)
    tilt = math.radians(rng.uniform(-max_tilt_deg, max_tilt_deg))
    n = np.array([math.cos(tilt), math.sin(tilt)])
    cval = float(n @ np.array([x_cut, 0.0]))
    a = _clip_halfplane(p, n, cval)
    b = _clip_halfplane(p, -n, -cval)
    if keep == "random":
        keep = "larger" if rng.random() < 0.5 else "smaller"
    if keep not in ("larger", "smaller"):
        raise ValueError("keep must be 'larger', 'smaller' or 'random'")
    aa, ab = polygon_area(a), polygon_area(b)
    big, small = (a, b) if aa >= ab else (b, a)
    return _ccw(big if keep == "larger" else small)


def polygons_intersect(p, q) -> bool:
    """Separating-axis test for two convex polygons (touching = no overlap)."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    for poly in (p, q):
        e = np.roll(poly, -1, axis=0) - poly
        nrm = np.column_stack([-e[:, 1], e[:, 0]])
        pp = nrm @ p.T
        qq = nrm @ q.T
        sep = (pp.max(axis=1) <= qq.min(axis=1)) | (qq.max(axis=1) <= pp.min(axis=1))
        if np.any(sep):
            return False
    return True


# ---------------------------------------------------------------------------
# Exact-coverage rasteriser
# ---------------------------------------------------------------------------

@njit(cache=True)
def _accumulate_line(a, x0, y0, x1, y1):
    if abs(y0 - y1) <= 1e-300:
        return
    if y0 < y1:
        sgn = 1.0
    else:
        sgn = -1.0
        x0, x1 = x1, x0
        y0, y1 = y1, y0
    dxdy = (x1 - x0) / (y1 - y0)
    x = x0
    ystart = int(math.floor(y0))
    yend = int(math.ceil(y1))
    for yy in range(ystart, yend):
        dy = min(yy + 1.0, y1) - max(float(yy), y0)
        xnext = x + dxdy * dy
        d = dy * sgn
        if x < xnext:
            xa, xb = x, xnext
        else:
            xa, xb = xnext, x
        xaf = math.floor(xa)
        xai = int(xaf)
        xbc = math.ceil(xb)
        xbi = int(xbc)
        if xbi <= xai + 1:
            xmf = 0.5 * (x + xnext) - xaf
            a[yy, xai] += d - d * xmf
            a[yy, xai + 1] += d * xmf
        else:
            s = 1.0 / (xb - xa)
            x0f = xa - xaf
            a0 = 0.5 * s * (1.0 - x0f) * (1.0 - x0f)
            x1f = xb - xbc + 1.0
            am = 0.5 * s * x1f * x1f
            a[yy, xai] += d * a0
            if xbi == xai + 2:
                a[yy, xai + 1] += d * (1.0 - a0 - am)
            else:
                a1 = s * (1.5 - x0f)
                a[yy, xai + 1] += d * (a1 - a0)
                for xi in range(xai + 2, xbi - 1):
                    a[yy, xi] += d * s
                a2 = a1 + (xbi - xai - 3) * s
                a[yy, xbi - 1] += d * (1.0 - a2 - am)
            a[yy, xbi] += d * am
        x = xnext


@njit(cache=True)
def _coverage_kernel(xs, ys, h, w):
    acc = np.zeros((h, w + 2))
    n = xs.shape[0]
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        _accumulate_line(acc, xs[k], ys[k], xs[k1], ys[k1])
    cov = np.empty((h, w))
    for i in range(h):
        s = 0.0
        for j in range(w):
            s += acc[i, j]
            v = abs(s)
            cov[i, j] = v if v < 1.0 else 1.0
    return cov


def coverage(poly, shape: tuple[int, int]) -> np.ndarray:
    """Exact fractional area of every pixel of an ``(H, W)`` grid covered by
    the polygon (pixel (i, j) = square [j, j+1] x [i, i+1]).  Parts outside
    the grid are ignored."""
    p = _as_poly(poly)
    h, w = int(shape[0]), int(shape[1])
    cov, (r0, c0) = render_coverage(p)
    out = np.zeros((h, w))
    ph, pw = cov.shape
    rs, cs = max(r0, 0), max(c0, 0)
    re, ce = min(r0 + ph, h), min(c0 + pw, w)
    if re > rs and ce > cs:
        out[rs:re, cs:ce] = cov[rs - r0:re - r0, cs - c0:ce - c0]
    return out


def render_coverage(poly, pad: int = 2) -> tuple[np.ndarray, tuple[int, int]]:
    """Coverage of the polygon on its own bounding patch.

    Returns ``(cov, (row0, col0))``: ``cov[i, j]`` is the covered fraction
    of image pixel ``(row0 + i, col0 + j)``; the patch may extend beyond any
    image (negative offsets allowed)."""
    p = _as_poly(poly)
    c0 = int(math.floor(p[:, 0].min())) - pad
    r0 = int(math.floor(p[:, 1].min())) - pad
    c1 = int(math.ceil(p[:, 0].max())) + pad
    r1 = int(math.ceil(p[:, 1].max())) + pad
    xs = np.ascontiguousarray(p[:, 0] - c0)
    ys = np.ascontiguousarray(p[:, 1] - r0)
    cov = _coverage_kernel(xs, ys, r1 - r0, c1 - c0)
    return cov, (r0, c0)


# ---------------------------------------------------------------------------
# Scene description
# ---------------------------------------------------------------------------

@dataclass
class SynthPhoto:
    """A generated photo.

    ``image``: H x W x 3 uint8, **RGB** order.  ``truth``: one row per
    kernel (see :func:`make_photo`).  ``meta``: scale, reference object,
    debris, distractors, clusters and every parameter (JSON-serialisable).
    ``polygons``: the exact kernel outlines in pixel coordinates,
    ``polygons[kernel_id]`` an (N, 2) array of (x, y); :func:`coverage`
    turns one into an exact fractional mask."""
    image: np.ndarray
    truth: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)
    polygons: list = field(default_factory=list)
    jpeg_bytes: bytes | None = field(default=None, repr=False)


@dataclass
class _Obj:
    kind: str                       # kernel, ref, debris, distractor
    poly: np.ndarray                # pixel coordinates
    colour: tuple[float, float, float]
    frame: tuple[float, float, float, float, float] | None = None
    # (cx, cy, angle, half_length, half_width) in px for shading
    shading: float = 0.0
    style: str = "flat"
    info: dict = field(default_factory=dict)


_TRUTH_COLUMNS = [
    "kernel_id", "x_px", "y_px", "major_px", "minor_px", "feret_px",
    "min_feret_px", "area_px2", "major_mm", "minor_mm", "feret_mm",
    "min_feret_mm", "area_mm2", "angle_deg", "broken", "cluster_id",
    "touches_border", "major_ij_px", "minor_ij_px", "major_ij_mm",
    "minor_ij_mm", "feret_angle_deg", "perimeter_px", "solidity",
    "length_mm", "width_mm", "visible_fraction",
]

# extra truth columns of a photo made with ``wear_fraction``
_WEAR_COLUMNS = ["length0_mm", "width0_mm", "volume0_mm3", "volume_mm3", "wear_fraction"]


def _draw_size(rng, spec, n, lo_frac=0.5):
    mean, sd = (float(spec[0]), float(spec[1])) if np.ndim(spec) else (float(spec), 0.0)
    if sd <= 0:
        return np.full(n, mean)
    v = rng.normal(mean, sd, n)
    # truncate at +-3 sd (redraw), and never below lo_frac * mean
    for _ in range(100):
        bad = (np.abs(v - mean) > 3 * sd) | (v < lo_frac * mean)
        if not bad.any():
            break
        v[bad] = rng.normal(mean, sd, int(bad.sum()))
    return v


def _make_kernel_local(rng, L, W, broken, keep, n_vertices):
    """Kernel polygon in mm in its own frame + whether it is broken."""
    p = kernel_outline(L, W, n_vertices=n_vertices, rng=rng)
    if broken:
        p = break_outline(p, rng, keep=keep)
    return p


def wear_kernels(outlines, wear_fraction, rng: np.random.Generator, *,
                 n_vertices: int | None = None) -> tuple[list, dict]:
    """Abrade kernel outlines (mm, kernel frames) by Firey's Gauss-curvature
    flow (:func:`ricepsd.synth_wear.abrade`).

    ``wear_fraction = (mean, sd)``: each kernel's removed volume fraction is
    drawn from a normal distribution truncated at +-3 sd (and at
    ``0.1 * mean``), then all fractions are scaled by one common factor so
    that the removed volume summed over the kernels is exactly ``mean`` of
    their summed volume (a milling degree is a property of the batch).
    Returns the worn outlines and ``{"fraction", "volume0", "volume",
    "removed_fraction"}`` (per-kernel arrays and the batch total)."""
    mean, sd = (float(wear_fraction[0]), float(wear_fraction[1])) \
        if np.ndim(wear_fraction) else (float(wear_fraction), 0.0)
    if not (0.0 < mean < 1.0 and sd >= 0.0 and mean + 3.0 * sd < 1.0):
        raise ValueError("wear_fraction must be (mean, sd) with 0 < mean < 1, sd >= 0 "
                         "and mean + 3 sd < 1")
    n = len(outlines)
    f = _draw_size(rng, (mean, sd), n, lo_frac=0.1)
    v0 = np.array([revolved_volume(p, kernel_axis(p)[:2]) for p in outlines])
    if n and sd > 0:
        f = f * (mean * v0.sum() / float(np.dot(f, v0)))
    worn, v1 = [], np.empty(n)
    for k, p in enumerate(outlines):
        r = abrade(p, float(f[k]), n_vertices=n_vertices)
        worn.append(r.outline)
        v1[k] = r.volume_after
    total = 1.0 - v1.sum() / v0.sum() if n else 0.0
    return worn, {"fraction": f, "volume0": v0, "volume": v1, "removed_fraction": float(total)}


def _touch_distance(a, b, d, t_hi):
    """Smallest t >= 0 with b + t*d not overlapping a (convex polygons)."""
    lo, hi = 0.0, t_hi
    while polygons_intersect(a, b + hi * d):
        hi *= 2.0
    if not polygons_intersect(a, b):
        return 0.0
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        if polygons_intersect(a, b + mid * d):
            lo = mid
        else:
            hi = mid
    return hi


def _build_cluster(rng, members, max_overlap_mm):
    """Arrange kernels (list of (poly_mm local, L, W)) in contact.

    Returns list of (poly_mm in group frame, angle, centre) and the contacts."""
    placed = []      # (poly_group, angle, centre)
    contacts = []
    p0, L0, W0 = members[0]
    placed.append((p0.copy(), 0.0, np.zeros(2)))
    for k in range(1, len(members)):
        pk, Lk, Wk = members[k]
        for _attempt in range(50):
            target = int(rng.integers(0, len(placed)))
            tp, tang, tc = placed[target]
            tL, tW = members[target][1], members[target][2]
            mode = rng.choice(["side", "end", "angled"], p=[0.5, 0.3, 0.2])
            axis = np.array([math.cos(tang), math.sin(tang)])
            perp = np.array([-axis[1], axis[0]])
            if mode == "side":
                ang = tang + math.radians(rng.normal(0, 8.0))
                start = tc + axis * rng.uniform(-0.35, 0.35) * tL
                d = perp * (1 if rng.random() < 0.5 else -1)
            elif mode == "end":
                ang = tang + math.radians(rng.normal(0, 15.0))
                start = tc + perp * rng.normal(0, 0.15) * tW
                d = axis * (1 if rng.random() < 0.5 else -1)
            else:
                ang = tang + math.radians(rng.uniform(30, 150))
                phi = rng.uniform(0, 2 * np.pi)
                d = np.array([math.cos(phi), math.sin(phi)])
                start = tc.copy()
            base = _transform(pk, ang, start)
            t = _touch_distance(tp, base, d, Lk + tL)
            ov = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.0, max_overlap_mm))
            t_final = t - ov
            cand = base + t_final * d
            centre = start + t_final * d
            others = [placed[i][0] for i in range(len(placed)) if i != target]
            if any(polygons_intersect(o, cand) for o in others):
                continue
            placed.append((cand, ang, centre))
            contacts.append({"a": target, "b": k, "mode": str(mode), "overlap_mm": ov})
            break
        else:
            raise RuntimeError("could not build a touching cluster")
    return placed, contacts


class _Placer:
    """Non-overlap placement on a full-resolution occupancy raster."""

    def __init__(self, h, w, gap_px):
        self.h, self.w = h, w
        self.occ = np.zeros((h, w), dtype=np.uint8)
        self.g = int(math.ceil(gap_px)) + 2
        self.kern = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * self.g + 1, 2 * self.g + 1))

    def _mask(self, polys, dilate):
        allp = np.vstack(polys)
        pad = self.g + 2
        c0 = int(math.floor(allp[:, 0].min())) - pad
        r0 = int(math.floor(allp[:, 1].min())) - pad
        c1 = int(math.ceil(allp[:, 0].max())) + pad
        r1 = int(math.ceil(allp[:, 1].max())) + pad
        m = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        pts = [np.round((p - [c0, r0]) * 16).astype(np.int32) for p in polys]
        cv2.fillPoly(m, pts, 1, lineType=cv2.LINE_8, shift=4)
        if dilate:
            m = cv2.dilate(m, self.kern)
        return m, r0, c0

    def _window(self, m, r0, c0):
        rs, cs = max(r0, 0), max(c0, 0)
        re, ce = min(r0 + m.shape[0], self.h), min(c0 + m.shape[1], self.w)
        if re <= rs or ce <= cs:
            return None
        return (slice(rs, re), slice(cs, ce)), (slice(rs - r0, re - r0), slice(cs - c0, ce - c0))

    def free(self, polys):
        m, r0, c0 = self._mask(polys, True)
        win = self._window(m, r0, c0)
        if win is None:
            return True
        (a, b) = win
        return not np.any(self.occ[a] & m[b])

    def add(self, polys):
        m, r0, c0 = self._mask(polys, False)
        win = self._window(m, r0, c0)
        if win is not None:
            a, b = win
            self.occ[a] |= m[b]


def _inside(polys, w, h, margin):
    allp = np.vstack(polys)
    return (allp[:, 0].min() >= margin and allp[:, 1].min() >= margin
            and allp[:, 0].max() <= w - margin and allp[:, 1].max() <= h - margin)


def _touches_border(poly, w, h):
    """True when the polygon has coverage in the outermost pixel ring or
    extends beyond the frame."""
    return bool(poly[:, 0].min() < 1.0 or poly[:, 1].min() < 1.0
                or poly[:, 0].max() > w - 1.0 or poly[:, 1].max() > h - 1.0)


def _visible_fraction(poly, w, h):
    box = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float64)
    q = _ccw(poly)
    for k in range(4):
        a, b = box[k], box[(k + 1) % 4]
        e = b - a
        n = np.array([e[1], -e[0]])  # outward normal for a CCW (y-down: x-right, y-down box)
        # keep side where n.(x - a) <= 0 relative to box interior
        if n @ (box[(k + 2) % 4] - a) > 0:
            n = -n
        q = _clip_halfplane(q, n, float(n @ a))
        if len(q) < 3:
            return 0.0
    return polygon_area(q) / polygon_area(poly)


# ---------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------

def _obj_colour_patch(obj: _Obj, r0, c0, h, w):
    """Per-pixel colour (h, w, 3) of an object on its patch."""
    col = np.asarray(obj.colour, dtype=np.float32)
    if obj.style == "flat" or obj.frame is None:
        return np.broadcast_to(col, (h, w, 3))
    yy, xx = np.mgrid[r0:r0 + h, c0:c0 + w].astype(np.float64)
    xx += 0.5
    yy += 0.5
    cx, cy, ang, hl, hw = obj.frame
    dx, dy = xx - cx, yy - cy
    ca, sa = math.cos(ang), math.sin(ang)
    u = (dx * ca + dy * sa) / hl
    v = (-dx * sa + dy * ca) / hw
    rho2 = np.minimum(u * u + v * v, 1.0)
    if obj.style == "kernel":
        shade = 1.0 - obj.shading * (1.0 - np.sqrt(1.0 - rho2))
        return (col[None, None, :] * shade[..., None]).astype(np.float32)
    if obj.style == "coin":
        rho = np.sqrt(rho2)
        light = 1.0 + 0.12 * (dx * 0.6 - dy * 0.8) / hl      # lit from top-right
        rim = np.where(rho > 0.88, 1.25, 1.0)
        ring = np.where(np.abs(rho - 0.55) < 0.03, 0.85, 1.0)
        f = light * rim * ring
        return (col[None, None, :] * f[..., None]).astype(np.float32)
    if obj.style == "cap":
        rho = np.sqrt(rho2)
        f = np.where(rho > 0.9, 0.8, 1.0)
        out = col[None, None, :] * f[..., None]
        ring = (np.abs(rho - 0.72) < 0.035)
        out[ring] = np.array([235.0, 232.0, 225.0])
        return out.astype(np.float32)
    if obj.style == "label":
        out = np.broadcast_to(col, (h, w, 3)).copy()
        # dark text bars across the label
        bars = ((np.abs(v) < 0.6) & (np.abs(u) < 0.8)
                & (np.mod((v + 0.6) * 5.0, 1.0) < 0.45)
                & (np.mod(u * 7.3 + 0.3 * np.floor((v + 0.6) * 5.0), 1.0) < 0.8))
        out[bars] = np.array([45.0, 42.0, 40.0])
        return out.astype(np.float32)
    return np.broadcast_to(col, (h, w, 3))


def _composite(img, obj: _Obj, alpha=None):
    H, W = img.shape[:2]
    cov, (r0, c0) = render_coverage(obj.poly)
    ph, pw = cov.shape
    rs, cs = max(r0, 0), max(c0, 0)
    re, ce = min(r0 + ph, H), min(c0 + pw, W)
    if re <= rs or ce <= cs:
        return
    c = cov[rs - r0:re - r0, cs - c0:ce - c0].astype(np.float32)[..., None]
    colp = _obj_colour_patch(obj, rs, cs, re - rs, ce - cs)
    sub = img[rs:re, cs:ce]
    sub *= (1.0 - c)
    sub += colp * c
    if alpha is not None:
        a = alpha[rs:re, cs:ce]
        a *= (1.0 - c[..., 0])
        a += c[..., 0]


def _smooth_noise(rng, h, w, cells, amp):
    lo = rng.normal(0.0, 1.0, (cells, max(2, int(round(cells * w / h)))))
    up = cv2.resize(lo.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    return up * amp


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    return o


def make_photo(*, px_per_mm: float = 14.0, size: tuple[int, int] = (2000, 1500),
               n_kernels: int = 150, length_mm=(6.6, 0.35), width_mm=(2.2, 0.12),
               colour: str = "brown", broken_fraction: float = 0.0,
               broken_keep: str = "random", cluster_fraction: float = 0.0,
               max_overlap_mm: float = 0.1, max_cluster_size: int = 3,
               ref_shape: str | None = "square", ref_mm: float = 15.0,
               strip_width_mm: float = 5.0,
               illumination: float = 0.0, vignetting: float = 0.0,
               noise_sd: float = 0.0, blur_px: float = 0.0,
               jpeg_quality: int | None = None, n_debris: int = 0,
               border_kernels: int = 0, distractors: bool = False,
               shading: float = 0.15, brightness_sd: float = 0.04,
               background_texture: float = 2.0, background="dark",
               shadow: float = 0.0, shadow_angle_deg: float = 45.0,
               shadow_offset_mm: float = 0.3, shadow_blur_mm: float = 0.3,
               min_gap_mm: float = 0.5, wear_fraction=None,
               n_vertices: int = 256, seed: int = 0) -> SynthPhoto:
    """Generate one synthetic photo of rice kernels with exact truth.

    Parameters (lengths in mm unless named ``_px``):

    - ``px_per_mm``: exact scale of the photo; ``size``: ``(W, H)`` pixels.
    - ``n_kernels``: total kernels, including clustered and border ones.
    - ``length_mm``, ``width_mm``: ``(mean, sd)`` of a normal distribution
      truncated at +-3 sd; ``length`` is the kernel's extent along its own
      axis and ``width`` across it, before breaking (see
      :func:`kernel_outline`; truth columns ``length_mm``, ``width_mm``).
    - ``colour``: ``"brown"`` (tan brown rice), ``"white"`` (milled) or an
      RGB tuple.  ``brightness_sd``: per-kernel brightness spread;
      ``shading``: relative darkening from kernel centre to edge.
    - ``wear_fraction``: ``None`` (default) or ``(mean, sd)``: kernels drawn
      from ``length_mm``/``width_mm`` are then worn by Firey's
      Gauss-curvature flow (:func:`wear_kernels`,
      :mod:`ricepsd.synth_wear`), each losing a fraction of its volume (as
      a body of revolution about its long axis) drawn from N(mean, sd)
      truncated at +-3 sd, rescaled so that the photo's kernels together
      lose exactly ``mean`` of their volume.  Adds the truth columns
      ``length0_mm, width0_mm`` (drawn size), ``volume0_mm3`` (drawn
      kernel), ``volume_mm3`` (the rendered outline), ``wear_fraction``
      (removed by wear), ``meta["wear"]`` and ``params["wear_fraction"]``.
    - ``broken_fraction``: fraction of kernels cut by a random chord (after
      wear; with ``wear_fraction`` the drawn and worn kernels do not
      depend on it); ``broken_keep``: ``"larger"``, ``"smaller"`` or
      ``"random"`` piece.
    - ``cluster_fraction``: fraction of kernels placed in touching clusters
      of 2 to ``max_cluster_size`` (default 3; sizes drawn with weights
      1/(s-1)^2, so mostly pairs), each kernel side by side with, end to end
      with or at an angle to one already in the cluster, overlapping by
      0 to ``max_overlap_mm`` (30 % exactly touching).  Free kernels keep at
      least ``min_gap_mm`` from each other and from other objects.
    - ``ref_shape``: ``"square"`` (white paper, side ``ref_mm``),
      ``"strip"`` (white paper ``ref_mm`` x ``strip_width_mm``), ``"disc"``
      (grey metallic coin of diameter ``ref_mm``) or ``None``; random angle
      and position, fully inside the frame.
    - ``illumination``: gain falls linearly from 1 to ``1 - illumination``
      across the frame in a random direction; ``vignetting``: gain
      ``1 - vignetting * (r / r_corner)^2``.
    - ``blur_px``: Gaussian PSF sigma in pixels (applied before noise);
      ``noise_sd``: Gaussian sensor noise sd in grey levels (per channel);
      ``jpeg_quality``: encode/decode through JPEG at that quality.
    - ``n_debris``: bright dust specks, 0.1-0.28 mm across (at least 1.5 px),
      away from everything else; listed in ``meta["debris"]``.
    - ``border_kernels``: that many kernels cut by the image border (flag
      ``touches_border``; their truth is the whole kernel, with
      ``visible_fraction`` the part inside the frame).  All other objects
      stay at least ``min_gap_mm`` + 2 px inside the frame, so exactly these
      kernels touch the border.
    - ``distractors``: add a coin (not when ``ref_shape == "disc"``), a red
      bottle cap with a ring, and a cream label with dark text bars
      (``meta["distractors"]``).
    - ``background``: ``"dark"`` (default), ``"black_cloth"``,
      ``"blue_paper"`` or an RGB tuple; ``background_texture``: amplitude
      (grey levels) of its low-frequency unevenness.
    - ``shadow``: strength (0-1) of a soft shadow every object casts on the
      background, ``shadow_offset_mm`` towards ``shadow_angle_deg`` (image
      frame, y down), blurred by ``shadow_blur_mm``.
    - ``seed``: every random stream derives from it; kernel sizes and shapes
      do not change when only degradations are changed.

    ``truth`` columns (pixel units use the convention of the module
    docstring): ``kernel_id, x_px, y_px`` (centroid), ``major_px,
    minor_px`` (equal-second-moment ellipse), ``feret_px, min_feret_px,
    area_px2``, the same in mm, ``angle_deg``, ``broken``, ``cluster_id``
    (-1 if free), ``touches_border``, plus ``major_ij_*``/``minor_ij_*``
    (ImageJ's area-equalised ellipse), ``feret_angle_deg, perimeter_px,
    solidity, length_mm, width_mm`` (the kernel's extent along / across its
    own axis, after wear, before breaking), ``visible_fraction``; with
    ``wear_fraction`` also the columns listed there.
    """
    params = dict(px_per_mm=px_per_mm, size=list(size), n_kernels=n_kernels,
                  length_mm=list(np.atleast_1d(length_mm)), width_mm=list(np.atleast_1d(width_mm)),
                  colour=colour, broken_fraction=broken_fraction, broken_keep=broken_keep,
                  cluster_fraction=cluster_fraction, max_overlap_mm=max_overlap_mm,
                  max_cluster_size=max_cluster_size,
                  ref_shape=ref_shape, ref_mm=ref_mm, strip_width_mm=strip_width_mm,
                  illumination=illumination, vignetting=vignetting, noise_sd=noise_sd,
                  blur_px=blur_px, jpeg_quality=jpeg_quality, n_debris=n_debris,
                  border_kernels=border_kernels, distractors=distractors, shading=shading,
                  brightness_sd=brightness_sd, background_texture=background_texture,
                  background=background if isinstance(background, str) else list(background),
                  shadow=shadow, shadow_angle_deg=shadow_angle_deg,
                  shadow_offset_mm=shadow_offset_mm, shadow_blur_mm=shadow_blur_mm,
                  min_gap_mm=min_gap_mm, n_vertices=n_vertices, seed=seed)
    if wear_fraction is not None:
        params["wear_fraction"] = [float(v) for v in np.atleast_1d(wear_fraction)]
    if px_per_mm <= 0:
        raise ValueError("px_per_mm must be positive")
    if ref_shape not in ("square", "strip", "disc", None):
        raise ValueError("ref_shape must be 'square', 'strip', 'disc' or None")
    if ref_shape is not None and not ref_mm > 0:
        raise ValueError("ref_mm must be positive")
    W, H = int(size[0]), int(size[1])
    n_kernels = int(n_kernels)
    border_kernels = int(border_kernels)
    if border_kernels > n_kernels:
        raise ValueError("border_kernels exceeds n_kernels")
    ppm = float(px_per_mm)
    names = ["sizes", "shapes", "broken", "clusters", "place", "ref", "distract",
             "debris", "look", "light", "noise", "background", "wear"]
    rngs = dict(zip(names, (np.random.default_rng(s)
                            for s in np.random.SeedSequence(seed).spawn(len(names)))))

    if isinstance(background, str):
        if background not in BACKGROUNDS:
            raise ValueError(f"background must be one of {sorted(BACKGROUNDS)} or an RGB tuple")
        bg_col = np.array(BACKGROUNDS[background], dtype=np.float64)
    else:
        bg_col = np.asarray(background, dtype=np.float64)
    if isinstance(colour, str):
        if colour not in ("brown", "white"):
            raise ValueError("colour must be 'brown', 'white' or an RGB tuple")
        base_col = np.array(COLOURS[colour])
    else:
        base_col = np.asarray(colour, dtype=np.float64)

    # --- kernels in their own frames (mm) ---------------------------------
    Ls = _draw_size(rngs["sizes"], length_mm, n_kernels)
    Ws = _draw_size(rngs["sizes"], width_mm, n_kernels)
    Ws = np.minimum(Ws, 0.9 * Ls)
    is_broken = rngs["broken"].random(n_kernels) < broken_fraction
    local = []
    wear = None
    if wear_fraction is None:
        for k in range(n_kernels):
            local.append(_make_kernel_local(rngs["shapes"], Ls[k], Ws[k], bool(is_broken[k]),
                                            broken_keep, n_vertices))
        Lt, Wt = Ls, Ws
    else:
        # outlines, wear fractions and worn outlines do not depend on
        # broken_fraction: the chords come from the wear stream, after the
        # fractions
        drawn = [kernel_outline(Ls[k], Ws[k], n_vertices=n_vertices, rng=rngs["shapes"])
                 for k in range(n_kernels)]
        worn, wear = wear_kernels(drawn, wear_fraction, rngs["wear"], n_vertices=n_vertices)
        Lt = np.array([np.ptp(p[:, 0]) for p in worn])
        Wt = np.array([np.ptp(p[:, 1]) for p in worn])
        axes = [kernel_axis(p)[:2] for p in drawn]
        vol = wear["volume"].copy()
        for k in range(n_kernels):
            p = worn[k]
            if is_broken[k]:
                p = break_outline(p, rngs["wear"], keep=broken_keep)
                vol[k] = revolved_volume(p, axes[k])
            local.append(p)

    gap_px = max(min_gap_mm * ppm, 3.0)
    margin = gap_px + 2.0
    placer = _Placer(H, W, gap_px)
    rp = rngs["place"]
    objs: list[_Obj] = []
    meta: dict[str, Any] = {"px_per_mm": ppm, "mm_per_px": 1.0 / ppm, "ref_shape": ref_shape,
                            "ref_mm": ref_mm if ref_shape else None, "seed": seed,
                            "size": [W, H], "coordinate_convention":
                            "x right (columns), y down (rows); pixel (row i, col j) "
                            "covers [j, j+1] x [i, i+1], centre (j+0.5, i+0.5)",
                            "params": params}

    def place_big(polys_fn, what, rng):
        for _ in range(2000):
            ang = rng.uniform(0, 2 * np.pi)
            c = np.array([rng.uniform(0, W), rng.uniform(0, H)])
            polys = polys_fn(ang, c)
            if _inside(polys, W, H, margin + 2 * ppm) and placer.free(polys):
                placer.add(polys)
                return ang, c, polys
        raise ValueError(f"could not place the {what}; enlarge size or lower n_kernels")

    # --- reference object ---------------------------------------------------
    if ref_shape is not None:
        rr = rngs["ref"]
        if ref_shape == "square":
            ang, c, polys = place_big(lambda a, c: [rectangle_polygon(ref_mm * ppm, ref_mm * ppm,
                                                                      angle=a, center=c)], "reference", rr)
            objs.append(_Obj("ref", polys[0], COLOURS["paper"]))
            meta["ref"] = {"shape": "square", "center_px": c, "corners_px": polys[0],
                           "side_px": ref_mm * ppm, "angle_deg": math.degrees(-ang) % 90.0}
        elif ref_shape == "strip":
            ang, c, polys = place_big(lambda a, c: [rectangle_polygon(ref_mm * ppm, strip_width_mm * ppm,
                                                                      angle=a, center=c)], "reference", rr)
            objs.append(_Obj("ref", polys[0], COLOURS["paper"]))
            meta["ref"] = {"shape": "strip", "center_px": c, "corners_px": polys[0],
                           "length_px": ref_mm * ppm, "width_px": strip_width_mm * ppm,
                           "width_mm": strip_width_mm, "angle_deg": math.degrees(-ang) % 180.0}
        else:
            r = 0.5 * ref_mm * ppm
            nv = max(256, int(2 * np.pi * r / 2))
            ang, c, polys = place_big(lambda a, c: [ellipse_polygon(r, r, nv, angle=a, center=c)],
                                      "reference", rr)
            objs.append(_Obj("ref", polys[0], COLOURS["coin"], frame=(c[0], c[1], 0.0, r, r),
                             style="coin"))
            meta["ref"] = {"shape": "disc", "center_px": c, "diameter_px": ref_mm * ppm,
                           "n_vertices": nv}

    # --- distractors --------------------------------------------------------
    meta["distractors"] = []
    if distractors:
        rd = rngs["distract"]
        items = []
        if ref_shape != "disc":
            items.append(("coin", 22.0, None))
        items += [("bottle_cap", 30.0, None), ("label", 30.0, 16.0)]
        for kind, a_mm, b_mm in items:
            if kind == "label":
                fn = (lambda a, c, a_mm=a_mm, b_mm=b_mm:
                      [rectangle_polygon(a_mm * ppm, b_mm * ppm, angle=a, center=c)])
            else:
                r = 0.5 * a_mm * ppm
                fn = lambda a, c, r=r: [ellipse_polygon(r, r, max(256, int(np.pi * r)), angle=a, center=c)]
            ang, c, polys = place_big(fn, kind, rd)
            if kind == "label":
                obj = _Obj("distractor", polys[0], COLOURS["label"],
                           frame=(c[0], c[1], ang, 0.5 * a_mm * ppm, 0.5 * b_mm * ppm), style="label")
                desc = {"type": kind, "center_px": c, "length_mm": a_mm, "width_mm": b_mm,
                        "angle_deg": math.degrees(-ang) % 180.0, "corners_px": polys[0]}
            else:
                r = 0.5 * a_mm * ppm
                style = "coin" if kind == "coin" else "cap"
                colr = COLOURS["distractor_coin"] if kind == "coin" else COLOURS["cap"]
                obj = _Obj("distractor", polys[0], colr, frame=(c[0], c[1], 0.0, r, r), style=style)
                desc = {"type": kind, "center_px": c, "diameter_mm": a_mm}
            objs.append(obj)
            meta["distractors"].append(desc)

    # --- kernels --------------------------------------------------------------
    n_border = border_kernels
    n_clustered = int(round(cluster_fraction * n_kernels))
    n_clustered = min(n_clustered, n_kernels - n_border)
    if n_clustered == 1:
        n_clustered = 2 if n_kernels - n_border >= 2 else 0
    maxc = int(max_cluster_size)
    if maxc < 2:
        raise ValueError("max_cluster_size must be at least 2")
    if maxc == 2 and n_clustered % 2:
        n_clustered -= 1
    order = np.arange(n_kernels)
    # cluster sizes 2..max_cluster_size, weights 1/(s-1)^2 (mostly pairs)
    rc = rngs["clusters"]
    allowed = np.arange(2, maxc + 1)
    wts = 1.0 / (allowed - 1.0) ** 2
    wts /= wts.sum()
    groups = []
    remaining = n_clustered
    while remaining > 0:
        s = int(rc.choice(allowed, p=wts))
        if s >= remaining:
            s = remaining
        elif remaining - s == 1:
            s = s + 1 if s + 1 <= maxc else s - 1
        groups.append(s)
        remaining -= s
    kernel_records = [None] * n_kernels        # (poly_px, angle, centre_px, cluster_id)
    idx = 0
    clusters_meta = []
    # clusters first (they are the hardest to fit)
    for gid, gsize in enumerate(groups):
        ids = list(order[idx:idx + gsize])
        idx += gsize
        members = [(local[i], Lt[i], Wt[i]) for i in ids]
        group, contacts = _build_cluster(rc, members, max_overlap_mm)
        for _ in range(2000):
            phi = rp.uniform(0, 2 * np.pi)
            c = np.array([rp.uniform(0, W), rp.uniform(0, H)])
            polys = [_transform(g[0], phi, c / ppm, 1.0) * ppm for g in group]
            if _inside(polys, W, H, margin) and placer.free(polys):
                placer.add(polys)
                break
        else:
            raise ValueError("could not place a touching cluster; enlarge size or lower n_kernels")
        for (gp, gang, gc), kid, poly in zip(group, ids, polys):
            centre = (_rot(phi) @ gc) * ppm + c
            kernel_records[kid] = (poly, gang + phi, centre, gid)
        clusters_meta.append({"cluster_id": gid, "kernel_ids": [int(i) for i in ids],
                              "contacts": [{"a": int(ids[ct["a"]]), "b": int(ids[ct["b"]]),
                                            "mode": ct["mode"], "overlap_mm": ct["overlap_mm"]}
                                           for ct in contacts]})
    # border kernels
    for _k in range(n_border):
        kid = int(order[idx])
        idx += 1
        for _ in range(5000):
            ang = rp.uniform(0, 2 * np.pi)
            side = int(rp.integers(0, 4))
            L = Lt[kid] * ppm
            off = rp.uniform(-0.3, 0.3) * L
            if side == 0:
                c = np.array([off, rp.uniform(L, H - L)])
            elif side == 1:
                c = np.array([W - off, rp.uniform(L, H - L)])
            elif side == 2:
                c = np.array([rp.uniform(L, W - L), off])
            else:
                c = np.array([rp.uniform(L, W - L), H - off])
            poly = _transform(local[kid], ang, c / ppm) * ppm
            if not _touches_border(poly, W, H):
                continue
            vf = _visible_fraction(poly, W, H)
            if vf < 0.2 or vf > 0.98:
                continue
            if placer.free([poly]):
                placer.add([poly])
                kernel_records[kid] = (poly, ang, c, -1)
                break
        else:
            raise ValueError("could not place a border kernel")
    # free kernels
    for kid in order[idx:]:
        kid = int(kid)
        for _ in range(2000):
            ang = rp.uniform(0, 2 * np.pi)
            c = np.array([rp.uniform(0, W), rp.uniform(0, H)])
            poly = _transform(local[kid], ang, c / ppm) * ppm
            if _inside([poly], W, H, margin) and placer.free([poly]):
                placer.add([poly])
                kernel_records[kid] = (poly, ang, c, -1)
                break
        else:
            raise ValueError(f"could not place kernel {kid} of {n_kernels}; "
                             "enlarge size, lower n_kernels or min_gap_mm")

    # kernel appearance
    rl = rngs["look"]
    rows = []
    for kid in range(n_kernels):
        poly, ang, centre, gid = kernel_records[kid]
        bright = float(np.clip(rl.normal(1.0, brightness_sd), 0.75, 1.2))
        tint = rl.normal(0.0, 0.006 if colour != "brown" else 0.02, 3)
        col = tuple(np.clip(base_col * bright * (1.0 + tint), 0, 255))
        objs.append(_Obj("kernel", poly, col,
                         frame=(centre[0], centre[1], ang, 0.5 * Lt[kid] * ppm, 0.5 * Wt[kid] * ppm),
                         shading=shading, style="kernel"))
        tr = polygon_truth(poly)
        tb = _touches_border(poly, W, H)
        row = {
            "kernel_id": kid, "x_px": tr["cx"], "y_px": tr["cy"],
            "major_px": tr["major"], "minor_px": tr["minor"], "feret_px": tr["feret"],
            "min_feret_px": tr["min_feret"], "area_px2": tr["area"],
            "major_mm": tr["major"] / ppm, "minor_mm": tr["minor"] / ppm,
            "feret_mm": tr["feret"] / ppm, "min_feret_mm": tr["min_feret"] / ppm,
            "area_mm2": tr["area"] / ppm ** 2, "angle_deg": tr["angle_deg"],
            "broken": bool(is_broken[kid]), "cluster_id": int(gid), "touches_border": tb,
            "major_ij_px": tr["major_ij"], "minor_ij_px": tr["minor_ij"],
            "major_ij_mm": tr["major_ij"] / ppm, "minor_ij_mm": tr["minor_ij"] / ppm,
            "feret_angle_deg": tr["feret_angle_deg"], "perimeter_px": tr["perimeter"],
            "solidity": tr["solidity"], "length_mm": float(Lt[kid]), "width_mm": float(Wt[kid]),
            "visible_fraction": _visible_fraction(poly, W, H) if tb else 1.0,
        }
        if wear is not None:
            row.update(length0_mm=float(Ls[kid]), width0_mm=float(Ws[kid]),
                       volume0_mm3=float(wear["volume0"][kid]), volume_mm3=float(vol[kid]),
                       wear_fraction=float(wear["fraction"][kid]))
        rows.append(row)
    truth = pd.DataFrame(rows, columns=_TRUTH_COLUMNS + (_WEAR_COLUMNS if wear is not None else []))

    # --- debris ---------------------------------------------------------------
    rdb = rngs["debris"]
    debris = []
    for _k in range(int(n_debris)):
        for _ in range(5000):
            dmm = rdb.uniform(max(0.10, 1.5 / ppm), max(0.28, 1.6 / ppm))
            r = 0.5 * dmm * ppm
            nv = int(rdb.integers(7, 13))
            t = np.sort(rdb.uniform(0, 2 * np.pi, nv))
            rad = r * rdb.uniform(0.75, 1.15, nv)
            c = np.array([rdb.uniform(0, W), rdb.uniform(0, H)])
            poly = c + np.column_stack([rad * np.cos(t), rad * np.sin(t)])
            if _inside([poly], W, H, margin) and placer.free([poly]):
                placer.add([poly])
                break
        else:
            raise ValueError("could not place debris")
        b = rdb.uniform(0.85, 1.0)
        objs.append(_Obj("debris", _ccw(poly), tuple(np.array(COLOURS["dust"]) * b)))
        tr = polygon_truth(poly)
        debris.append({"x_px": tr["cx"], "y_px": tr["cy"], "area_px2": tr["area"],
                       "feret_mm": tr["feret"] / ppm})
    meta["n_debris"] = len(debris)
    meta["debris"] = debris
    meta["clusters"] = clusters_meta
    meta["n_kernels"] = n_kernels
    meta["n_border"] = int(truth["touches_border"].sum())
    meta["n_clustered"] = int((truth["cluster_id"] >= 0).sum())
    meta["n_broken"] = int(truth["broken"].sum())
    if wear is not None:
        meta["wear"] = {
            "process": "Firey (1974) Gauss-curvature flow v = c K of the kernel as a body "
                       "of revolution about its long axis",
            "volume_definition": "pi * integral |rho| dA over the outline (mean of its two "
                                 "halves revolved), rho = distance from the kernel's longest "
                                 "chord before wear",
            "wear_fraction": [float(v) for v in np.atleast_1d(wear_fraction)],
            "removed_volume_fraction": wear["removed_fraction"],
            "volume0_mm3": float(wear["volume0"].sum()),
            "volume_worn_mm3": float(wear["volume"].sum()),
        }

    # --- image formation ----------------------------------------------------------
    rb = rngs["background"]
    img = np.empty((H, W, 3), dtype=np.float32)
    img[:] = bg_col.astype(np.float32)
    if background_texture > 0:
        tex = _smooth_noise(rb, H, W, 12, background_texture) \
            + _smooth_noise(rb, H, W, max(12, H // 20), 0.6 * background_texture)
        if background == "black_cloth":      # fine weave
            tex = tex + rb.normal(0.0, 0.5 * background_texture, (H, W)).astype(np.float32)
            tex = cv2.GaussianBlur(tex, (0, 0), 0.8)
        img += tex[..., None] * (bg_col / max(bg_col.mean(), 1.0) if bg_col.mean() > 40 else 1.0)
    bg_img = img.copy() if shadow > 0 else None
    alpha = np.zeros((H, W), dtype=np.float32) if shadow > 0 else None
    for obj in objs:
        _composite(img, obj, alpha)
    if shadow > 0:
        # soft shadow cast away from the light: the union of all objects,
        # shifted and blurred, darkens the background that is still visible
        sdir = math.radians(shadow_angle_deg)
        off = shadow_offset_mm * ppm
        M = np.float32([[1, 0, off * math.cos(sdir)], [0, 1, off * math.sin(sdir)]])
        sh = cv2.warpAffine(alpha, M, (W, H), flags=cv2.INTER_LINEAR, borderValue=0)
        sh = cv2.GaussianBlur(sh, (0, 0), max(0.5, shadow_blur_mm * ppm))
        img -= (shadow * sh * (1.0 - alpha))[..., None] * bg_img
    rli = rngs["light"]
    if illumination > 0 or vignetting > 0:
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        xx += 0.5
        yy += 0.5
        cx, cy = W / 2.0, H / 2.0
        rmax = math.hypot(cx, cy)
        gain = np.ones((H, W), dtype=np.float32)
        phi = rli.uniform(0, 2 * np.pi)
        meta["illumination_direction_deg"] = math.degrees(phi)
        if illumination > 0:
            proj = ((xx - cx) * math.cos(phi) + (yy - cy) * math.sin(phi)) / rmax
            gain *= 1.0 - illumination * (0.5 + 0.5 * proj)
        if vignetting > 0:
            r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / rmax ** 2
            gain *= 1.0 - vignetting * r2
        img *= gain[..., None]
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), sigmaX=float(blur_px), sigmaY=float(blur_px),
                               borderType=cv2.BORDER_REFLECT)
    if noise_sd > 0:
        img += rngs["noise"].normal(0.0, noise_sd, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                               [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        jpeg_bytes = buf.tobytes()
    else:
        jpeg_bytes = None
    return SynthPhoto(image=out, truth=truth, meta=_jsonable(meta),
                      polygons=[kernel_records[k][0] for k in range(n_kernels)],
                      jpeg_bytes=jpeg_bytes)


def kernel_labels(photo: SynthPhoto, threshold: float = 0.5) -> np.ndarray:
    """Ideal label image: ``kernel_id + 1`` where a kernel covers at least
    ``threshold`` of a pixel, 0 elsewhere (in overlaps the kernel drawn
    later, i.e. on top, wins, as in the photo)."""
    H, W = photo.image.shape[:2]
    lab = np.zeros((H, W), dtype=np.int32)
    for kid, poly in enumerate(photo.polygons):
        cov, (r0, c0) = render_coverage(poly)
        ph, pw = cov.shape
        rs, cs = max(r0, 0), max(c0, 0)
        re, ce = min(r0 + ph, H), min(c0 + pw, W)
        if re <= rs or ce <= cs:
            continue
        m = cov[rs - r0:re - r0, cs - c0:ce - c0] >= threshold
        lab[rs:re, cs:ce][m] = kid + 1
    return lab


# ---------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------

def _sidecars(path: Path) -> tuple[Path, Path]:
    path = Path(path)
    return path.with_suffix(".truth.csv"), path.with_suffix(".meta.json")


# EXIF orientation -> how the stored pixels are made from the upright image
# (the inverse of what a viewer applies); see the EXIF 2.3 standard, tag 0x0112.
_EXIF_STORE = {
    1: lambda a: a,
    2: lambda a: a[:, ::-1],
    3: lambda a: a[::-1, ::-1],
    4: lambda a: a[::-1, :],
    5: lambda a: np.transpose(a, (1, 0, 2)),
    6: lambda a: np.rot90(a, 1),        # viewer rotates 90 deg clockwise
    7: lambda a: np.rot90(a, -1)[::-1, :],
    8: lambda a: np.rot90(a, -1),       # viewer rotates 90 deg counter-clockwise
}


def write_photo(photo: SynthPhoto, path, *, jpeg_quality: int = 92,
                polygons: bool = False, exif_orientation: int | None = None) -> Path:
    """Write the image (format by extension: .jpg/.jpeg/.png/.tif/.bmp) and
    ``<stem>.truth.csv`` and ``<stem>.meta.json`` next to it; with
    ``polygons=True`` also ``<stem>.polygons.npz`` (``k<kernel_id>`` arrays).

    When the photo was made with ``jpeg_quality`` and is written as JPEG,
    the very bytes made then are written, so the file decodes to exactly
    ``photo.image``; otherwise a JPEG is encoded at ``jpeg_quality``.

    ``exif_orientation`` (1-8, JPEG only) stores the pixels as a phone held
    sideways would, with that EXIF Orientation tag, so that a reader that
    honours EXIF sees ``photo.image`` and the truth applies in that upright
    frame (the pixels are re-encoded at the photo's or ``jpeg_quality``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ext = path.suffix.lower()
    if exif_orientation is not None:
        if ext not in (".jpg", ".jpeg"):
            raise ValueError("exif_orientation needs a .jpg/.jpeg path")
        if int(exif_orientation) not in _EXIF_STORE:
            raise ValueError("exif_orientation must be 1..8")
        from PIL import Image
        stored = np.ascontiguousarray(_EXIF_STORE[int(exif_orientation)](photo.image))
        exif = Image.Exif()
        exif[0x0112] = int(exif_orientation)
        q = photo.meta.get("params", {}).get("jpeg_quality") or jpeg_quality
        Image.fromarray(stored).save(path, quality=int(q), exif=exif.tobytes())
        photo = SynthPhoto(photo.image, photo.truth,
                           dict(photo.meta, exif_orientation=int(exif_orientation),
                                stored_size=[stored.shape[1], stored.shape[0]]),
                           photo.polygons)
    elif ext in (".jpg", ".jpeg") and photo.jpeg_bytes is not None:
        path.write_bytes(photo.jpeg_bytes)
    else:
        params: list[int] = []
        if ext in (".jpg", ".jpeg"):
            params = [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)]
        if not cv2.imwrite(str(path), cv2.cvtColor(photo.image, cv2.COLOR_RGB2BGR), params):
            raise OSError(f"could not write {path}")
    tpath, mpath = _sidecars(path)
    photo.truth.to_csv(tpath, index=False, float_format="%.6f")
    with open(mpath, "w") as f:
        json.dump(photo.meta, f, indent=1)
    if polygons:
        np.savez_compressed(path.with_suffix(".polygons.npz"),
                            **{f"k{k}": p for k, p in enumerate(photo.polygons)})
    return path


def read_truth(image_path) -> tuple[pd.DataFrame, dict]:
    """Load the truth table and meta written by :func:`write_photo`."""
    tpath, mpath = _sidecars(Path(image_path))
    truth = pd.read_csv(tpath)
    with open(mpath) as f:
        meta = json.load(f)
    return truth, meta


# ---------------------------------------------------------------------------
# The shipped sample set
# ---------------------------------------------------------------------------

SAMPLE_SEED = 20240601

# The shipped experiment: 120 g of brown rice milled 60 s, 8 % of the mass
# removed (the seed paper's milling degree).  Per kernel the removed volume
# fraction has a 25 % coefficient of variation (an assumption: kernels
# spend unequal times in the abrasive zone); the photo's total is the mean.
SAMPLE_WEAR_FRACTION = (0.08, 0.02)
# share of broken kernels in the after set of ``after_process="broken"``
SAMPLE_BROKEN_FRACTION = 0.25
AFTER_PROCESSES = ("worn", "broken")


def sample_set_specs(after_process: str = "worn") -> list[tuple[str, str, dict]]:
    """(subfolder, file name, make_photo kwargs) of the shipped sample set.

    before: brown rice, length N(6.6, 0.35) mm, width N(2.2, 0.12) mm.
    after: milled white rice, kernels drawn from the same distribution
    (seeds of their own), then worn by Firey's Gauss-curvature flow with
    ``wear_fraction=SAMPLE_WEAR_FRACTION`` (8 % of the volume removed in
    each photo, N(0.08, 0.02) per kernel).  ``after_process="broken"``
    (not shipped) also breaks ``SAMPLE_BROKEN_FRACTION`` (25 %) of the worn
    kernels by a random chord (a random piece kept).  Three photos each,
    2400 x 1800 px, 14-18 px/mm, 150-170 kernels, a rotated 15 mm paper
    square, uneven light, vignetting, noise, slight blur, a few touching
    pairs/triples, a few dust specks, JPEG quality 88."""
    if after_process not in AFTER_PROCESSES:
        raise ValueError(f"after_process must be one of {', '.join(AFTER_PROCESSES)}")
    common = dict(size=(2400, 1800), ref_shape="square", ref_mm=15.0,
                  illumination=0.25, vignetting=0.15, noise_sd=2.5, blur_px=0.7,
                  jpeg_quality=88, cluster_fraction=0.06, n_debris=6, border_kernels=2,
                  length_mm=(6.6, 0.35), width_mm=(2.2, 0.12))
    after = dict(colour="white", wear_fraction=SAMPLE_WEAR_FRACTION)
    if after_process == "broken":
        after["broken_fraction"] = SAMPLE_BROKEN_FRACTION
    shots = [(16.0, 170), (14.0, 160), (18.0, 150)]
    specs = []
    for sub, extra, off in (("before", dict(colour="brown"), 0), ("after", after, 100)):
        for k, (ppm, n) in enumerate(shots):
            kw = dict(common, px_per_mm=ppm, n_kernels=n, seed=SAMPLE_SEED + off + k, **extra)
            specs.append((sub, f"{sub}_{k + 1}.jpg", kw))
    return specs


def hard_case_specs() -> dict[str, dict]:
    """``make_photo`` keyword sets for the cases issue 2 asks the measuring
    side to handle (for benchmarks and tests; each has its own seed)."""
    real = dict(illumination=0.3, vignetting=0.2, noise_sd=3.0, blur_px=0.8, jpeg_quality=85)
    base = dict(size=(2000, 1500), n_kernels=150, **real)
    return {
        "separated_14ppm": dict(base, px_per_mm=14.0, seed=101),
        "separated_12ppm_white": dict(base, px_per_mm=12.0, colour="white", seed=102),
        "low_res_7ppm": dict(base, px_per_mm=7.0, size=(1200, 900), n_kernels=120, seed=103),
        "clusters": dict(base, px_per_mm=14.0, cluster_fraction=0.5, seed=104),
        "clusters_7ppm": dict(base, px_per_mm=7.0, size=(1200, 900), n_kernels=120,
                              cluster_fraction=0.5, seed=105),
        "broken": dict(base, px_per_mm=14.0, broken_fraction=0.3, colour="white", seed=106),
        "debris_border": dict(base, px_per_mm=14.0, n_debris=20, border_kernels=8, seed=107),
        "distractors": dict(base, px_per_mm=10.0, n_kernels=120, distractors=True, seed=108),
        "ref_strip": dict(base, px_per_mm=14.0, ref_shape="strip", ref_mm=50.0,
                          strip_width_mm=8.0, seed=109),
        "ref_disc": dict(base, px_per_mm=14.0, ref_shape="disc", ref_mm=24.0, seed=110),
        "no_ref": dict(base, px_per_mm=14.0, ref_shape=None, seed=111),
        "blue_paper_shadow": dict(base, px_per_mm=14.0, colour="white", background="blue_paper",
                                  shadow=0.5, illumination=0.5, broken_fraction=0.2,
                                  cluster_fraction=0.1, ref_shape=None, seed=112),
        "clean_20ppm": dict(size=(2000, 1500), n_kernels=150, px_per_mm=20.0, shading=0.0,
                            brightness_sd=0.0, background_texture=0.0, seed=113),
        "speed_12mp": dict(real, size=(4000, 3000), px_per_mm=20.0, n_kernels=300,
                           cluster_fraction=0.1, seed=114),
    }


def make_sample_set(out, after_process: str = "worn") -> list[Path]:
    """Write the sample set under ``out`` (before/, after/):
    ``after_process="worn"`` is the shipped set, ``"broken"`` the same with
    a quarter of the after kernels broken (see :func:`sample_set_specs`)."""
    out = Path(out)
    paths = []
    for sub, name, kw in sample_set_specs(after_process):
        photo = make_photo(**kw)
        paths.append(write_photo(photo, out / sub / name))
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ricepsd.synth",
                                 description="synthetic rice photos with exact truth")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("samples", help="regenerate the shipped sample set")
    s.add_argument("--out", default="sample_images")
    s.add_argument("--after-process", default="worn", choices=AFTER_PROCESSES,
                   help="worn: the shipped set (kernels worn by 8 %% of their volume); "
                        "broken: the same, with 25 %% of the after kernels broken")
    p = sub.add_parser("photo", help="make one photo")
    p.add_argument("path")
    p.add_argument("--px-per-mm", type=float, default=14.0)
    p.add_argument("--size", type=int, nargs=2, default=(2000, 1500), metavar=("W", "H"))
    p.add_argument("--n-kernels", type=int, default=150)
    p.add_argument("--length-mm", type=float, nargs=2, default=(6.6, 0.35))
    p.add_argument("--width-mm", type=float, nargs=2, default=(2.2, 0.12))
    p.add_argument("--colour", default="brown", choices=["brown", "white"])
    p.add_argument("--broken-fraction", type=float, default=0.0)
    p.add_argument("--wear-fraction", type=float, nargs=2, default=None, metavar=("MEAN", "SD"),
                   help="wear the kernels by this volume fraction (Firey's flow)")
    p.add_argument("--cluster-fraction", type=float, default=0.0)
    p.add_argument("--ref-shape", default="square", choices=["square", "strip", "disc", "none"])
    p.add_argument("--ref-mm", type=float, default=15.0)
    p.add_argument("--illumination", type=float, default=0.0)
    p.add_argument("--vignetting", type=float, default=0.0)
    p.add_argument("--noise-sd", type=float, default=0.0)
    p.add_argument("--blur-px", type=float, default=0.0)
    p.add_argument("--jpeg-quality", type=int, default=None)
    p.add_argument("--n-debris", type=int, default=0)
    p.add_argument("--border-kernels", type=int, default=0)
    p.add_argument("--distractors", action="store_true")
    p.add_argument("--broken-keep", default="random", choices=["larger", "smaller", "random"])
    p.add_argument("--max-cluster-size", type=int, default=3)
    p.add_argument("--strip-width-mm", type=float, default=5.0)
    p.add_argument("--background", default="dark", choices=sorted(BACKGROUNDS))
    p.add_argument("--shadow", type=float, default=0.0)
    p.add_argument("--shading", type=float, default=0.15)
    p.add_argument("--exif-orientation", type=int, default=None, choices=range(1, 9))
    p.add_argument("--polygons", action="store_true", help="also write <stem>.polygons.npz")
    p.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.cmd == "samples":
        for path in make_sample_set(a.out, a.after_process):
            print(path)
        return 0
    photo = make_photo(px_per_mm=a.px_per_mm, size=tuple(a.size), n_kernels=a.n_kernels,
                       length_mm=tuple(a.length_mm), width_mm=tuple(a.width_mm),
                       colour=a.colour, broken_fraction=a.broken_fraction,
                       cluster_fraction=a.cluster_fraction,
                       ref_shape=None if a.ref_shape == "none" else a.ref_shape,
                       ref_mm=a.ref_mm, illumination=a.illumination, vignetting=a.vignetting,
                       noise_sd=a.noise_sd, blur_px=a.blur_px, jpeg_quality=a.jpeg_quality,
                       n_debris=a.n_debris, border_kernels=a.border_kernels,
                       distractors=a.distractors, broken_keep=a.broken_keep,
                       max_cluster_size=a.max_cluster_size, strip_width_mm=a.strip_width_mm,
                       background=a.background, shadow=a.shadow, shading=a.shading,
                       wear_fraction=None if a.wear_fraction is None else tuple(a.wear_fraction),
                       seed=a.seed)
    print(write_photo(photo, a.path, exif_orientation=a.exif_orientation,
                      polygons=a.polygons))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
