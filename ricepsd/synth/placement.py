"""Non-overlapping placement of objects in the frame, and border tests."""
from __future__ import annotations

import math

import cv2
import numpy as np

from .shapes import ccw, clip_halfplane, polygon_area


class Placer:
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


def inside(polys, w, h, margin):
    allp = np.vstack(polys)
    return (allp[:, 0].min() >= margin and allp[:, 1].min() >= margin
            and allp[:, 0].max() <= w - margin and allp[:, 1].max() <= h - margin)


def touches_border(poly, w, h):
    """True when the polygon has coverage in the outermost pixel ring or
    extends beyond the frame."""
    return bool(poly[:, 0].min() < 1.0 or poly[:, 1].min() < 1.0
                or poly[:, 0].max() > w - 1.0 or poly[:, 1].max() > h - 1.0)


def visible_fraction(poly, w, h):
    box = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float64)
    q = ccw(poly)
    for k in range(4):
        a, b = box[k], box[(k + 1) % 4]
        e = b - a
        n = np.array([e[1], -e[0]])  # outward normal for a CCW (y-down: x-right, y-down box)
        # keep side where n.(x - a) <= 0 relative to box interior
        if n @ (box[(k + 2) % 4] - a) > 0:
            n = -n
        q = clip_halfplane(q, n, float(n @ a))
        if len(q) < 3:
            return 0.0
    return polygon_area(q) / polygon_area(poly)


def place_rotated(placer: Placer, polys_fn, what: str, rng: np.random.Generator, margin: float):
    """Place a large object (reference, distractor) at a random angle and position,
    at least ``margin`` px inside the frame and clear of everything placed.

    ``polys_fn(angle, centre)`` gives the object's polygons; returns
    ``(angle, centre, polygons)``."""
    for _ in range(2000):
        ang = rng.uniform(0, 2 * np.pi)
        c = np.array([rng.uniform(0, placer.w), rng.uniform(0, placer.h)])
        polys = polys_fn(ang, c)
        if inside(polys, placer.w, placer.h, margin) and placer.free(polys):
            placer.add(polys)
            return ang, c, polys
    raise ValueError(f"could not place the {what}; enlarge size or lower n_kernels")
