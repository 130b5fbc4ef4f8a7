"""Finding the scale: a white reference square, strip or disc, or a given dpi / mm per px.

The reference is looked for among the bright objects of a reduced copy of the
photo by its shape alone (a filled rectangle or disc, far larger than a
kernel), then measured at full resolution with the sub-pixel outline of
:mod:`ricepsd.measure`: the side of a square is the square root of its
sub-pixel area, which is insensitive to blur and to the exact threshold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .measure import measure_subpixel


class ReferenceError(Exception):
    """No usable reference in a photo; the message says why and what to do."""


@dataclass
class Reference:
    shape: str
    mm_per_px: float
    size_px: float          # side (square), length (strip) or diameter (disc)
    polygon: np.ndarray | None  # outline in image px, None for a given scale
    bbox: tuple[int, int, int, int] | None  # x0, y0, x1, y1 (exclusive) in px


def from_scale(mm_per_px: float | None = None, dpi: float | None = None) -> Reference:
    if dpi is not None:
        mm_per_px = 25.4 / dpi
    return Reference("given" if dpi is None else "dpi", float(mm_per_px), float("nan"), None, None)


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


def find_reference(gray: np.ndarray, shape: str = "square", ref_mm: float = 15.0) -> Reference:
    """Locate and measure the reference object in a grey photo (float array)."""
    if shape not in ("square", "strip", "disc"):
        raise ValueError(f"unknown reference shape {shape!r}: use square, strip or disc")
    if not ref_mm > 0:
        raise ValueError(f"reference size must be positive, got {ref_mm!r}")
    small, f = _reduced(gray)
    cands, _ = _candidates(small, shape)
    if not cands:
        raise ReferenceError(
            f"no reference {shape} found (looked for a bright filled {shape} at least 3x larger than a kernel, "
            "not touching the border); put one in the photo or give --mm-per-px / --dpi")
    cands.sort(key=lambda c: (-c[1]))  # the largest good candidate
    _, _, _, (x, y, bw, bh) = cands[0]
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
    o = measure_subpixel(crop, own, others, X0, Y0, bg_fallback=float(np.median(crop[~own])),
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
    return Reference(shape, ref_mm / size, size, o.polygon, (X0, Y0, X1, Y1))


def _fill_holes(m: np.ndarray) -> np.ndarray:
    inv = (~m).astype(np.uint8)
    n, lab = cv2.connectedComponents(np.pad(inv, 1, constant_values=1), connectivity=4)
    outside = lab[0, 0]
    holes = (lab != outside)[1:-1, 1:-1] & ~m
    return m | holes
