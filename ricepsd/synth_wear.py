"""Abrasion of a kernel outline by Gauss-curvature flow (Firey's worn stones).

The synthetic "after milling" photos are made by wearing each kernel with a
physical process of its own, independent of any model the analysis uses to
predict the wear.

The process
-----------
Firey (W. J. Firey, "Shapes of worn stones", *Mathematika* 21 (1974) 1-11)
modelled a convex stone worn by very many small random impacts and rubs:
each removes a little material where a randomly oriented supporting plane
(another stone, the abrasive wall) touches the surface, so the rate of wear
at a point is proportional to the chance that a random plane touches there,
which is the Gauss curvature ``K`` (area of the Gauss map per unit area of
surface).  The surface recedes along its inward normal at the speed ::

    v = c K.

Exposed, sharply curved parts (a kernel's tips, the rim of the germ facet)
are worn fastest; flat or developable parts (``K = 0``: a flat face, a cone)
only once their rims have rounded.  Bloore (F. J. Bloore, "The shape of
pebbles", *Mathematical Geology* 9 (1977) 113-122) generalised the speed to
``v = c0 + c1 H + c2 K``; the extra terms need two ratios ``c0 : c1 : c2``
that nothing in a milling experiment fixes, whereas under Firey's law the
constant ``c`` only sets the time scale and the worn shape after a given
removed volume is free of parameters.  This module uses Firey's law and
stops at a removed volume.

Two exact consequences serve as checks (tests/ricepsd/test_synth_wear.py):

* Gauss-Bonnet: a closed convex surface has ``integral K dA = 4 pi``, so the
  volume falls at the constant rate ``dV/dt = -4 pi c`` whatever the shape.
* A sphere stays a sphere: ``dR/dt = -c / R^2``, ``R^3 = R0^3 - 3 c t``.

The kernel as a body of revolution
----------------------------------
A photo shows a flat-lying kernel's silhouette; the kernel is taken as the
body of revolution of that silhouette about its long axis, the line through
its two tips.  The two halves of the outline (one on each side of the axis)
are revolved separately and their volumes averaged; by Pappus' theorem the
average is ``V = pi * integral |rho| dA`` over the outline, ``rho`` the
signed distance from the axis (:func:`revolved_volume`).  A point of a half
at distance ``rho`` from the axis, where the outline has curvature ``kappa``
and outward unit normal ``n``, has the Gauss curvature ::

    K = kappa * n_rho / rho

(the meridian's curvature times the normal curvature of the parallel
circle); on the axis, at the tips, ``K = kappa^2``.

Axis.  Before wear the axis is the outline's longest chord (its Feret
diameter, :func:`kernel_axis`).  At both ends of that chord the outline is
perpendicular to it, so each half meets the axis at a right angle and the
revolved surface is smooth at the tips.  An asymmetric kernel (the germ
facet of :func:`ricepsd.synth.kernel_outline` is on one side) wears
unevenly near a tip, and the vertex farthest along the axis can move off
it; the flow then turns its axis onto the new extreme vertices, so that it
always runs through the tips at right angles (over the 170 kernels of the
first shipped "after" photo, each worn by 8 % of its volume, the axis turns
by 0.5 degrees (median; at most 1.5) and moves sideways by 0.03 mm (at most
0.06)).  Volumes are always measured about the axis the kernel had before
wear, a line fixed in the kernel, so the removed fraction compares one body
with itself; the volume lost exceeds the Gauss-Bonnet value ``4 pi c t`` by
0.2 % (median over those kernels; at most 0.6 %).

Numerics
--------
The outline is resampled (linearly, so it lies inside the input) to ``n``
vertices, two of them on the tips and ``n/2`` equal segments along each
half.  The curvature at a vertex is that of the circle through it and its
two neighbours (exact on a circle); the normal is perpendicular to the
chord joining the neighbours.  Explicit Euler steps move each vertex by
``dt c K`` along the inward normal.  The speed is ``c D kappa`` with ``D =
n_rho / rho`` (``D = kappa`` on the tips), a diffusion along the outline,
so the step ``dt = safety * min(ds^2 / (c D))`` (``safety`` 0.25, half the
stability limit) is stable.  When a segment's length on either half
departs by more than ``resample_tol`` (20 %) from that half's mean, the
outline is resampled to equal spacing along a periodic cubic spline through
the vertices (chord-length parameter; the tips are nodes and stay put).
The last step is cut short (Brent's method on its length) so that the
removed volume equals the target to rounding error.

Everything here is pure numpy/scipy; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

__all__ = [
    "WearResult",
    "kernel_axis",
    "revolved_volume",
    "gauss_curvature",
    "gauss_curvature_flow",
    "abrade",
]

SAFETY = 0.25
RESAMPLE_TOL = 0.2
MAX_STEPS = 200_000


@dataclass(frozen=True)
class WearResult:
    """An abraded outline and its bookkeeping.

    ``outline``: the worn polygon (positive orientation) in the coordinates
    of the input.  ``volume_before``, ``volume_after``: revolved volumes
    (:func:`revolved_volume`, units of the coordinates cubed) of the input
    and of ``outline``, both about ``axis`` (the input's longest chord:
    ``(origin, unit direction)``).  ``removed_fraction = 1 - after/before``.
    ``flow_axis``: the axis through the worn outline's tips at the end.
    ``time``: flow time for ``c`` (volume removed ~ ``4 pi c time``);
    ``steps``, ``resamples``: counts."""
    outline: np.ndarray
    volume_before: float
    volume_after: float
    removed_fraction: float
    time: float
    steps: int
    resamples: int
    axis: tuple[tuple[float, float], tuple[float, float]]
    flow_axis: tuple[tuple[float, float], tuple[float, float]]


# ---------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------

def _polygon(poly) -> np.ndarray:
    p = np.asarray(poly, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError("a polygon is an (N, 2) array with N >= 3")
    if not np.all(np.isfinite(p)):
        raise ValueError("polygon coordinates must be finite")
    a = float(np.sum(p[:, 0] * _nxt(p[:, 1]) - _nxt(p[:, 0]) * p[:, 1]))
    if a == 0:
        raise ValueError("degenerate polygon (zero area)")
    return p if a > 0 else p[::-1].copy()


def _nxt(a):
    """``out[i] = a[i + 1]`` (cyclic, along the first axis)."""
    out = np.empty_like(a)
    out[:-1] = a[1:]
    out[-1] = a[0]
    return out


def _prv(a):
    """``out[i] = a[i - 1]`` (cyclic, along the first axis)."""
    out = np.empty_like(a)
    out[1:] = a[:-1]
    out[0] = a[-1]
    return out


def _segments(q):
    d = _nxt(q) - q
    return np.hypot(d[:, 0], d[:, 1])


class _Frame:
    """An axis: ``world = origin + x u + y u_perp`` for frame coordinates
    ``(x, y)``."""

    def __init__(self, origin, u):
        self.o = np.asarray(origin, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        self.u = u / math.hypot(u[0], u[1])
        self.v = np.array([-self.u[1], self.u[0]])

    def to_world(self, q):
        return self.o + np.outer(q[:, 0], self.u) + np.outer(q[:, 1], self.v)

    def from_world(self, p):
        d = np.asarray(p, dtype=np.float64) - self.o
        return np.column_stack([d @ self.u, d @ self.v])

    def into(self, other: "_Frame"):
        """``(R, t)`` with ``other`` coordinates = ``q @ R.T + t``."""
        R = np.array([[self.u @ other.u, self.v @ other.u],
                      [self.u @ other.v, self.v @ other.v]])
        return R, other.from_world(self.o[None])[0]

    def as_tuple(self):
        return (tuple(map(float, self.o)), tuple(map(float, self.u)))


def kernel_axis(poly) -> tuple[np.ndarray, np.ndarray, int, int]:
    """A kernel outline's long axis: its longest chord (Feret diameter).

    Returns ``(origin, u, i, j)``: the chord's midpoint, its unit direction
    (from vertex ``i`` to vertex ``j``, with a non-negative x component) and
    the indices of its end vertices in the positively oriented polygon."""
    p = _polygon(poly)
    d = p[:, None, :] - p[None, :, :]
    d2 = np.einsum("ijk,ijk->ij", d, d)
    i, j = (int(k) for k in np.unravel_index(int(np.argmax(d2)), d2.shape))
    u = p[j] - p[i]
    if u[0] < 0 or (u[0] == 0 and u[1] < 0):
        i, j = j, i
        u = -u
    return 0.5 * (p[i] + p[j]), u / math.hypot(u[0], u[1]), i, j


def revolved_volume(poly, axis=None) -> float:
    """Mean volume of the two halves of an outline revolved about an axis.

    ``axis``: ``(origin, direction)``; default the x axis.  Each half (one
    side of the axis) is revolved about it and the two volumes averaged,
    ``V = pi * integral |rho| dA`` (Pappus), computed exactly for the polygon
    with Green's theorem, ``V = -(pi / 2) * closed integral rho |rho| dx``,
    each edge split where it crosses the axis.  A circle of radius ``R``
    centred on the axis gives the sphere's ``4/3 pi R^3``."""
    p = _polygon(poly)
    if axis is not None:
        p = _Frame(*axis).from_world(p)
    return _volume(p)


def _volume(p: np.ndarray) -> float:
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = _nxt(x0), _nxt(y0)
    cross = ((y0 < 0) & (y1 > 0)) | ((y0 > 0) & (y1 < 0))
    if cross.any():
        # split each edge that crosses the axis at the crossing point
        k = np.flatnonzero(cross)
        xc = x0[k] + y0[k] / (y0[k] - y1[k]) * (x1[k] - x0[k])
        x0 = np.concatenate([x0, xc])
        y0 = np.concatenate([y0, np.zeros(len(k))])
        x1 = np.concatenate([x1, x1[k]])
        y1 = np.concatenate([y1, y1[k]])
        x1[k] = xc
        y1[k] = 0.0
    # integral of rho |rho| dx along each straight piece (it keeps its sign)
    total = np.sum(np.sign(y0 + y1) * (x1 - x0) * (y0 * y0 + y0 * y1 + y1 * y1)) / 3.0
    return float(-0.5 * math.pi * total)


# ---------------------------------------------------------------------------
# the flow, in an axis frame: axis = x axis, the tips are vertices on it
# ---------------------------------------------------------------------------

def gauss_curvature(q: np.ndarray, tips: tuple[int, int] | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss curvature of the surface of revolution of a closed meridian.

    ``q``: positively oriented convex polygon; the axis of revolution is the
    x axis and the two tips (the vertices of largest and smallest x) lie on
    it, at indices ``tips`` (default ``(0, len(q) // 2)``).  Returns ``(K,
    normal, D)`` per vertex: ``K = kappa * D``, the outward unit normal, and
    ``D = n_rho / rho``, the normal curvature of the parallel circle
    (``kappa`` on the tips, where the normal is along the axis)."""
    n = len(q)
    i0, i1 = (0, n // 2) if tips is None else tips
    prev, nxt = _prv(q), _nxt(q)
    a, b, c = q - prev, nxt - q, nxt - prev
    la, lb, lc = (np.hypot(v[:, 0], v[:, 1]) for v in (a, b, c))
    kappa = 2.0 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) / (la * lb * lc)
    nrm = np.column_stack([c[:, 1], -c[:, 0]]) / lc[:, None]
    y = q[:, 1].copy()
    y[[i0, i1]] = 1.0
    D = nrm[:, 1] / y
    D[[i0, i1]] = kappa[[i0, i1]]
    sx = 1.0 if q[i0, 0] > q[i1, 0] else -1.0
    nrm[i0] = (sx, 0.0)
    nrm[i1] = (-sx, 0.0)
    D = np.maximum(D, 0.0)          # >= 0 on a convex meridian; guards round-off
    return kappa * D, nrm, D


def _resample(q: np.ndarray, tips: tuple[int, int], n: int, spline: bool) -> np.ndarray:
    """``n`` vertices, ``n/2`` equal chord-length steps on each half; the
    tips ``q[tips[0]]`` (largest x) and ``q[tips[1]]`` become vertices ``0``
    and ``n/2``."""
    i0, i1 = tips
    q = np.roll(q, -i0, axis=0)
    tip = (i1 - i0) % len(q)
    closed = np.vstack([q, q[:1]])
    s = np.concatenate([[0.0], np.cumsum(_segments(q))])
    h = n // 2
    st = np.concatenate([np.linspace(0.0, s[tip], h, endpoint=False),
                         np.linspace(s[tip], s[-1], h, endpoint=False)])
    if spline:
        out = CubicSpline(s, closed, bc_type="periodic")(st)
    else:
        out = np.column_stack([np.interp(st, s, closed[:, 0]), np.interp(st, s, closed[:, 1])])
    out[0] = q[0]
    out[h] = q[tip]
    out[[0, h], 1] = 0.0
    return out


def _uneven(q: np.ndarray, tips: tuple[int, int], tol: float) -> bool:
    seg = np.roll(_segments(q), -tips[0])
    k = (tips[1] - tips[0]) % len(q)
    return any(np.abs(half / half.mean() - 1.0).max() > tol for half in (seg[:k], seg[k:]))


def _reframe(q: np.ndarray, tips: tuple[int, int], frame: _Frame):
    """Keep the axis on the tips: when a vertex other than a tip has become
    the most extreme along the axis, turn and shift the frame so that the
    new extreme vertices lie on the axis, until the chord between them is a
    double normal (both ends extreme along it)."""
    for _ in range(16):
        ir, il = int(np.argmax(q[:, 0])), int(np.argmin(q[:, 0]))
        if (ir, il) == tips:
            return q, tips, frame
        d = q[ir] - q[il]
        local = _Frame(0.5 * (q[ir] + q[il]), d)
        q = local.from_world(q)
        q[[ir, il], 1] = 0.0
        frame = _Frame(frame.to_world(local.o[None])[0], frame.to_world(local.u[None])[0] - frame.o)
        tips = (ir, il)
    raise RuntimeError("the axis of revolution did not settle")


def _prepare(poly, n_vertices):
    p = _polygon(poly)
    n = len(p) if n_vertices is None else int(n_vertices)
    n += n % 2
    if n < 8:
        raise ValueError("n_vertices must be at least 8")
    o, u, i, j = kernel_axis(p)
    frame = _Frame(o, u)
    q = frame.from_world(p)
    q[[i, j], 1] = 0.0
    return p, frame, _resample(q, (j, i), n, spline=False)


def _evolve(q, frame, c, safety, resample_tol, t_end=None, v_target=None, ref=None):
    """Explicit steps of ``v = c K`` until time ``t_end`` or until the
    volume about the axis ``ref`` falls to ``v_target``.  Returns ``(q,
    frame, t, steps, resamples)``."""
    n = len(q)
    tips = (0, n // 2)
    t, steps, resamples = 0.0, 0, 0

    def volume(qq, fr):
        R, off = fr.into(ref)
        return _volume(qq @ R.T + off)

    while True:
        if steps >= MAX_STEPS:
            raise RuntimeError("abrasion did not reach its target within the step limit")
        K, nrm, D = gauss_curvature(q, tips)
        seg = _segments(q)
        ds = np.minimum(seg, _prv(seg))
        dt = safety * float(np.min(ds * ds / (c * np.maximum(D, 1e-300))))
        move = (c * K)[:, None] * nrm

        def advance(tau, q=q, move=move, tips=tips):
            out = q - tau * move
            out[list(tips), 1] = 0.0
            return out

        if t_end is not None and t + dt >= t_end:
            return advance(t_end - t), frame, t_end, steps + 1, resamples
        q1 = advance(dt)
        if v_target is not None and volume(q1, frame) <= v_target:
            tau = brentq(lambda x: volume(advance(x), frame) - v_target, 0.0, dt,
                         xtol=1e-16, rtol=4 * np.finfo(float).eps)
            return advance(tau), frame, t + tau, steps + 1, resamples
        q, t, steps = q1, t + dt, steps + 1
        q, tips, frame = _reframe(q, tips, frame)
        if _uneven(q, tips, resample_tol):
            r = _resample(q, tips, n, spline=True)
            if v_target is None or volume(r, frame) > v_target:
                q, tips, resamples = r, (0, n // 2), resamples + 1


def gauss_curvature_flow(poly, time: float, *, c: float = 1.0, n_vertices: int | None = None,
                         safety: float = SAFETY, resample_tol: float = RESAMPLE_TOL) -> np.ndarray:
    """The outline after ``time`` of Firey's flow ``v = c K`` (as in
    :func:`abrade`).  Returns the polygon in the input's coordinates
    (``n_vertices``, default as many as the input, rounded up to even)."""
    if not time >= 0:
        raise ValueError("time must be >= 0")
    if not c > 0:
        raise ValueError("c must be positive")
    _, frame, q = _prepare(poly, n_vertices)
    if time > 0:
        q, frame, *_ = _evolve(q, frame, c, safety, resample_tol, t_end=float(time))
    return frame.to_world(q)


def abrade(poly, fraction: float, *, n_vertices: int | None = None, c: float = 1.0,
           safety: float = SAFETY, resample_tol: float = RESAMPLE_TOL) -> WearResult:
    """Wear a convex outline by Firey's Gauss-curvature flow until
    ``fraction`` of its revolved volume is gone.

    ``poly``: the outline, any position and orientation (the axis is its
    longest chord; see the module docstring).  ``fraction``: the volume
    fraction to remove, ``0 < fraction < 1``.  ``n_vertices``: vertices of
    the worn outline (default as many as the input, rounded up to even).
    ``c`` only rescales ``time``.  Raises ``ValueError`` for a fraction
    outside (0, 1)."""
    fraction = float(fraction)
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must be in (0, 1), got {fraction:g}")
    if not c > 0:
        raise ValueError("c must be positive")
    p, frame, q = _prepare(poly, n_vertices)
    ref = _Frame(frame.o, frame.u)
    v0 = _volume(ref.from_world(p))
    target = (1.0 - fraction) * v0
    if _volume(q) <= target:
        raise ValueError(f"fraction {fraction:g} is below the resolution of a "
                         f"{len(q)}-vertex outline; use more vertices")
    q, frame, t, steps, resamples = _evolve(q, frame, c, safety, resample_tol,
                                            v_target=target, ref=ref)
    out = frame.to_world(q)
    v1 = _volume(ref.from_world(out))
    return WearResult(outline=out, volume_before=v0, volume_after=v1,
                      removed_fraction=1.0 - v1 / v0, time=t, steps=steps, resamples=resamples,
                      axis=ref.as_tuple(), flow_axis=frame.as_tuple())
