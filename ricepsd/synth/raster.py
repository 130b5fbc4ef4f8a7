"""Exact-coverage rasteriser and compositing of the scene's objects.

Each polygon's coverage of every pixel is computed analytically (signed-area
accumulation, as in font rasterisers), so the summed coverage equals the
polygon area to rounding error, and object colours are blended with what lies
under them in proportion to coverage.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .shapes import as_poly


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
    p = as_poly(poly)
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
    p = as_poly(poly)
    c0 = int(math.floor(p[:, 0].min())) - pad
    r0 = int(math.floor(p[:, 1].min())) - pad
    c1 = int(math.ceil(p[:, 0].max())) + pad
    r1 = int(math.ceil(p[:, 1].max())) + pad
    xs = np.ascontiguousarray(p[:, 0] - c0)
    ys = np.ascontiguousarray(p[:, 1] - r0)
    cov = _coverage_kernel(xs, ys, r1 - r0, c1 - c0)
    return cov, (r0, c0)


@dataclass
class SceneObject:
    kind: str                       # kernel, ref, debris, distractor
    poly: np.ndarray                # pixel coordinates
    colour: tuple[float, float, float]
    frame: tuple[float, float, float, float, float] | None = None
    # (cx, cy, angle, half_length, half_width) in px for shading
    shading: float = 0.0
    style: str = "flat"
    info: dict = field(default_factory=dict)


def _obj_colour_patch(obj: SceneObject, r0, c0, h, w):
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


def composite(img, obj: SceneObject, alpha=None):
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


