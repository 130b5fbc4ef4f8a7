"""Normal force per unit area on a polygonal screen: the seed's Fig. 12 pressure map.

The screen (a regular polygon of ``sides`` flat faces around the shaft axis,
between heights ``z0`` and ``z1``) is unrolled: a contact point belongs to the
face it lies on (the one whose outward normal it projects on most), at the
position ``u`` along that face (from one corner to the next) and at its
height.  Each face is cut into ``per_face`` equal strips along ``u`` and the
height into ``n_z`` equal bands, so every bin has the same area
``(side / per_face) * ((z1 - z0) / n_z)``; the strips at the ends of a face
touch the corners.  The time-averaged sum of the contacts' normal forces in a
bin divided by its area is the pressure there; summed over all bins the
forces give the total particle-screen normal force, the same number as the
per-region statistics (contact number times mean normal force).

Pure computation (numpy, and one Numba function for a point's bin, which the contact
statistics' per-sample pass calls too).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["ScreenMap"]


@dataclass(frozen=True)
class ScreenMap:
    sides: int
    apothem: float              # m, axis to a face
    rotation: float             # rad, outward normal of face 0 from +x
    z0: float
    z1: float
    per_face: int = 6
    n_z: int = 16
    center: tuple = (0.0, 0.0)

    def __post_init__(self):
        if self.sides < 3 or self.per_face < 1 or self.n_z < 1 or not self.z1 > self.z0 or not self.apothem > 0:
            raise ValueError(f"ScreenMap: need sides >= 3, per_face >= 1, n_z >= 1, z1 > z0, apothem > 0; got {self}")

    @property
    def side(self) -> float:
        return 2.0 * self.apothem * math.tan(math.pi / self.sides)

    @property
    def shape(self) -> tuple[int, int]:
        """(strips around the screen, height bands)."""
        return self.sides * self.per_face, self.n_z

    @property
    def bin_area(self) -> float:
        return self.side / self.per_face * (self.z1 - self.z0) / self.n_z

    def bins(self, points: np.ndarray) -> np.ndarray:
        """Flat bin index (strip * n_z + band) of each point, -1 outside the screen's height."""
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty(len(p), dtype=np.int64)
        _screen_bins(p, *self.kernel_args(), out)
        return out

    def kernel_args(self) -> tuple:
        """The map as `screen_bin` takes it, after the point: (cos, sin of each face's outward
        normal, cx, cy, side, per_face, n_z, z0, z1)."""
        ang = self.rotation + 2.0 * np.pi * np.arange(self.sides) / self.sides
        return (np.cos(ang), np.sin(ang), float(self.center[0]), float(self.center[1]), float(self.side),
                int(self.per_face), int(self.n_z), float(self.z0), float(self.z1))

    def accumulate(self, points, fn) -> np.ndarray:
        """Sum of ``fn`` per bin, shape :attr:`shape`."""
        k = self.bins(points)
        ok = k >= 0
        n = self.shape[0] * self.shape[1]
        return np.bincount(k[ok], weights=np.asarray(fn, np.float64)[ok], minlength=n)[:n].reshape(self.shape)

    def table(self, mean_force: np.ndarray) -> list[dict]:
        """Rows of screen_pressure.csv from the time-averaged force per bin (N)."""
        f = np.asarray(mean_force, dtype=np.float64).reshape(self.shape)
        rows = []
        dz = (self.z1 - self.z0) / self.n_z
        w = self.side / self.per_face
        for s in range(self.shape[0]):
            face, strip = divmod(s, self.per_face)
            corner = strip in (0, self.per_face - 1)
            for b in range(self.n_z):
                rows.append({"face": face, "strip": strip, "corner_strip": corner,
                             "angle_deg": math.degrees(self.rotation + 2 * math.pi * face / self.sides
                                                       + math.atan(((strip + 0.5) * w - 0.5 * self.side)
                                                                   / self.apothem)) % 360.0,
                             "u_lo_m": strip * w, "u_hi_m": (strip + 1) * w,
                             "z_lo_m": self.z0 + b * dz, "z_hi_m": self.z0 + (b + 1) * dz,
                             "area_m2": self.bin_area, "mean_normal_force_N": float(f[s, b]),
                             "pressure_Pa": float(f[s, b] / self.bin_area)})
        return rows

    def summary(self, mean_force: np.ndarray) -> dict:
        """Total force, and corner against mid-face and lower against upper half pressure ratios."""
        f = np.asarray(mean_force, dtype=np.float64).reshape(self.shape)
        strip = np.arange(self.shape[0]) % self.per_face
        corner = (strip == 0) | (strip == self.per_face - 1)
        half = self.n_z // 2
        p = f / self.bin_area

        def ratio(a, b):
            return float(a / b) if b > 0 else None
        return {"total_normal_force_N": float(f.sum()), "bin_area_m2": self.bin_area,
                "per_face": self.per_face, "n_z": self.n_z,
                "mean_pressure_Pa": float(p.mean()),
                "corner_over_mid_face": ratio(p[corner].mean(), p[~corner].mean()) if (~corner).any() else None,
                "lower_over_upper_half": ratio(p[:, :half].mean(), p[:, half:].mean()) if half else None,
                "peak_pressure_Pa": float(p.max())}


@njit(inline="always", cache=True)
def screen_bin(x, y, z, c, s, cx, cy, side, per_face, n_z, z0, z1):
    """Flat bin of one point, -1 outside the screen's height: the face whose outward normal
    (c[m], s[m]) the point projects on most (the first of equals), the strip of the position
    u along that face (0 .. side, clipped to the end strips) and the height band."""
    px = x - cx
    py = y - cy
    face = 0
    best = px * c[0] + py * s[0]
    for m in range(1, c.shape[0]):
        v = px * c[m] + py * s[m]
        if v > best:
            face = m
            best = v
    bf = math.floor((z - z0) / (z1 - z0) * n_z + 1e-9)
    if not (bf >= 0.0 and bf < n_z):
        return -1
    u = -px * s[face] + py * c[face] + 0.5 * side          # 0 .. side along the face
    sf = math.floor(u / side * per_face)
    strip = 0
    if sf >= per_face - 1:
        strip = per_face - 1
    elif sf > 0.0:
        strip = int(sf)
    return (face * per_face + strip) * n_z + int(bf)


@njit(cache=True)
def _screen_bins(p, c, s, cx, cy, side, per_face, n_z, z0, z1, out):
    for q in range(p.shape[0]):
        out[q] = screen_bin(p[q, 0], p[q, 1], p[q, 2], c, s, cx, cy, side, per_face, n_z, z0, z1)
