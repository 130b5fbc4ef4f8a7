"""One photo in memory -> kernels and counts.  No file access here."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .measure import Outline, measure_pixels, measure_subpixel
from .reference import Reference, ReferenceError, find_reference, from_scale
from .segment import SegmentOptions, background, fill_holes, foreground, split_cluster, to_gray

EXPECTED_KERNEL_AREA_MM2 = math.pi / 4 * 6.6 * 2.2  # used only when a photo has no clear single kernel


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


def _quick_shape(own: np.ndarray) -> tuple[float, float, float, float]:
    """(area, solidity, moment aspect, rectangle fill) of a mask, pixel accuracy."""
    cnts, _ = cv2.findContours(own.view(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(cnts, key=cv2.contourArea)
    a = float(own.sum())
    hull = cv2.convexHull(c)
    ha = cv2.contourArea(hull) + 0.5 * cv2.arcLength(hull, True) + math.pi  # pixel-square hull
    sol = min(a / ha, 1.0) if ha > 0 else 1.0
    m = cv2.moments(own.view(np.uint8), binaryImage=True)
    mu20, mu02, mu11 = m["mu20"] / a, m["mu02"] / a, m["mu11"] / a
    d = math.sqrt((mu20 - mu02) ** 2 + 4 * mu11 ** 2)
    l1, l2 = (mu20 + mu02 + d) / 2 + 1 / 12, (mu20 + mu02 - d) / 2 + 1 / 12
    aspect = math.sqrt(l1 / max(l2, 1e-9))
    (_, _), (rw, rh), _ = cv2.minAreaRect(c)
    fill = a / max((rw + 1) * (rh + 1), 1.0)
    return a, sol, aspect, fill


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
    if ref.candidates:  # every reference candidate, used or not, is kept out of the kernels
        rm = np.zeros(mask.shape, np.uint8)
        cv2.fillPoly(rm, [np.round(c.polygon - 0.5).astype(np.int32) for c in ref.candidates], 1)
        rm = cv2.dilate(rm, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
        mask &= rm == 0
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    px2 = mpp * mpp
    res = ImageAnalysis(ref, [], [], threshold=thr)
    min_px = so.min_area_mm2 / px2
    cand = []
    for i in range(1, n):
        x, y, bw, bh, a = (int(v) for v in stats[i])
        if a < min_px:
            res.n_debris += 1
            continue
        if x == 0 or y == 0 or x + bw >= W or y + bh >= H:
            res.n_edge += 1
            continue
        cand.append(i)
    # first pass: shape of every candidate, typical single-kernel area
    m = 4
    info = []
    for i in cand:
        x, y, bw, bh, _ = (int(v) for v in stats[i])
        X0, Y0 = max(x - m, 0), max(y - m, 0)
        X1, Y1 = min(x + bw + m, W), min(y + bh + m, H)
        lc = lab[Y0:Y1, X0:X1]
        own = fill_holes(lc == i)
        a, sol, asp, fill = _quick_shape(own)
        info.append((i, (X0, Y0, X1, Y1), own, a, sol, asp, fill))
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
    for i, (X0, Y0, X1, Y1), own, a, sol, asp, fill in info:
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
        if clustered and so.split:
            pieces = _best_partition(own, crop, foreign, float(bg[(Y0 + Y1) // 2, (X0 + X1) // 2]),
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


def _piece_score(piece: np.ndarray, typical: float) -> float:
    """+1 for a whole kernel, 0 for a kernel-like fragment (a broken kernel or half a kernel), -1 otherwise."""
    a, sol, _, _ = _quick_shape(piece)
    if not (0.3 * typical <= a <= 1.6 * typical and sol >= 0.88):
        return -1.0
    return 1.0 if a >= 0.55 * typical else 0.0


def _best_partition(own, crop, foreign, bg_level, typical, half_w, so) -> list[np.ndarray]:
    """Split a cluster by the method whose pieces look most like kernels.

    Candidates: cuts between the outline's notches (:func:`split_concave`),
    the distance/brightness watershed (:func:`split_cluster`) and no split at
    all.  Each piece scores +1 when it has a whole kernel's area (0.55 to 1.6
    typical kernels) and convexity (solidity >= 0.88), 0 when it is a
    convex fragment of 0.3 to 0.55 kernels (a broken kernel, or half of one
    cut by mistake), and -1 otherwise; the best total wins, ties going to the
    notch cuts, then to fewer pieces.
    """
    from .measure import edge_levels
    from .segment import split_concave

    def is_cluster(m):
        a_, sol_, _, _ = _quick_shape(m)
        return a_ > so.cluster_area_factor * typical or sol_ < so.cluster_solidity

    def watershed_parts():
        lv = edge_levels(crop, own, foreign, bg_level)
        return _merge_pieces(split_cluster(own, half_w, crop, lv, min_piece_px=0.15 * typical), typical)

    concave = split_concave(own, half_w, is_cluster, min_piece_px=0.25 * typical, kernel_px=typical)
    if len(concave) > 1 and all(_piece_score(p_, typical) == 1.0 for p_ in concave):
        return concave  # every piece is a kernel: nothing can score higher
    best, best_key = None, None
    for rank, parts in enumerate((concave, watershed_parts(), [own])):
        sc = sum(_piece_score(p_, typical) for p_ in parts)
        key = (sc, -rank)
        if best_key is None or key > best_key:
            best, best_key = parts, key
    return best


def _merge_pieces(labels: np.ndarray, typical: float) -> list[np.ndarray]:
    """Watershed pieces, with over-split ones merged back.

    Two neighbouring pieces are merged when their union is convex (solidity of
    the pixel hull >= 0.92) and not larger than 1.4 typical kernels, or when a
    piece is smaller than 0.3 of a typical kernel (a fragment of a split, not
    a kernel).
    """
    ids = [v for v in np.unique(labels) if v > 0]
    pieces = [labels == v for v in ids]
    k3 = np.ones((3, 3), np.uint8)
    changed = True
    while changed and len(pieces) > 1:
        changed = False
        order = sorted(range(len(pieces)), key=lambda j: pieces[j].sum())
        for a_ in order:
            pa = pieces[a_]
            grown = cv2.dilate(pa.view(np.uint8), k3).astype(bool)
            best = None
            for b_ in range(len(pieces)):
                if b_ == a_ or not (grown & pieces[b_]).any():
                    continue
                u = pa | pieces[b_]
                ua, usol, _, _ = _quick_shape(u)
                small = pa.sum() < 0.3 * typical
                if small or (usol >= 0.92 and ua <= 1.4 * typical):
                    if best is None or usol > best[1]:
                        best = (b_, usol)
            if best is not None:
                b_ = best[0]
                pieces[b_] = pieces[b_] | pa
                del pieces[a_]
                changed = True
                break
    return pieces
