"""Plane geometry of kernel outlines: polygon moments, ImageJ's ellipse, Feret.

Pure functions on arrays of (x, y) vertices in pixel units.  Coordinates follow
ImageJ: pixel (col, row) covers the square [col, col+1) x [row, row+1), so its
centre is at (col + 0.5, row + 0.5).
"""
from __future__ import annotations

import math

import numpy as np


def _next(a: np.ndarray) -> np.ndarray:
    """Each vertex's successor: ``np.roll(a, -1, axis=0)``, without roll's overhead."""
    return np.concatenate((a[1:], a[:1]))


def polygon_moments(xy: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Area, centroid and central second moments (per unit area) of a simple polygon.

    Uses Green's theorem; the vertex order (clockwise or not) does not matter.
    Returns ``(area, cx, cy, mu20, mu02, mu11)`` with
    ``mu20 = <(x-cx)^2>``, ``mu02 = <(y-cy)^2>``, ``mu11 = <(x-cx)(y-cy)>``.
    """
    p = np.asarray(xy, dtype=float)
    if p.shape[0] >= 2 and np.allclose(p[0], p[-1]):
        p = p[:-1]
    if p.shape[0] < 3:
        return 0.0, float("nan"), float("nan"), 0.0, 0.0, 0.0
    # shift to a local origin: keeps the sums well conditioned
    o = p.mean(axis=0)
    x = p[:, 0] - o[0]
    y = p[:, 1] - o[1]
    x1 = _next(x)
    y1 = _next(y)
    c = x * y1 - x1 * y
    a2 = c.sum()
    if a2 == 0:
        return 0.0, float("nan"), float("nan"), 0.0, 0.0, 0.0
    area = 0.5 * a2
    cx = ((x + x1) * c).sum() / (3.0 * a2)
    cy = ((y + y1) * c).sum() / (3.0 * a2)
    ixx = ((x * x + x * x1 + x1 * x1) * c).sum() / 12.0
    iyy = ((y * y + y * y1 + y1 * y1) * c).sum() / 12.0
    ixy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * c).sum() / 24.0
    mu20 = ixx / area - cx * cx
    mu02 = iyy / area - cy * cy
    mu11 = ixy / area - cx * cy
    return abs(area), cx + o[0], cy + o[1], mu20, mu02, mu11


def ellipse_imagej(area: float, mu20: float, mu02: float, mu11: float) -> tuple[float, float, float]:
    """ImageJ's Fit Ellipse: (major, minor, angle_deg).

    Orientation and axis ratio come from the equal-second-moment ellipse
    (semi-axes 2 sqrt(lambda1), 2 sqrt(lambda2) of the covariance matrix);
    ImageJ then rescales both axes by one factor so that the ellipse's area
    equals the particle's area ("equalize areas" in ij.process.EllipseFitter).
    For an exact ellipse the rescaling factor is 1.  Angle is in degrees,
    counter-clockwise from the +x axis with y pointing up (ImageJ's convention
    for images whose y axis points down).
    """
    tr = mu20 + mu02
    d = math.sqrt(max((mu20 - mu02) ** 2 + 4.0 * mu11 * mu11, 0.0))
    l1 = 0.5 * (tr + d)
    l2 = 0.5 * (tr - d)
    if area <= 0 or l1 <= 0:
        return 0.0, 0.0, 0.0
    l2 = max(l2, 1e-12 * l1)
    r = (l1 / l2) ** 0.25
    base = 2.0 * math.sqrt(area / math.pi)
    major = base * r
    minor = base / r
    theta = 0.5 * math.atan2(2.0 * mu11, mu20 - mu02)  # image frame, y down
    ang = (-math.degrees(theta)) % 180.0
    return major, minor, ang


def moment_ellipse_axes(mu20: float, mu02: float, mu11: float) -> tuple[float, float]:
    """Full axes of the equal-second-moment ellipse without ImageJ's area rescaling."""
    tr = mu20 + mu02
    d = math.sqrt(max((mu20 - mu02) ** 2 + 4.0 * mu11 * mu11, 0.0))
    return 4.0 * math.sqrt(max(0.5 * (tr + d), 0.0)), 4.0 * math.sqrt(max(0.5 * (tr - d), 0.0))


def convex_hull(xy: np.ndarray) -> np.ndarray:
    """Convex hull vertices of a point set (OpenCV's Sklansky algorithm).

    Points are shifted to a local origin first so that OpenCV's float32
    arithmetic keeps ~1e-5 px precision anywhere in a large photo.
    """
    import cv2

    p = np.asarray(xy, dtype=float)
    if p.shape[0] < 3:
        return p
    o = p.mean(axis=0)
    h = cv2.convexHull((p - o).astype(np.float32), returnPoints=False)
    return p[h.ravel()]


def polygon_area(xy: np.ndarray) -> float:
    p = np.asarray(xy, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, _next(y)) - np.dot(y, _next(x)))


def _calipers(h: np.ndarray) -> tuple[float, float, int, int]:
    """Largest vertex distance (and its vertices i < j) and smallest width over the edges of a convex polygon.

    Exhaustive and vectorised: every pair of vertices, every edge against every
    vertex (a kernel outline's hull has one or two hundred vertices).  Of
    several equal largest distances, the first pair in (i, j) order.
    """
    x, y = h[:, 0], h[:, 1]
    dx = x[None, :] - x[:, None]          # [i, j] = h[j] - h[i]
    dy = y[None, :] - y[:, None]
    d = dx * dx + dy * dy
    bi, bj = divmod(int(np.argmax(d)), h.shape[0])   # symmetric: the first maximum has i < j
    e = _next(h) - h
    le = np.sqrt(e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1])
    ok = le != 0.0
    if not ok.any():
        return math.sqrt(float(d[bi, bj])), math.inf, bi, bj
    ex, ey = e[ok, 0, None], e[ok, 1, None]
    c = np.abs(ex * (y[None, :] - y[ok, None]) - ey * (x[None, :] - x[ok, None])).max(axis=1)
    return math.sqrt(float(d[bi, bj])), float((c / le[ok]).min()), bi, bj


def feret(xy: np.ndarray) -> tuple[float, float, float]:
    """(max caliper, min caliper, angle of the max caliper in degrees) of a point set.

    Exhaustive over the convex hull's vertices (a kernel outline's hull has a
    few hundred vertices at most).
    """
    return hull_feret(convex_hull(xy))


def hull_feret(h: np.ndarray) -> tuple[float, float, float]:
    """:func:`feret` of the vertices ``h`` of a convex hull (:func:`convex_hull`), for a
    caller that needs the hull too."""
    if h.shape[0] < 2:
        return 0.0, 0.0, 0.0
    if h.shape[0] < 3:
        v = h[1] - h[0]
        return float(np.hypot(*v)), 0.0, (-math.degrees(math.atan2(v[1], v[0]))) % 180.0
    o = h.mean(axis=0)
    fmax, fmin, i, j = _calipers(np.ascontiguousarray(h - o))
    v = h[j] - h[i]
    ang = (-math.degrees(math.atan2(v[1], v[0]))) % 180.0
    return float(fmax), float(fmin), ang


def mask_outline(mask: np.ndarray) -> np.ndarray:
    """The outer boundary of a boolean mask along pixel edges: (n, 2) integer x, y corners.

    This is the outline ImageJ traces around a particle: pixel (col, row)
    covers [col, col+1) x [row, row+1), so the polygon's area is the pixel
    count exactly (for one 8-connected object without holes; diagonal
    neighbours stay joined, the outline passing through their shared corner
    twice).  Of several objects, the largest.  Collinear vertices are dropped.
    """
    from skimage.measure import find_contours

    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return np.zeros((0, 2))
    # On the mask at twice the resolution, the half-level contour runs along the
    # pixel edges except for a quarter-pixel cut at each corner; rounding to whole
    # pixels moves both ends of a cut onto the corner.
    up = np.pad(np.kron(m, np.ones((2, 2), bool)), 1).astype(np.float64)
    best, best_area = None, -1.0
    for c in find_contours(up, 0.5, fully_connected="high"):
        xy = np.round((c[:, ::-1] - 0.5) / 2.0)   # padded index j: fine pixel centre (j - 0.5) / 2
        a = polygon_area(xy)
        if a > best_area:
            best, best_area = xy, a
    p = best[:-1] if np.array_equal(best[0], best[-1]) else best
    p = p[np.any(p != np.roll(p, 1, axis=0), axis=1)]            # repeated corners
    d_in, d_out = p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p
    turn = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    straight = (turn == 0) & ((d_in * d_out).sum(axis=1) > 0)
    return p[~straight]
