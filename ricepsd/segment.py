"""Foreground, object classes (kernel, debris, edge, other) and cluster splitting.

All sizes are given in mm and turned into pixels with the image's scale, so
the same defaults hold for a phone photo at 7 px/mm and a scan at 50 px/mm.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

# scipy.ndimage and scikit-image are imported where they are used (splitting
# clusters): a photo of separate kernels needs neither.


@dataclass
class SegmentOptions:
    min_area_mm2: float = 1.0        # smaller bright objects are debris (dust, bran, specks)
    min_thickness_mm: float = 0.6    # thinner ones too (scratches, hairs, threads); kernels are 1.5-3.5 mm wide
    thread_mm: float = 0.35          # lines narrower than this (or 9 px; at most 0.4 kernel widths) are cut off kernels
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
    near = _nearest_full(bad)
    return a[near[..., 0], near[..., 1]]


def _nearest_full(bad: np.ndarray) -> np.ndarray:
    """(row, col) of the nearest cell that is not ``bad``, for every cell (exact Euclidean distance).

    The two passes of Maurer, Qi and Raghavan's linear-time feature transform
    (IEEE PAMI 25, 2003): down each column the nearest full row, then along
    each row the lower envelope of the parabolas ``(r - i)^2 + (u - k)^2``.
    Of equally near cells it picks the one ``scipy.ndimage.distance_transform_edt``
    picks (the upper in a column, the earlier site of the envelope), so the
    background is the same as with scipy, which the measuring command then
    never imports.  The grid has one cell per 12 mm of the photo: plain loops
    suffice.
    """
    H, W = bad.shape
    near_r = np.full((H, W), -1, np.int64)
    for j in range(W):
        full = ~bad[:, j]
        above, up = [-1] * H, -1
        for i in range(H):
            if full[i]:
                up = i
            above[i] = up
        dn = -1
        for i in range(H - 1, -1, -1):
            if full[i]:
                dn = i
            u = above[i]
            near_r[i, j] = dn if u < 0 else u if dn < 0 or i - u <= dn - i else dn
    out = np.full((H, W, 2), -1, np.int64)
    for i in range(H):
        us: list[int] = []
        fs: list[int] = []
        rs: list[int] = []
        for k in range(W):
            r = int(near_r[i, k])
            if r < 0:
                continue
            f = (r - i) ** 2
            while len(us) >= 2:   # the last parabola is hidden by its neighbours: drop it
                p, q = us[-1] - us[-2], k - us[-1]
                if (p + q) * fs[-1] - q * fs[-2] - p * f - p * q * (p + q) > 0:
                    us.pop(), fs.pop(), rs.pop()
                else:
                    break
            us.append(k), fs.append(f), rs.append(r)
        if not us:   # no full cell anywhere
            continue
        l = 0
        for k in range(W):
            while l < len(us) - 1 and fs[l] + (us[l] - k) ** 2 > fs[l + 1] + (us[l + 1] - k) ** 2:
                l += 1
            out[i, k] = (rs[l], us[l])
    return out


def median(a: np.ndarray):
    """``np.median(a)``, the very same value, for a large array without partitioning all of it.

    The middle order statistics lie between two quantiles of a subsample; those
    few values are counted (the bracket is checked, and that nothing is NaN),
    and ``np.median`` of the one or two middle values is then the median of the
    whole.  Anything unexpected falls back to ``np.median``.
    """
    v = np.asarray(a).ravel()
    n = v.size
    if n < 100_000 or v.dtype.kind != "f":
        return np.median(v)
    sub = np.sort(v[:: n // 10_000])
    lo, hi = sub[int(0.45 * sub.size)], sub[int(0.55 * sub.size)]
    below, above = np.count_nonzero(v < lo), np.count_nonzero(v > hi)
    inside = v[(v >= lo) & (v <= hi)]
    ks = [n // 2 - 1, n // 2] if n % 2 == 0 else [n // 2]
    if below + inside.size + above != n or not below <= ks[0] <= ks[-1] < below + inside.size:
        return np.median(v)
    ks = [k - below for k in ks]
    return np.median(np.partition(inside, ks)[ks])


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
    noise = float(1.4826 * median(np.abs(sample - median(sample))))
    t8 = np.clip(sample, 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(t8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    above = sample[sample > otsu]
    contrast = float(median(above)) if above.size else float(otsu)
    thr = max(0.25 * contrast, 6.0 * noise, 4.0)
    return top > thr, thr, noise


def fill_holes(m: np.ndarray) -> np.ndarray:
    """The mask with its holes filled: background not 4-connected to the border
    (``scipy.ndimage.binary_fill_holes``, by one flood fill)."""
    out = cv2.copyMakeBorder(m.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)  # np.pad(m, 1)
    cv2.floodFill(out, None, (0, 0), 2, flags=4)
    return (out != 2)[1:-1, 1:-1]


def detach_threads(own: np.ndarray, width_px: float, min_piece_px: float
                   ) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray | None, int]:
    """Cut thin bright lines (scratches, hairs, threads) off an object.

    An opening with a disc of ``width_px`` (rounded up to an odd number)
    removes every part of the mask narrower than that.  Removed parts of at
    least two diameters in area are threads; smaller ones (what a disc
    cannot reach in a kernel's tip or corners, a thread's stub) stay with the
    object.  Returns the pieces left (each at least ``min_piece_px``; the
    object itself when there is no thread), each with its opened core (the
    piece without stubs, for judging its shape), the pixels to mask out of
    the pieces' measurement (``None`` without a thread) and the number of
    threads (their connected parts).  The mask is the threads (with pieces
    too small to keep) grown by a third of the disc: where a thread meets a
    kernel, the opening keeps a little of the thread with the kernel, which
    would otherwise bulge its outline.
    """
    d = 2 * int(round(0.5 * width_px)) + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))
    m8 = own.view(np.uint8)
    framed = cv2.copyMakeBorder(m8, d, d, d, d, cv2.BORDER_CONSTANT, value=0)   # np.pad(m8, d)
    opened = cv2.morphologyEx(framed, cv2.MORPH_OPEN, disc)[d:-d, d:-d]
    rest = m8 & ~opened
    n, lab, st, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    big = np.nonzero(st[1:, cv2.CC_STAT_AREA] >= 2 * d)[0] + 1
    if big.size == 0:
        return [(own, own & opened.view(bool))], None, 0
    thread = np.isin(lab, big)
    n, lab, st, _ = cv2.connectedComponentsWithStats((own & ~thread).view(np.uint8), connectivity=8)
    pieces = []
    for j in range(1, n):
        if st[j, cv2.CC_STAT_AREA] >= min_piece_px:
            piece = lab == j
            pieces.append((piece, piece & opened.view(bool)))
        else:
            thread |= lab == j
    n_threads = cv2.connectedComponents(thread.view(np.uint8), connectivity=8)[0] - 1
    r = d // 3
    grown = cv2.dilate(thread.view(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    return pieces, grown.view(bool), n_threads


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
    kernels (see ``merge_pieces``).
    """
    from scipy import ndimage as ndi
    from skimage.morphology import h_maxima
    from skimage.segmentation import watershed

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
    from scipy import ndimage as ndi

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


# ------------------------------------------------------------------ choosing how to split a cluster
def quick_shape(own: np.ndarray) -> tuple[float, float, float, float]:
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


def piece_score(piece: np.ndarray, typical: float) -> float:
    """+1 for a whole kernel, 0 for a kernel-like fragment (a broken kernel or half a kernel), -1 otherwise."""
    a, sol, _, _ = quick_shape(piece)
    if not (0.3 * typical <= a <= 1.6 * typical and sol >= 0.88):
        return -1.0
    return 1.0 if a >= 0.55 * typical else 0.0


def best_partition(own, crop, foreign, bg_level, typical, half_w, so) -> list[np.ndarray]:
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

    def is_cluster(m):
        a_, sol_, _, _ = quick_shape(m)
        return a_ > so.cluster_area_factor * typical or sol_ < so.cluster_solidity

    def watershed_parts():
        lv = edge_levels(crop, own, foreign, bg_level)
        return merge_pieces(split_cluster(own, half_w, crop, lv, min_piece_px=0.15 * typical), typical)

    concave = split_concave(own, half_w, is_cluster, min_piece_px=0.25 * typical, kernel_px=typical)
    if len(concave) > 1 and all(piece_score(p_, typical) == 1.0 for p_ in concave):
        return concave  # every piece is a kernel: nothing can score higher
    best, best_key = None, None
    for rank, parts in enumerate((concave, watershed_parts(), [own])):
        sc = sum(piece_score(p_, typical) for p_ in parts)
        key = (sc, -rank)
        if best_key is None or key > best_key:
            best, best_key = parts, key
    return best


def merge_pieces(labels: np.ndarray, typical: float) -> list[np.ndarray]:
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
                ua, usol, _, _ = quick_shape(u)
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
