"""Sphere and multi-sphere templates.

Mass properties of a clump come from the *union* of its spheres (overlaps counted once):

* spheres whose centres lie on one line (the ellipsoid template): exact up to quadrature --
  the union is a solid of revolution with cross-section radius rho(x) = max_k sqrt(r_k^2-(x-x_k)^2),
  integrated with composite Gauss-Legendre on the breakpoints (relative error < 1e-10);
* any other arrangement: midpoint-rule voxel integration on an n^3 grid (default n = 160;
  relative error of volume and inertia about 1e-4, checked in tests against the exact case).

The body frame is the principal frame: the template's sphere offsets are returned relative to
the centre of mass and rotated so that the inertia tensor is diagonal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass
class Template:
    name: str
    kind: str                  # "sphere" | "ellipsoid" | "spheres"
    offsets: np.ndarray        # (k,3) sphere centres in the principal body frame, COM at origin
    radii: np.ndarray          # (k,)
    volume: float              # union volume (m^3)
    inertia_unit: np.ndarray   # (3,) principal moments per unit density (m^5)
    frame: np.ndarray          # (3,3) columns = principal axes in the template's input frame
    bounding_radius: float     # max |offset| + r

    @property
    def n_spheres(self) -> int:
        return len(self.radii)

    def mass(self, density: float) -> float:
        return density * self.volume

    def inertia(self, density: float) -> np.ndarray:
        return density * self.inertia_unit


def _finish(name, kind, centres, radii, vol, com, I):
    """Shift to the COM, diagonalise the inertia tensor (about the COM)."""
    evals, evecs = np.linalg.eigh(I)
    # order: keep a right-handed frame, axis of the smallest moment first (long axis -> x)
    order = np.argsort(evals)
    evals, evecs = evals[order], evecs[:, order]
    if np.linalg.det(evecs) < 0:
        evecs[:, 2] *= -1.0
    off = (centres - com) @ evecs
    off[np.abs(off) < 1e-15] = 0.0
    br = float(np.max(np.linalg.norm(off, axis=1) + radii))
    return Template(name, kind, np.ascontiguousarray(off), np.asarray(radii, float), float(vol),
                    np.asarray(evals, float), evecs, br)


def sphere_template(name: str, radius: float) -> Template:
    r = float(radius)
    vol = 4.0 / 3.0 * np.pi * r ** 3
    i = 0.4 * vol * r * r
    return Template(name, "sphere", np.zeros((1, 3)), np.array([r]), vol, np.array([i, i, i]),
                    np.eye(3), r)


def ellipsoid_spheres(long: float, short: float, n: int):
    """Sphere centres and radii of the ellipsoid clump (body x = long axis).

    Semi-axes A = long/2, B = short/2. Sphere k sits on the axis at x_k with radius equal to the
    ellipse's half-width there, r_k = B sqrt(1 - (x_k/A)^2). The end centres are placed so that the
    end spheres touch the tips (x_e + r_e = A), which gives x_e = A (k^2-1)/(k^2+1) with k = A/B;
    the other centres are evenly spaced in between. The clump is thus exactly `long` x `short`.
    """
    A, B = 0.5 * long, 0.5 * short
    if n == 1 or A <= B * (1 + 1e-12):
        return np.zeros((1, 3)), np.array([max(A, B)])
    k = A / B
    xe = A * (k * k - 1.0) / (k * k + 1.0)
    x = np.linspace(-xe, xe, n)
    r = B * np.sqrt(np.clip(1.0 - (x / A) ** 2, 0.0, None))
    c = np.zeros((n, 3))
    c[:, 0] = x
    return c, r


def _axis_union_props(x, r, nq=24):
    """Exact union mass properties (unit density) of spheres centred on the x axis."""
    brk = sorted(set(np.concatenate([x - r, x + r]).tolist()))
    # add the crossing points of neighbouring sphere surfaces (where max() switches)
    for a in range(len(x)):
        for b in range(a + 1, len(x)):
            d = x[b] - x[a]
            if d != 0:
                xc = x[a] + (d * d + r[a] ** 2 - r[b] ** 2) / (2 * d)
                brk.append(xc)
    brk = np.array(sorted(set(brk)))
    gx, gw = np.polynomial.legendre.leggauss(nq)
    V = Mx = Ixx = Ir2 = Ix2 = 0.0
    for a, b in zip(brk[:-1], brk[1:]):
        if b - a <= 0:
            continue
        xs = 0.5 * (b - a) * gx + 0.5 * (a + b)
        ws = 0.5 * (b - a) * gw
        rho2 = np.max(np.clip(r[None, :] ** 2 - (xs[:, None] - x[None, :]) ** 2, 0.0, None), axis=1)
        area = np.pi * rho2
        V += np.sum(ws * area)
        Mx += np.sum(ws * area * xs)
        Ixx += np.sum(ws * 0.5 * np.pi * rho2 ** 2)          # integral of (y^2+z^2) dV
        Ix2 += np.sum(ws * area * xs ** 2)                   # integral of x^2 dV
    xc = Mx / V
    Ix2c = Ix2 - V * xc * xc
    half = 0.5 * Ixx                                         # integral of y^2 dV = integral of z^2 dV
    I = np.diag([Ixx, Ix2c + half, Ix2c + half])
    return V, np.array([xc, 0.0, 0.0]), I


@njit(cache=True)
def _voxel_union(c, r, lo, h, n):
    V = 0.0
    m = np.zeros(3)
    S = np.zeros((3, 3))
    for i in range(n):
        x = lo[0] + (i + 0.5) * h
        for j in range(n):
            y = lo[1] + (j + 0.5) * h
            for k in range(n):
                z = lo[2] + (k + 0.5) * h
                inside = False
                for s in range(len(r)):
                    dx = x - c[s, 0]
                    dy = y - c[s, 1]
                    dz = z - c[s, 2]
                    if dx * dx + dy * dy + dz * dz <= r[s] * r[s]:
                        inside = True
                        break
                if inside:
                    V += 1.0
                    m[0] += x
                    m[1] += y
                    m[2] += z
                    S[0, 0] += x * x
                    S[1, 1] += y * y
                    S[2, 2] += z * z
                    S[0, 1] += x * y
                    S[0, 2] += x * z
                    S[1, 2] += y * z
    dv = h * h * h
    return V * dv, m * dv, S * dv


def union_mass_properties(centres, radii, method: str = "auto", n: int = 160):
    """Volume, centre of mass and inertia tensor about the COM (unit density) of a union of spheres."""
    c = np.asarray(centres, float).reshape(-1, 3)
    r = np.asarray(radii, float).reshape(-1)
    collinear_x = np.allclose(c[:, 1:], 0.0)
    if method == "auto":
        method = "axis" if collinear_x else "voxel"
    if method == "axis":
        if not collinear_x:
            raise ValueError("axis method needs sphere centres on the x axis")
        return _axis_union_props(c[:, 0], r)
    lo = (c - r[:, None]).min(axis=0)
    hi = (c + r[:, None]).max(axis=0)
    h = float(np.max(hi - lo)) / n
    V, m, S = _voxel_union(c, r, lo, h, n)
    com = m / V
    S = S + np.triu(S, 1).T
    S = S - V * np.outer(com, com)                      # second moments about the COM
    I = np.trace(S) * np.eye(3) - S
    return V, com, I


def ellipsoid_template(name: str, long: float, short: float, n_spheres: int) -> Template:
    c, r = ellipsoid_spheres(long, short, n_spheres)
    if len(r) == 1:
        return sphere_template(name, r[0])
    V, com, I = union_mass_properties(c, r, "axis")
    t = _finish(name, "ellipsoid", c, r, V, com, I)
    return t


def spheres_template(name: str, spheres) -> Template:
    s = np.asarray(spheres, float).reshape(-1, 4)
    c, r = s[:, :3], s[:, 3]
    if len(r) == 1:
        t = sphere_template(name, r[0])
        t.kind = "spheres"
        return t
    V, com, I = union_mass_properties(c, r)
    return _finish(name, "spheres", c, r, V, com, I)
