"""Finding the scale: a white reference square, strip or disc, or a given dpi / mm per px.

The reference is looked for among the bright objects of a reduced copy of the
photo by its shape alone (a filled rectangle or disc, far larger than a
kernel), then measured at full resolution with the sub-pixel outline of
:mod:`ricepsd.measure`: the side of a square is the square root of its
sub-pixel area, which is insensitive to blur and to the exact threshold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .measure import measure_subpixel
from .segment import median


PICKS = ("largest", "smallest", "left", "right", "top", "bottom")
# systematic uncertainty of one sub-pixel edge's position (px), added to the fit's: the half-level edge
# of a blurred, pixel-sampled straight edge is within about 0.1 px of the true one (the benchmark's worst
# scale error, 0.046 % of a 180 px square, is 0.08 px on the side)
EDGE_BIAS_PX = 0.1
EDGE_CORRELATION = 2.0  # outline points per independent edge sample (neighbours share pixels)
AGREE_SIGMAS = 3.0     # candidates agree when they differ by at most this many combined standard errors


class ReferenceError(Exception):
    """No usable reference in a photo; the message says why and what to do.

    ``candidates`` lists the measured candidates when there were some.
    """

    def __init__(self, message: str, candidates=None):
        super().__init__(message)
        self.candidates = list(candidates or [])


@dataclass
class Candidate:
    """One object of the requested shape, measured at full resolution."""
    size_px: float          # side (square), length (strip) or diameter (disc)
    sigma_px: float         # standard error of size_px (see :func:`_size_sigma`)
    x_px: float             # centroid, image px
    y_px: float
    polygon: np.ndarray
    bbox: tuple[int, int, int, int]

    def text(self, scale: float = 1.0) -> str:
        return f"{self.size_px * scale:.1f}px@({self.x_px * scale:.0f},{self.y_px * scale:.0f})"


@dataclass
class Reference:
    shape: str
    mm_per_px: float
    size_px: float          # side (square), length (strip) or diameter (disc); the mean when several are used
    polygon: np.ndarray | None  # outline in image px, None for a given scale (the first used candidate)
    bbox: tuple[int, int, int, int] | None  # x0, y0, x1, y1 (exclusive) in px
    candidates: list[Candidate] = field(default_factory=list)
    used: list[int] = field(default_factory=list)   # indices of the candidates the scale comes from
    sigma_px: float = float("nan")                   # standard error of size_px
    how: str = ""           # "given", "dpi", "only candidate", "mean of N", "--ref-pick NAME"

    @property
    def rel_uncertainty(self) -> float:
        return self.sigma_px / self.size_px if self.size_px > 0 else float("nan")

    @property
    def best_single_rel_uncertainty(self) -> float:
        """The smallest relative standard error of any one candidate (what one reference would give)."""
        r = [c.sigma_px / c.size_px for c in self.candidates if c.size_px > 0]
        return min(r) if r else float("nan")

    @property
    def polygons(self) -> list[np.ndarray]:
        return [self.candidates[i].polygon for i in self.used]


def from_scale(mm_per_px: float | None = None, dpi: float | None = None) -> Reference:
    if dpi is not None:
        mm_per_px = 25.4 / dpi
    return Reference("given" if dpi is None else "dpi", float(mm_per_px), float("nan"), None, None,
                     how="given" if dpi is None else "dpi")


def _reduced(gray: np.ndarray, max_side: int = 1200) -> tuple[np.ndarray, float]:
    h, w = gray.shape
    f = max(1.0, max(h, w) / max_side)
    if f == 1.0:
        return gray, 1.0
    small = cv2.resize(gray, (int(round(w / f)), int(round(h / f))), interpolation=cv2.INTER_AREA)
    return small, f


def _bright_mask(small: np.ndarray) -> np.ndarray:
    g = cv2.GaussianBlur(small, (0, 0), 1.0)
    g8 = np.clip(g, 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(g8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return g8 > t


def _candidates(small: np.ndarray, shape: str):
    mask = _bright_mask(small).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return [], 0.0
    areas = stats[1:, cv2.CC_STAT_AREA].astype(float)
    # the typical object without the largest one (which may be the reference itself)
    rest = np.sort(areas)[:-1]
    rest = rest[rest >= 20]
    typical = float(np.median(rest)) if rest.size else 0.0
    h, w = small.shape
    out = []
    for i in range(1, n):
        a = float(stats[i, cv2.CC_STAT_AREA])
        if a < 200:  # under ~14 x 14 px in the reduced copy: cannot be measured well
            continue
        x, y, bw, bh = stats[i, :4]
        if x == 0 or y == 0 or x + bw >= w or y + bh >= h:
            continue
        comp = (lab[y:y + bh, x:x + bw] == i).astype(np.uint8)
        cnts, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        c = max(cnts, key=cv2.contourArea)
        (_, _), (rw, rh), _ = cv2.minAreaRect(c)
        long_, short = max(rw, rh), max(min(rw, rh), 1e-6)
        aspect = long_ / short
        fill_rect = a / max(rw * rh, 1e-6)
        (_, _), rad = cv2.minEnclosingCircle(c)
        fill_circle = a / (math.pi * rad * rad)
        if shape == "square":
            ok = fill_rect > 0.9 and aspect < 1.15
            score = fill_rect - abs(aspect - 1)
        elif shape == "strip":
            ok = fill_rect > 0.9 and aspect >= 1.5
            score = fill_rect
        else:  # disc
            ok = fill_circle > 0.88 and aspect < 1.12
            score = fill_circle
        if ok and a >= 3.0 * typical:
            out.append((score, a, i, (x, y, bw, bh)))
    return out, typical


def find_reference(gray: np.ndarray, shape: str = "square", ref_mm: float = 15.0,
                   pick: str | None = None) -> Reference:
    """Locate and measure the reference object(s) in a grey photo (float array).

    Every candidate of the requested shape is measured (``Reference.candidates``).
    One candidate is used as it is.  Several are averaged (weighted by their
    inverse variance) when every pair agrees within ``AGREE_SIGMAS`` combined
    standard errors; when they do not, :class:`ReferenceError` names their sizes
    and the ways out, unless ``pick`` (one of ``PICKS``) says which one to use.
    """
    if shape not in ("square", "strip", "disc"):
        raise ValueError(f"unknown reference shape {shape!r}: use square, strip or disc")
    if not ref_mm > 0:
        raise ValueError(f"reference size must be positive, got {ref_mm!r}")
    if pick is not None and pick not in PICKS:
        raise ValueError(f"--ref-pick must be one of {', '.join(PICKS)}, got {pick!r}")
    small, f = _reduced(gray)
    cands, _ = _candidates(small, shape)
    if not cands:
        raise ReferenceError(
            f"no reference {shape} found (looked for a bright filled {shape} at least 3x larger than a kernel, "
            "not touching the border); put one in the photo or give --mm-per-px / --dpi")
    cands.sort(key=lambda c: (-c[1]))  # largest first
    measured: list[Candidate] = []
    first_problem = None
    for _, _, _, box in cands:
        try:
            measured.append(_measure_candidate(gray, f, box, shape))
        except ReferenceError as exc:
            first_problem = first_problem or exc
    if not measured:
        raise first_problem
    measured.sort(key=lambda c: (c.y_px, c.x_px))  # reading order: top to bottom, then left to right
    ref = Reference(shape, float("nan"), float("nan"), None, None, candidates=measured)
    if len(measured) == 1:
        ref.used, ref.how = [0], "only candidate"
    elif pick is not None:
        key = {"largest": lambda c: -c.size_px, "smallest": lambda c: c.size_px, "left": lambda c: c.x_px,
               "right": lambda c: -c.x_px, "top": lambda c: c.y_px, "bottom": lambda c: -c.y_px}[pick]
        ref.used, ref.how = [min(range(len(measured)), key=lambda i: key(measured[i]))], f"--ref-pick {pick}"
    else:
        worst = max(((abs(a.size_px - b.size_px) / math.hypot(a.sigma_px, b.sigma_px), a, b)
                     for j, a in enumerate(measured) for b in measured[j + 1:]), key=lambda t: t[0])
        if worst[0] > AGREE_SIGMAS:
            _, a, b = worst
            sizes = " and ".join(c.text() for c in measured)
            diff = abs(a.size_px - b.size_px) / min(a.size_px, b.size_px) * 100
            err = math.hypot(a.sigma_px, b.sigma_px) / min(a.size_px, b.size_px) * 100
            raise ReferenceError(
                f"{len(measured)} reference {shape}s of different size: {sizes} ({diff:.1f} % apart, "
                f"measurement error {err:.2f} %); choose one with --ref-pick "
                f"{'|'.join(PICKS)}, or give --mm-per-px / --dpi", measured)
        ref.used, ref.how = list(range(len(measured))), f"mean of {len(measured)}"
    used = [measured[i] for i in ref.used]
    w = np.array([1.0 / c.sigma_px ** 2 for c in used])
    ref.size_px = float(np.sum(w * [c.size_px for c in used]) / w.sum())
    ref.sigma_px = float(1.0 / math.sqrt(w.sum()))
    ref.mm_per_px = ref_mm / ref.size_px
    ref.polygon, ref.bbox = used[0].polygon, used[0].bbox
    return ref


def _measure_candidate(gray: np.ndarray, f: float, box, shape: str) -> Candidate:
    x, y, bw, bh = box
    H, W = gray.shape
    m = int(math.ceil(6 * f)) + 4
    X0 = max(int(math.floor(x * f)) - m, 0)
    Y0 = max(int(math.floor(y * f)) - m, 0)
    X1 = min(int(math.ceil((x + bw) * f)) + m, W)
    Y1 = min(int(math.ceil((y + bh) * f)) + m, H)
    crop = gray[Y0:Y1, X0:X1].astype(np.float32)
    g8 = np.clip(cv2.GaussianBlur(crop, (0, 0), 1.0), 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(g8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    bright = (g8 > t).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(bright, connectivity=8)
    if n <= 1:
        raise ReferenceError(f"reference {shape} found in the reduced photo but not at full resolution")
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    own = lab == i
    own = _fill_holes(own)
    others = (lab > 0) & ~own
    o = measure_subpixel(crop, own, others, X0, Y0, bg_fallback=float(median(crop[~own])),
                         grow=3)
    if o is None:
        raise ReferenceError(f"reference {shape} has no clear edge (too blurred or too dark)")
    if shape == "square":
        size = math.sqrt(o.area)
        check = o.area / max(o.min_feret ** 2, 1e-9)
        if not 0.93 < check < 1.07:
            raise ReferenceError(f"reference square is not square at full resolution (area / width^2 = {check:.3f})")
    elif shape == "strip":
        size = math.sqrt(o.area * o.major / max(o.minor, 1e-9))
    else:
        size = 2.0 * math.sqrt(o.area / math.pi)
    return Candidate(size, _size_sigma(o.polygon, shape), o.x, o.y, o.polygon, (X0, Y0, X1, Y1))


def _edge_se(resid: np.ndarray) -> float:
    """Standard error of one straight (or round) edge's mean position, px."""
    n = resid.size
    if n < 4:
        return 1.0
    stat = float(np.sqrt(np.mean(resid ** 2))) * math.sqrt(EDGE_CORRELATION / n)
    return math.hypot(stat, EDGE_BIAS_PX)


def _size_sigma(poly: np.ndarray, shape: str) -> float:
    """Standard error of a reference's size from its outline (the edge fit).

    Square and strip: the outline points along each side (not within 3 px of a
    corner of the minimum-area rectangle) are fitted by a straight line; a
    side's position has the standard error rms residual x sqrt(2 / n points)
    combined with ``EDGE_BIAS_PX``.  A length between two opposite sides has
    the quadrature sum of their errors; a strip's length is the one between its
    ends, a square's side sqrt(area) has half the quadrature sum of its two
    widths' errors.  Disc: the same for the residuals of the radius, doubled.
    """
    p = np.asarray(poly, np.float64)
    if shape == "disc":
        c = p.mean(axis=0)
        r = np.hypot(*(p - c).T)
        return 2.0 * _edge_se(r - r.mean())
    (cx, cy), (w, h), ang = cv2.minAreaRect(p.astype(np.float32))
    t = math.radians(ang)
    e1 = np.array([math.cos(t), math.sin(t)])
    e2 = np.array([-math.sin(t), math.cos(t)])
    d = p - (cx, cy)
    u, v = d @ e1, d @ e2
    hu, hv = 0.5 * w, 0.5 * h
    corner = 3.0
    se = {}
    for name, along, across, half_across, sign in (("+u", u, v, hv, 1), ("-u", u, v, hv, -1),
                                                   ("+v", v, u, hu, 1), ("-v", v, u, hu, -1)):
        sel = (sign * along > 0) & (np.abs(across) < half_across - corner) \
            & (np.abs(sign * along - (hu if name[1] == "u" else hv)) < 3.0)
        a_, b_ = along[sel], across[sel]
        if a_.size < 4:
            se[name] = 1.0
            continue
        A = np.stack([np.ones_like(b_), b_], 1)
        coef, *_ = np.linalg.lstsq(A, a_, rcond=None)
        se[name] = _edge_se(a_ - A @ coef)
    su = math.hypot(se["+u"], se["-u"])   # error of the width along e1 (w)
    sv = math.hypot(se["+v"], se["-v"])   # error of the width along e2 (h)
    if shape == "strip":
        return su if w >= h else sv
    return 0.5 * math.hypot(su, sv)


def _fill_holes(m: np.ndarray) -> np.ndarray:
    inv = (~m).astype(np.uint8)
    n, lab = cv2.connectedComponents(np.pad(inv, 1, constant_values=1), connectivity=4)
    outside = lab[0, 0]
    holes = (lab != outside)[1:-1, 1:-1] & ~m
    return m | holes
