"""Axial regions of the milling chamber (the seed's section 5.1).

The chamber is cut into ``n`` equal slabs of height ``dz`` from the start of
the ribs upward.  A point belongs to region ``k`` (0-based) when
``z0 + k*dz <= z < z0 + (k+1)*dz`` *and* it lies inside the screen's
horizontal cross-section (a regular polygon, the seed's octagon), so that
grains in a hopper that surrounds the chamber at the same height are not
counted.  Points outside every region get index ``-1``.

Pure computation (numpy, and one Numba loop for the per-sample region index); no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

OUTSIDE = -1


@dataclass(frozen=True)
class Regions:
    """Axial slabs inside a regular-polygon (or circular) screen.

    Parameters
    ----------
    z0 : float
        Height of the bottom of region 1 (the start of the ribs), m.
    dz : float
        Height of one region, m (the seed: 10 mm).
    n : int
        Number of regions (the seed: 8).
    apothem : float
        Inradius of the screen polygon (distance from axis to a side), m.
        ``inf`` disables the radial test.
    sides : int
        Number of polygon sides (8 for the seed's octagon); 0 means a circle
        of radius ``apothem``.
    rotation : float
        Angle (rad) of the outward normal of the first side, measured from +x.
    center : tuple
        (x, y) of the shaft axis, m.
    """

    z0: float
    dz: float = 10e-3
    n: int = 8
    apothem: float = np.inf
    sides: int = 8
    rotation: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if not self.dz > 0:
            raise ValueError(f"Regions: dz must be > 0, got {self.dz}")
        if self.n < 1:
            raise ValueError(f"Regions: n must be >= 1, got {self.n}")
        if not self.apothem > 0:
            raise ValueError(f"Regions: apothem must be > 0, got {self.apothem}")
        if self.sides != 0 and self.sides < 3:
            raise ValueError(f"Regions: sides must be 0 (circle) or >= 3, got {self.sides}")

    @property
    def z_top(self) -> float:
        return self.z0 + self.n * self.dz

    def edges(self) -> np.ndarray:
        """Region boundaries in z, shape (n+1,)."""
        return self.z0 + self.dz * np.arange(self.n + 1)

    def inside_screen(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask: is the point's (x, y) inside the screen cross-section."""
        p = np.asarray(points, dtype=np.float64)
        x = p[:, 0] - self.center[0]
        y = p[:, 1] - self.center[1]
        if not np.isfinite(self.apothem):
            return np.ones(len(p), dtype=bool)
        if self.sides == 0:
            return x * x + y * y <= self.apothem * self.apothem
        c, s = self._side_normals()
        proj = np.outer(x, c) + np.outer(y, s)
        return np.all(proj <= self.apothem, axis=1)

    def _side_normals(self) -> tuple[np.ndarray, np.ndarray]:
        """(cos, sin) of the outward normal of each side of the polygon."""
        ang = self.rotation + 2.0 * np.pi * np.arange(self.sides) / self.sides
        return np.cos(ang), np.sin(ang)

    def index(self, points: np.ndarray) -> np.ndarray:
        """0-based region index of each point, ``-1`` outside all regions (the slab test of
        the module docstring and `inside_screen`, in one pass: the observer calls it twice per
        contact sample)."""
        p = np.ascontiguousarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"Regions.index: points must have shape (n, 3), got {p.shape}")
        out = np.empty(len(p), dtype=np.int64)
        _region_index(p, *self.kernel_args(), out)
        return out

    def kernel_args(self) -> tuple:
        """The regions as `region_of` takes them, after the point: (z0, dz, n, mode, apothem,
        c, s, cx, cy)."""
        if not np.isfinite(self.apothem):
            mode, c, s = 0, np.zeros(0), np.zeros(0)
        elif self.sides == 0:
            mode, c, s = 1, np.zeros(0), np.zeros(0)
        else:
            mode, (c, s) = 2, self._side_normals()
        return (float(self.z0), float(self.dz), int(self.n), mode, float(self.apothem), c, s,
                float(self.center[0]), float(self.center[1]))

    def count_per_region(self, points: np.ndarray) -> np.ndarray:
        """Number of points in each region, shape (n,)."""
        return self.counts(self.index(points))

    def counts(self, idx: np.ndarray) -> np.ndarray:
        """Number of entries of each region in an :meth:`index` result, shape (n,)."""
        return np.bincount(idx[idx >= 0], minlength=self.n)[: self.n]


@njit(inline="always", cache=True)
def region_of(x, y, z, z0, dz, n, mode, apothem, c, s, cx, cy):
    """Region index of one point (OUTSIDE for none): the same arithmetic as `inside_screen` and
    the slab test (mode 0: no radial test, 1: circle, 2: polygon with side normals (c, s));
    the arguments after the point are `Regions.kernel_args()`."""
    # 1e-9 of a region absorbs round-off at the boundaries (0.06-0.05)/0.01 < 1
    kf = (z - z0) / dz + 1e-9
    ok = kf >= 0.0 and kf < n                  # False for NaN, as numpy's comparisons
    if ok and mode > 0:
        px = x - cx
        py = y - cy
        if mode == 1:
            ok = px * px + py * py <= apothem * apothem
        else:
            for m in range(c.shape[0]):
                if not px * c[m] + py * s[m] <= apothem:
                    ok = False
                    break
    return int(math.floor(kf)) if ok else OUTSIDE


@njit(cache=True)
def _region_index(p, z0, dz, n, mode, apothem, c, s, cx, cy, out):
    """Regions.index, point by point."""
    for q in range(p.shape[0]):
        out[q] = region_of(p[q, 0], p[q, 1], p[q, 2], z0, dz, n, mode, apothem, c, s, cx, cy)
