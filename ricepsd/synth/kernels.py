"""Rice kernel outlines, broken kernels, size draws, wear and touching clusters.

Outlines are in mm in the kernel's own frame (long axis along +x); the scene
places them in pixel coordinates.
"""
from __future__ import annotations

import math

import numpy as np

from ..synth_wear import abrade, kernel_axis, revolved_volume
from .shapes import as_poly, ccw, centroid, clip_halfplane, polygon_area, polygons_intersect, transform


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
        p = clip_halfplane(p, nrm, cval)
    xmin, ymin = p.min(axis=0)
    xmax, ymax = p.max(axis=0)
    p = np.column_stack([(p[:, 0] - 0.5 * (xmin + xmax)) * (length / (xmax - xmin)),
                         (p[:, 1] - 0.5 * (ymin + ymax)) * (width / (ymax - ymin))])
    return ccw(p - centroid(p))


def break_outline(poly, rng: np.random.Generator, *, keep: str = "larger",
                  position: tuple[float, float] = (0.3, 0.7),
                  max_tilt_deg: float = 20.0) -> np.ndarray:
    """A broken kernel: the outline cut by a random chord.

    The chord crosses the long axis (x, in the kernel frame of
    :func:`kernel_outline`) at a fraction drawn uniformly from ``position``
    of the length, tilted by up to ``max_tilt_deg`` from the perpendicular.
    ``keep`` is ``"larger"``, ``"smaller"`` or ``"random"``.  The piece keeps
    the coordinates of the whole kernel (it is not re-centred)."""
    p = ccw(as_poly(poly))
    xmin, xmax = p[:, 0].min(), p[:, 0].max()
    f = rng.uniform(*position)
    x_cut = xmin + f * (xmax - xmin)
    tilt = math.radians(rng.uniform(-max_tilt_deg, max_tilt_deg))
    n = np.array([math.cos(tilt), math.sin(tilt)])
    cval = float(n @ np.array([x_cut, 0.0]))
    a = clip_halfplane(p, n, cval)
    b = clip_halfplane(p, -n, -cval)
    if keep == "random":
        keep = "larger" if rng.random() < 0.5 else "smaller"
    if keep not in ("larger", "smaller"):
        raise ValueError("keep must be 'larger', 'smaller' or 'random'")
    aa, ab = polygon_area(a), polygon_area(b)
    big, small = (a, b) if aa >= ab else (b, a)
    return ccw(big if keep == "larger" else small)


def draw_size(rng, spec, n, lo_frac=0.5):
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


def kernel_local(rng, L, W, broken, keep, n_vertices):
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
    f = draw_size(rng, (mean, sd), n, lo_frac=0.1)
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


def build_cluster(rng, members, max_overlap_mm):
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
            base = transform(pk, ang, start)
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


