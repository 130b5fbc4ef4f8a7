"""One photo in memory -> kernels and counts.  No file access here."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .measure import Outline, measure_pixels, measure_subpixel
from .reference import Reference, ReferenceError, find_reference, from_scale
from .segment import (SegmentOptions, background, best_partition, detach_threads, fill_holes, foreground,
                      quick_shape, to_gray)

EXPECTED_KERNEL_AREA_MM2 = math.pi / 4 * 6.6 * 2.2  # used only when a photo has no clear single kernel
MIN_THICKNESS_PX = 3.0  # below this an object is a line whatever the scale (see SegmentOptions.min_thickness_mm)
THREAD_MIN_PX = 9.0     # the disc that cuts threads off kernels is at least this wide (blur widens any line)


class AnalysisError(Exception):
    """A photo that cannot be measured; the message is one line.

    ``candidates`` holds the reference candidates that were measured, if any.
    """

    def __init__(self, message: str, candidates=None):
        super().__init__(message)
        self.candidates = list(candidates or [])


@dataclass
class MeasureOptions:
    ref_shape: str = "square"
    ref_mm: float = 15.0
    ref_pick: str | None = None
    mm_per_px: float | None = None
    dpi: float | None = None
    subpixel: bool = True
    downscale: float = 1.0
    segment: SegmentOptions = field(default_factory=SegmentOptions)


@dataclass
class ImageAnalysis:
    reference: Reference
    kernels: list[dict]
    outlines: list[np.ndarray]
    n_edge: int = 0
    n_debris: int = 0
    n_rejected: int = 0
    rejected: list[str] = field(default_factory=list)
    threshold: float = float("nan")


def _objects(mask: np.ndarray, n: int, lab: np.ndarray, stats: np.ndarray, mpp: float,
             so: SegmentOptions, res: ImageAnalysis) -> tuple[list[int], list[int]]:
    """Labels of the objects worth a look, inside the frame and touching it; debris is counted.

    Debris (``n_debris``): smaller than ``min_area_mm2``, or nowhere as
    thick as ``min_thickness_mm`` (a scratch, a hair, a thread: no disc of
    that diameter, rounded up to whole pixels, fits inside).  Area
    and frame come from the component table, thickness from one erosion of
    the whole mask, so thousands of specks cost no per-object work.
    """
    H, W = mask.shape
    ids = np.arange(1, n)
    big = ids[stats[1:, cv2.CC_STAT_AREA] >= so.min_area_mm2 / (mpp * mpp)]
    if big.size:
        t = max(so.min_thickness_mm / mpp, MIN_THICKNESS_PX)
        k = int(math.ceil(t - 1e-9))
        core = cv2.erode(mask.view(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
        thick = np.bincount(lab[core.view(bool)], minlength=n) > 0
        big = big[thick[big]]
    res.n_debris += int(n - 1 - big.size)
    x, y, bw, bh = (stats[big, k] for k in range(4))
    edge = (x == 0) | (y == 0) | (x + bw >= W) | (y + bh >= H)
    return [int(i) for i in big[~edge]], [int(i) for i in big[edge]]


def _components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """The 8-connected components of a photo's mask: (count, labels, stats).

    16-bit labels when they suffice (half the memory to write: a large photo
    labels in half the time), 32-bit ones when OpenCV says they overflow; the
    labels are the same either way.
    """
    try:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8, ltype=cv2.CV_16U)
    except cv2.error:   # more than 65535 components
        n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    return n, lab, stats


def _one_part(m: np.ndarray) -> bool:
    """Whether a mask is one connected part (others, if any, under a tenth of the largest)."""
    n, _, st, _ = cv2.connectedComponentsWithStats(m.view(np.uint8), connectivity=8)
    if n < 2:
        return False
    a = np.sort(st[1:, cv2.CC_STAT_AREA])
    return a.size == 1 or a[-2] < 0.1 * a[-1]


def _shapes(lab: np.ndarray, stats: np.ndarray, inside: list[int], edge: list[int], thread_px: float,
            min_px: float, so: SegmentOptions, res: ImageAnalysis) -> list[tuple]:
    """First pass: the shape of every object, with threads cut off.

    An object that is not kernel-shaped (solidity below ``cluster_solidity``
    or elongation above 5) may be a kernel with a scratch across it, or one
    joined to the frame or to another kernel by a scratch: its threads are
    cut off (:func:`detach_threads`), each piece left is an object of its
    own, judged by its shape without the stubs of threads, and each thread
    is counted as debris.  Objects (and pieces) touching the frame are
    counted in ``n_edge``.
    Returns ``(label, crop box, mask, area, solidity, aspect, rectangle fill,
    thread mask or None)`` per object.
    """
    H, W = lab.shape
    m = 4
    info = []
    n_inside = len(inside)
    for k, i in enumerate(inside + edge):
        x, y, bw, bh, _ = (int(v) for v in stats[i])
        X0, Y0 = max(x - m, 0), max(y - m, 0)
        X1, Y1 = min(x + bw + m, W), min(y + bh + m, H)
        own = fill_holes(lab[Y0:Y1, X0:X1] == i)
        a, sol, asp, fill = quick_shape(own)
        if not (sol < so.cluster_solidity or asp > 5.0):
            if k < n_inside:
                info.append((i, (X0, Y0, X1, Y1), own, a, sol, asp, fill, None))
            else:
                res.n_edge += 1
            continue
        # not a kernel's shape: a scratch across a kernel, stubs of scratches, or a cluster
        pieces, thread, n_threads = detach_threads(own, thread_px, min_px)
        res.n_debris += n_threads   # a scratch across a kernel is debris like the specks of other scratches
        for piece, core in pieces:
            if ((X0 == 0 and piece[:, 0].any()) or (Y0 == 0 and piece[0].any())
                    or (X1 == W and piece[:, -1].any()) or (Y1 == H and piece[-1].any())):
                res.n_edge += 1
                continue
            # judged by its shape without the stubs of threads, unless the opening cut it in parts (a neck)
            shape = quick_shape(core)[1:] if _one_part(core) else quick_shape(piece)[1:]
            info.append((i, (X0, Y0, X1, Y1), piece, float(piece.sum())) + shape + (thread,))
    return info


def analyze(rgb: np.ndarray, opts: MeasureOptions | None = None) -> ImageAnalysis:
    """Find the scale, segment and measure every kernel of one photo."""
    opts = opts or MeasureOptions()
    so = opts.segment
    gray = to_gray(rgb)
    if opts.downscale and opts.downscale > 1.0:
        h, w = gray.shape
        gray = cv2.resize(gray, (int(round(w / opts.downscale)), int(round(h / opts.downscale))),
                          interpolation=cv2.INTER_AREA)
    up = opts.downscale if opts.downscale and opts.downscale > 1.0 else 1.0
    sd = float(gray[::4, ::4].std())
    if sd < 2.0:
        raise AnalysisError(f"blank frame: no contrast (grey level spread {sd:.2f})")
    if opts.mm_per_px is not None or opts.dpi is not None:
        ref = from_scale(opts.mm_per_px, opts.dpi)
        ref = Reference(ref.shape, ref.mm_per_px * up, ref.size_px, None, None, how=ref.how)
    else:
        try:
            ref = find_reference(gray, opts.ref_shape, opts.ref_mm, opts.ref_pick)
        except ReferenceError as exc:
            raise AnalysisError(str(exc), exc.candidates) from None
    mpp = ref.mm_per_px
    H, W = gray.shape
    bg = background(gray, mpp, so)
    mask, thr, _ = foreground(gray, bg)
    for c in ref.candidates:  # every reference candidate, used or not, is kept out of the kernels
        q = np.round(c.polygon - 0.5).astype(np.int32)
        x0, y0 = np.maximum(q.min(axis=0) - 5, 0)
        x1, y1 = np.minimum(q.max(axis=0) + 6, (W, H))
        rm = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillPoly(rm, [q - (x0, y0)], 1)
        rm = cv2.dilate(rm, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
        mask[y0:y1, x0:x1] &= rm == 0
    n, lab, stats = _components(mask)
    px2 = mpp * mpp
    res = ImageAnalysis(ref, [], [], threshold=thr)
    inside, edge = _objects(mask, n, lab, stats, mpp, so, res)
    # the disc that cuts threads off: 0.35 mm, at least 9 px, at most 0.4 kernel widths (low resolution)
    thread_px = min(max(so.thread_mm / mpp, THREAD_MIN_PX), 0.4 * so.kernel_width_mm / mpp)
    info = _shapes(lab, stats, inside, edge, thread_px, so.min_area_mm2 / px2, so, res)
    # a whole kernel: the upper quartile of the clearly convex objects with a
    # kernel's elongation (broken kernels and fragments pull a median down;
    # side-by-side clusters are not convex, end-to-end ones too elongated)
    singles = [(t[3], t[5]) for t in info if t[4] >= 0.93 and 1.5 <= t[5] <= 5.0]
    if len(singles) >= 3:
        typical = float(np.percentile([s_[0] for s_ in singles], 75))
        typical_aspect = float(np.median([s_[1] for s_ in singles]))
    else:
        typical = EXPECTED_KERNEL_AREA_MM2 / px2
        typical_aspect = 3.0
    half_w = 0.5 * so.kernel_width_mm / mpp * math.sqrt(typical * px2 / EXPECTED_KERNEL_AREA_MM2)
    kid = 0
    for i, (X0, Y0, X1, Y1), own, a, sol, asp, fill, thread in info:
        if a > so.max_object_factor * typical:
            res.n_rejected += 1
            res.rejected.append("object far larger than a kernel")
            continue
        if sol >= 0.93 and asp < 1.4 and a > 2.0 * typical:
            res.n_rejected += 1
            res.rejected.append("round object (coin, cap), not a kernel")
            continue
        if fill > 0.9 and a > 3.0 * typical:
            res.n_rejected += 1
            res.rejected.append("rectangular object (label, paper), not a kernel")
            continue
        pieces = [own]
        is_split = False
        # a cluster: too big, not convex, or far more elongated than a kernel (end to end)
        clustered = (a > so.cluster_area_factor * typical or sol < so.cluster_solidity
                     or asp > 1.7 * typical_aspect)
        lc = lab[Y0:Y1, X0:X1]
        crop = gray[Y0:Y1, X0:X1]
        foreign = (lc > 0) & (lc != i)
        if thread is not None:  # the threads cut off, and the other pieces of the object
            foreign |= thread | ((lc == i) & ~own)
        if clustered and so.split:
            pieces = best_partition(own, crop, foreign, float(bg[(Y0 + Y1) // 2, (X0 + X1) // 2]),
                                     typical, half_w, so)
            is_split = len(pieces) > 1
            if not is_split and a > so.cluster_area_factor * typical:
                res.n_rejected += 1
                res.rejected.append("touching kernels that could not be split")
                continue
        for pi, piece in enumerate(pieces):
            others = foreign.copy()
            for pj, other in enumerate(pieces):
                if pj != pi:
                    others |= other
            # measure in the piece's own box, not the whole cluster's
            rr, cc = np.nonzero(piece)
            r0, r1 = max(rr.min() - 6, 0), min(rr.max() + 7, piece.shape[0])
            c0, c1 = max(cc.min() - 6, 0), min(cc.max() + 7, piece.shape[1])
            sub, sub_o = piece[r0:r1, c0:c1], others[r0:r1, c0:c1]
            o: Outline | None = None
            if opts.subpixel:
                o = measure_subpixel(crop[r0:r1, c0:c1], sub, sub_o, X0 + c0, Y0 + r0,
                                     bg_fallback=float(bg[(Y0 + Y1) // 2, (X0 + X1) // 2]))
            if o is None:
                o = measure_pixels(sub, X0 + c0, Y0 + r0)
            kid += 1
            res.kernels.append({
                "kernel_id": kid,
                "x_px": o.x * up, "y_px": o.y * up,
                "major_mm": o.major * mpp, "minor_mm": o.minor * mpp,
                "feret_mm": o.feret * mpp, "min_feret_mm": o.min_feret * mpp,
                "area_mm2": o.area * px2,
                "aspect": o.major / o.minor if o.minor > 0 else float("nan"),
                "solidity": o.solidity, "split": is_split, "angle_deg": o.angle,
            })
            res.outlines.append(o.polygon * up)
    return res
