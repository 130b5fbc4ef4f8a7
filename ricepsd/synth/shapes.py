"""Polygons and their exact geometry: area, moments, ellipse, Feret, hull.

Every measure here is computed from the polygon itself (never from a raster),
in the coordinate convention of :mod:`ricepsd.synth`.
"""
from __future__ import annotations

import math

import cv2
import numpy as np


def as_poly(poly) -> np.ndarray:
    p = np.asarray(poly, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError("a polygon is an (N, 2) array with N >= 3")
    return p


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def ccw(p: np.ndarray) -> np.ndarray:
    """Return the polygon with positive signed area in (x, y)."""
    return p if _signed_area(p) >= 0 else p[::-1].copy()


def polygon_area(poly) -> float:
    """Shoelace area of a simple polygon (absolute value)."""
    return abs(_signed_area(as_poly(poly)))


def ellipse_polygon(a: float, b: float, n: int = 256, *, angle: float = 0.0,
                    center=(0.0, 0.0)) -> np.ndarray:
    """Polygon inscribed in the ellipse with semi-axes a (along ``angle``, rad)
    and b; vertices at equal parameter steps, positive orientation."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    p = np.column_stack([a * np.cos(t), b * np.sin(t)])
    return transform(p, angle, center)


def rectangle_polygon(length: float, width: float, *, angle: float = 0.0,
                      center=(0.0, 0.0)) -> np.ndarray:
    """Rectangle ``length`` (along ``angle``, rad) x ``width``."""
    hl, hw = 0.5 * length, 0.5 * width
    p = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]], dtype=np.float64)
    return transform(p, angle, center)


def rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def transform(p: np.ndarray, angle: float, center, scale: float = 1.0) -> np.ndarray:
    return (p @ rotation(angle).T) * scale + np.asarray(center, dtype=np.float64)


def convex_hull(poly) -> np.ndarray:
    """Convex hull (vertices of the input, positive orientation)."""
    p = as_poly(poly)
    idx = cv2.convexHull(p.astype(np.float32), returnPoints=False).ravel()
    return ccw(p[idx])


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
    p = as_poly(poly)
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


def centroid(p: np.ndarray) -> np.ndarray:
    """Area centroid of a polygon."""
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
    p = ccw(as_poly(poly))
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


def clip_halfplane(p: np.ndarray, n: np.ndarray, c: float) -> np.ndarray:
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


