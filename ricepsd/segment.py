"""Foreground, object classes (kernel, debris, edge, other) and cluster splitting.

All sizes are given in mm and turned into pixels with the image's scale, so
the same defaults hold for a phone photo at 7 px/mm and a scan at 50 px/mm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.morphology import h_maxima
from skimage.segmentation import watershed


@dataclass
class SegmentOptions:
    min_area_mm2: float = 1.0        # smaller bright objects are debris (dust, bran, specks)
    background_mm: float = 12.0      # cell size of the background estimate (lighting varies slower)
    split: bool = True               # split touching kernels
    cluster_area_factor: float = 1.45  # objects this much larger than a typical kernel are clusters
    cluster_solidity: float = 0.93   # or less convex than this (single kernels: 0.95-0.98)
    max_object_factor: float = 40.0  # larger bright objects are not kernels
    kernel_width_mm: float = 2.2     # used only until the photo's own kernels say otherwise


def to_gray(rgb: np.ndarray) -> np.ndarray:
    if rgb.ndim == 2:
        return rgb.astype(np.float32)
    if rgb.dtype == np.uint8:
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return (0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]).astype(np.float32)


def background(gray: np.ndarray, mm_per_px: float, opts: SegmentOptions) -> np.ndarray:
    """Smooth background level that ignores every object, large or small.

    Bright objects are first marked by Otsu's threshold (and grown by a few
    px); the background is then the median of the remaining pixels in cells of
    ``background_mm``, cells with too few background pixels filled from their
    neighbours, smoothed and interpolated to full size.  Unlike a grey opening
    this also ignores objects larger than a kernel (a coin, a bottle cap), so
    they stay whole objects instead of turning into background.
    """
    h, w = gray.shape
    cell = max(4, int(round(opts.background_mm / mm_per_px)))
    f = max(1, cell // 8)
    small = cv2.resize(gray, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    g8 = np.clip(small, 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(g8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    obj = (g8 > t).astype(np.uint8)
    obj = cv2.dilate(obj, np.ones((5, 5), np.uint8)).astype(bool)
    sh, sw = small.shape
    c = max(2, cell // f)
    ny, nx = -(-sh // c), -(-sw // c)
    pad = np.full((ny * c, nx * c), np.nan, np.float32)
    pad[:sh, :sw] = np.where(obj, np.nan, small)
    blocks = pad.reshape(ny, c, nx, c).transpose(0, 2, 1, 3).reshape(ny, nx, c * c)
    valid = np.isfinite(blocks).sum(axis=2)
    with np.errstate(all="ignore"):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(blocks, axis=2)
    med[valid < 0.15 * c * c] = np.nan
    if not np.isfinite(med).any():
        med[:] = float(np.median(small))
    med = _fill_nan(med)
    med = cv2.GaussianBlur(med.astype(np.float32), (0, 0), 0.7)
    return cv2.resize(med, (w, h), interpolation=cv2.INTER_LINEAR)


def _fill_nan(a: np.ndarray) -> np.ndarray:
    """Fill NaN cells with the value of the nearest finite cell."""
    bad = ~np.isfinite(a)
    if not bad.any():
        return a
    idx = ndi.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return a[tuple(idx)]


def foreground(gray: np.ndarray, bg: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Object mask from the background-flattened image.

    The mask only has to separate objects from the background; the precise
    edge of each kernel is found later, at sub-pixel accuracy.  Returns
    ``(mask, threshold, noise)``: the threshold is a quarter of the way from
    the background to the typical object contrast (Otsu's split of the
    flattened image), and never below 6 x the background noise (robust sigma).
    """
    top = gray - bg
    step = max(1, int(math.sqrt(top.size / 2e6)))
    sample = top[::step, ::step]
    noise = float(1.4826 * np.median(np.abs(sample - np.median(sample))))
    t8 = np.clip(sample, 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(t8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    above = sample[sample > otsu]
    contrast = float(np.median(above)) if above.size else float(otsu)
    thr = max(0.25 * contrast, 6.0 * noise, 4.0)
    return top > thr, thr, noise


def fill_holes(m: np.ndarray) -> np.ndarray:
    return ndi.binary_fill_holes(m)


def split_cluster(own: np.ndarray, half_width_px: float, gray: np.ndarray | None = None,
                  levels: tuple[float, float] | None = None, min_piece_px: float = 0.0) -> np.ndarray:
    """Split one object's mask into kernels; returns labels (0 = outside).

    Two kinds of evidence separate touching kernels:

    * a neck: the h-maxima of the mask's distance transform give one marker
      per kernel, and the watershed of the distance transform cuts at the neck;
    * a seam: kernels lying side by side have no neck, but a darker line runs
      between them.  The object is thresholded at rising levels (70 % to 110 %
      of the way from the background to the kernel's edge brightness); the
      level that leaves the most bright cores of at least ``min_piece_px``
      pixels gives the markers, and the watershed of the brightness then cuts
      along the seam.

    Whichever finds more kernels wins; the caller merges pieces that are not
    kernels (see ``core._merge_pieces``).
    """
    dist = cv2.distanceTransform(np.pad(own, 1).view(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    h = max(1.0, 0.3 * half_width_px)
    peaks = h_maxima(dist, h) & own
    markers, n = ndi.label(peaks)
    elev = -dist
    if gray is not None and levels is not None and levels[1] > levels[0]:
        b, k = levels
        g = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.0)
        gn = (g - b) / (k - b)
        for c in (0.7, 0.8, 0.9, 1.0, 1.1):
            core, nc = ndi.label(own & (gn > c))
            if nc < 2:
                continue
            sizes = np.bincount(core.ravel())[1:]
            keep = np.nonzero(sizes >= max(min_piece_px, 9))[0] + 1
            if keep.size > n:
                markers = np.where(np.isin(core, keep), core, 0)
                n = keep.size
                elev = -g
    if n < 2:
        return own.astype(np.int32)
    return watershed(elev, markers, mask=own).astype(np.int32)


def _concavities(own: np.ndarray, min_depth: float):
    """Contour points and the convexity defects deeper than ``min_depth`` px."""
    cnts, _ = cv2.findContours(own.view(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cnts:
        return None, []
    c = max(cnts, key=cv2.contourArea)
    if c.shape[0] < 8:
        return c[:, 0, :], []
    hull = cv2.convexHull(c, returnPoints=False)
    try:
        d = cv2.convexityDefects(c, np.sort(hull.ravel()).reshape(-1, 1))
    except cv2.error:
        return c[:, 0, :], []
    if d is None:
        return c[:, 0, :], []
    defects = [(int(f), s_ / 256.0) for _, _, f, s_ in d.reshape(-1, 4) if s_ / 256.0 >= min_depth]
    return c[:, 0, :], defects


def _cut(own: np.ndarray, p, q) -> list[np.ndarray]:
    """Cut a mask along the segment p-q; the cut pixels go back to the nearest piece."""
    m = own.astype(np.uint8).copy()
    cv2.line(m, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), 0, 2)
    n, lab = cv2.connectedComponents(m, connectivity=4)
    if n < 3:
        return [own]
    sizes = np.bincount(lab.ravel())[1:]
    keep = np.argsort(sizes)[::-1][:2] + 1
    lab = np.where(np.isin(lab, keep), lab, 0)
    # give every pixel of the object to the nearest kept piece
    _, idx = ndi.distance_transform_edt(lab == 0, return_indices=True)
    full = lab[tuple(idx)]
    full[~own] = 0
    return [full == v for v in keep]


def _solidity(m: np.ndarray) -> float:
    cnts, _ = cv2.findContours(m.view(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cnts:
        return 0.0
    c = max(cnts, key=cv2.contourArea)
    ha = cv2.contourArea(cv2.convexHull(c)) + 0.5 * cv2.arcLength(cv2.convexHull(c), True) + math.pi
    return min(float(m.sum()) / ha, 1.0) if ha > 0 else 1.0


def _inside(own: np.ndarray, p, q, frac: float = 0.9) -> bool:
    n = int(max(abs(q[0] - p[0]), abs(q[1] - p[1]))) + 1
    xs = np.rint(np.linspace(p[0], q[0], n)).astype(int)
    ys = np.rint(np.linspace(p[1], q[1], n)).astype(int)
    return bool(own[ys, xs].mean() >= frac)


def split_concave(own: np.ndarray, half_width_px: float, is_cluster, min_piece_px: float = 0.0,
                  kernel_px: float = 0.0, depth: int = 0) -> list[np.ndarray]:
    """Recursive split of a cluster at its concavities (the notches where kernels touch).

    Every pair of the six deepest notches whose joining segment runs inside the
    object is tried as a straight cut (and, for each notch, the cut to the
    nearest outline point across the object); the cut whose two pieces are the
    most convex (largest mean solidity, each piece at least ``min_piece_px``)
    wins.  A cut through the middle of a kernel leaves two dented pieces, a cut
    along the contact between two kernels leaves at least one clean kernel, so
    convexity picks the contact.  Pieces that still look like clusters are
    split again, up to five levels.
    """
    if depth > 4 or not is_cluster(own):
        return [own]
    pts, defects = _concavities(own, max(1.5, 0.25 * half_width_px))
    if pts is None or not defects:
        return [own]
    npt = pts.shape[0]
    defects.sort(key=lambda t: -t[1])
    cand = defects[:6]
    cuts = []
    for a in range(len(cand)):
        ia = cand[a][0]
        for b in range(a + 1, len(cand)):
            ib = cand[b][0]
            arc = min(abs(ia - ib), npt - abs(ia - ib))
            if arc >= 4 and np.hypot(*(pts[ia] - pts[ib])) <= 0.7 * arc:
                cuts.append((pts[ia], pts[ib]))
        # the shortest cut from this notch across the object
        k = np.arange(npt)
        arcs = np.minimum(np.abs(k - ia), npt - np.abs(k - ia))
        far = arcs > max(4, npt // 6)
        if far.any():
            d = np.hypot(*(pts[far] - pts[ia]).T)
            j = int(np.argmin(d))
            if d[j] <= 2.6 * half_width_px:
                cuts.append((pts[ia], pts[far][j]))
    best = None
    for p, q in cuts:
        if not _inside(own, p, q):
            continue
        pieces = _cut(own, p, q)
        if len(pieces) < 2 or min(int(x.sum()) for x in pieces) < min_piece_px:
            continue
        score = float(np.mean([_solidity(x) - (0.3 if x.sum() < 0.55 * kernel_px else 0.0) for x in pieces]))
        if best is None or score > best[0]:
            best = (score, pieces)
    if best is None:
        return [own]
    out = []
    for piece in best[1]:
        out.extend(split_concave(piece, half_width_px, is_cluster, min_piece_px, kernel_px, depth + 1))
    return out
