"""Per-object geometry from a grey image and a label mask, sub-pixel or pixel.

Sub-pixel mode (the default) traces the object's outline at the half-way
level between the local background and the object's own brightness at its
edge (measured just inside it, corrected for the rim's darkening; marching
squares on the grey values), then computes area, centroid,
second moments and calipers from that polygon.  A blurred or anti-aliased edge
therefore contributes the fraction of the pixel that the object really
covers, instead of all or nothing as with a thresholded mask.

Pixel mode reproduces ImageJ's Analyze Particles on the mask: moments of the
pixel squares (each pixel adds 1/12 px^2 to the second moments) and calipers
over the pixel corners; its outline is the traced pixel outline (ImageJ's,
whole-pixel corners), whose area is the pixel count.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from skimage.measure import find_contours

from .geometry import convex_hull, ellipse_imagej, hull_feret, mask_outline, polygon_area, polygon_moments

_K3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))


@dataclass
class Outline:
    x: float           # centroid, px (ImageJ frame: pixel centres at +0.5)
    y: float
    area: float        # px^2
    major: float       # px, ImageJ Fit Ellipse (area-equalised)
    minor: float
    angle: float       # deg
    feret: float       # px, maximum caliper
    min_feret: float
    solidity: float
    polygon: np.ndarray  # (n, 2) x, y in image px


def _dilate(m: np.ndarray, r: int) -> np.ndarray:
    if r <= 0:
        return m
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(m.view(np.uint8), k).view(bool)   # a fresh 0/1 array: viewed, not copied


def _framed(m: np.ndarray) -> np.ndarray:
    """A boolean mask as 0/1 bytes in a frame of 0s one pixel wide (np.pad(m, 1), with less overhead)."""
    return cv2.copyMakeBorder(m.view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)


def _from_polygon(poly: np.ndarray, area_override: float | None = None) -> Outline:
    area, cx, cy, mu20, mu02, mu11 = polygon_moments(poly)
    if area_override is not None:
        area = area_override
    major, minor, ang = ellipse_imagej(area, mu20, mu02, mu11)
    hull = convex_hull(poly)
    fmax, fmin, _ = hull_feret(hull)
    ha = polygon_area(hull) if hull.shape[0] >= 3 else 0.0
    sol = area / ha if ha > 0 else 1.0
    return Outline(cx, cy, area, major, minor, ang, fmax, fmin, min(sol, 1.0), poly)


def measure_pixels(own: np.ndarray, x0: int, y0: int) -> Outline:
    """ImageJ-style measurement of a boolean mask (crop whose origin is x0, y0)."""
    rows, cols = np.nonzero(own)
    n = rows.size
    xs = cols + 0.5
    ys = rows + 0.5
    cx, cy = xs.mean(), ys.mean()
    mu20 = ((xs - cx) ** 2).mean() + 1.0 / 12.0
    mu02 = ((ys - cy) ** 2).mean() + 1.0 / 12.0
    mu11 = ((xs - cx) * (ys - cy)).mean()
    major, minor, ang = ellipse_imagej(float(n), mu20, mu02, mu11)
    # pixel corners of the boundary pixels
    edge = own & ~cv2.erode(own.view(np.uint8), _K3).astype(bool)
    er, ec = np.nonzero(edge)
    corners = np.concatenate([
        np.stack([ec, er], 1), np.stack([ec + 1, er], 1),
        np.stack([ec, er + 1], 1), np.stack([ec + 1, er + 1], 1)]).astype(float)
    hull = convex_hull(corners)
    fmax, fmin, _ = hull_feret(hull)
    ha = polygon_area(hull) if hull.shape[0] >= 3 else 0.0
    sol = n / ha if ha > 0 else 1.0
    outline = mask_outline(own) + (x0, y0)   # the traced pixel outline: its area is n
    return Outline(cx + x0, cy + y0, float(n), major, minor, ang, fmax, fmin, min(sol, 1.0), outline)


def edge_levels(gray: np.ndarray, own: np.ndarray, others: np.ndarray, bg_fallback: float,
                ring: tuple[int, int] = (2, 5), inner_px: float = 1.5) -> tuple[float, float]:
    """Local background level and the object's brightness just inside its edge.

    The background is the median of a ring 2-5 px outside the object (other
    objects excluded).  The object level is the median of a 1.5 px band inside
    its edge, as close to the edge as blur allows: the band starts at
    ``max(1.5, 1.5 sigma)`` px, with the blur sigma estimated from the edge's
    steepest gradient (a Gaussian-blurred step of contrast C has a peak slope of
    C / (sigma sqrt(2 pi))).  Kernels darken towards their rim, so a band deeper
    inside would read too bright and shrink the outline (`level_field` goes on
    from here to the brightness at the edge itself).
    """
    b, k, _start, _dist = _edge_bands(gray, own, others, bg_fallback, ring, inner_px)
    return b, k


def _band(dist: np.ndarray, start: float) -> np.ndarray:
    """The pixels from `start` to `start` + 1.5 px inside the edge (`dist`: inside distance)."""
    return (dist >= start) & (dist < start + 1.5)


def _edge_bands(gray, own, others, bg_fallback, ring=(2, 5), inner_px=1.5):
    """edge_levels' b and k, the band's start (px inside the edge) and the inside distance."""
    near = _dilate(own, ring[0])
    far = _dilate(own, ring[1])
    ring_m = far & ~near & ~_dilate(others, 1)
    b = float(np.median(gray[ring_m])) if np.count_nonzero(ring_m) >= 8 else float(bg_fallback)
    dist = cv2.distanceTransform(_framed(own), cv2.DIST_L2, 5)[1:-1, 1:-1]

    def band_level(start):
        band = _band(dist, start)
        if np.count_nonzero(band) < 4:
            band = dist >= max(dist.max() * 0.5, 0.5)
        return float(np.median(gray[band]))

    start = inner_px
    k = band_level(inner_px)
    if k > b:
        g = np.asarray(gray, np.float32)
        gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0
        gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        zone = (dist > 0) & (dist < 3) & ~_dilate(others, 2)
        if np.count_nonzero(zone) >= 8:
            gmax = float(np.percentile(np.hypot(gx[zone], gy[zone]), 90))
            sigma = (k - b) / (gmax * math.sqrt(2 * math.pi)) if gmax > 0 else 0.0
            s_blur = BLUR_FACTOR * sigma
            if s_blur > inner_px and s_blur < 0.6 * dist.max():
                start = s_blur
                k = band_level(start)
    return b, k, start, dist


def level_field(gray: np.ndarray, dist: np.ndarray, start: float, b: float, k: float) -> np.ndarray:
    """The outline's level at every pixel of the crop: half-way between the background b and
    the object's brightness at its edge *there*.

    A kernel darkens towards its rim (its surface turns away from the light), but not along a
    fracture, so one level for the whole object puts the outline inside a domed side or
    outside a fracture. Here the band `start` px inside the edge is read locally: its mean grey
    near every pixel (a Gaussian of sigma 2.5 px, normalised by the band's own weight). Where
    the brightness rises inward between two bands RIM_OFFSET px deeper (out of the blur's
    reach), that rise is extrapolated linearly from the band's mid-depth to the edge; the edge brightness stays above b + (band - b) / 2. Objects too thin for the deeper
    bands, or too small for the band, get the plain half level (b + k) / 2; a photo blurred by
    more than about a pixel (band start beyond RIM_MAX_START) keeps the band's local level
    without the rim's extrapolation.

    ``k`` is edge_levels' object level, the median grey of the band at ``start`` (which fills
    the pixels far from that band: not computed twice).
    """
    g = np.asarray(gray, np.float32)

    def along(band, fill=None):
        # normalised convolution: the band's mean grey near every pixel (sigma 2.5 px reaches
        # from the outline to the deepest band), its median grey far from it; None when the
        # band is too small to read
        if np.count_nonzero(band) < 4:
            return None
        w = band.astype(np.float32)
        den = cv2.GaussianBlur(w, (0, 0), 2.5)
        out = cv2.GaussianBlur(g * w, (0, 0), 2.5) / np.maximum(den, 1e-6)
        low = den <= 1e-3
        if low.any():
            out[low] = float(np.median(g[band])) if fill is None else fill
        return out

    # k is the median of gray (the same values as g only when gray is float32 already)
    k1 = along(_band(dist, start), k if gray.dtype == np.float32 else None)
    if k1 is None:
        return np.full(gray.shape, 0.5 * (b + k), np.float32)
    s1 = start + RIM_OFFSET
    ke = k1
    # a blur wider than the band's 1.5 px reaches the deeper bands too, and its ramp would be
    # taken for a rim (extrapolated over the larger start): no rim correction there
    if start <= RIM_MAX_START and s1 + 3.0 <= dist.max():
        ka, kb = along(_band(dist, s1)), along(_band(dist, s1 + 1.5))
        if ka is not None and kb is not None:
            rise = np.maximum(kb - ka, 0.0)
            ke = np.maximum(k1 - rise * (start + 0.75) / 1.5, b + 0.5 * (k1 - b))
    return 0.5 * (b + ke)


# band start in units of the estimated blur sigma (see edge_levels); chosen on
# synthetic photos with a darker kernel rim, checked by benchmarks/bench_psd_accuracy.py
BLUR_FACTOR = 1.5
# depth (px) beyond the level band of the two bands that measure the rim's brightness rise (see
# level_field); chosen on synthetic photos of seed 11, checked on seed 5 and by the benchmark
RIM_OFFSET = 1.0
# the rim correction only where the level band starts this close to the edge: the blur estimate
# of edge_levels puts photos blurred by 0.8 px (with JPEG) at 1.50-1.62 px, by 1.5 px at
# 1.70-1.89 px, and on those the correction lengthened kernels by 1.5-4 %
RIM_MAX_START = 1.66


def measure_subpixel(gray: np.ndarray, own: np.ndarray, others: np.ndarray, x0: int, y0: int,
                     bg_fallback: float, grow: int = 3) -> Outline | None:
    """Sub-pixel outline measurement of one object.

    ``gray`` is a float crop, ``own`` the object's pixels in it, ``others`` the
    pixels of any other object in the crop (masked to the background level so
    the outline cannot run into a neighbour).  Returns None when no closed
    outline is found (the caller then falls back to pixel measurement).
    """
    b, k, start, dist = _edge_bands(gray, own, others, bg_fallback)
    if not k > b + 1e-3:
        return None
    allowed = _dilate(own, grow) & ~others
    level = level_field(gray, dist, start, b, k)
    # gray - level in float64, in a frame of 1 px below the level: every outline is closed
    h, w = gray.shape
    work = np.full((h + 2, w + 2), -0.5 * (k - b))
    np.subtract(np.where(allowed, gray, b), level, out=work[1:-1, 1:-1], dtype=np.float64)
    contours = find_contours(work, 0.0)
    best = None
    best_area = 0.0
    for c in contours:
        # find_contours closes a contour with its first point (the same values)
        if c.shape[0] < 4 or not np.array_equal(c[0], c[-1]):
            continue
        a = polygon_area(c)
        if a > best_area:
            best, best_area = c, a
    if best is None:
        return None
    poly = np.empty((best.shape[0] - 1, 2))
    poly[:, 0] = best[:-1, 1] - 1 + 0.5 + x0
    poly[:, 1] = best[:-1, 0] - 1 + 0.5 + y0
    return _from_polygon(poly)
