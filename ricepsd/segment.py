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
    background_mm: float = 8.0       # opening size that removes kernels and small clusters
    split: bool = True               # split touching kernels
    cluster_area_factor: float = 1.6  # objects this much larger than a typical kernel are clusters
    cluster_solidity: float = 0.88   # or this much less convex
    max_object_factor: float = 10.0  # larger bright objects are not kernels
    kernel_width_mm: float = 2.2     # used only until the photo's own kernels say otherwise


def to_gray(rgb: np.ndarray) -> np.ndarray:
    if rgb.ndim == 2:
        return rgb.astype(np.float32)
    if rgb.dtype == np.uint8:
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return (0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]).astype(np.float32)


def background(gray: np.ndarray, mm_per_px: float, opts: SegmentOptions) -> np.ndarray:
    """Smooth background level: a grey opening larger than any kernel, on a reduced copy."""
    size_px = opts.background_mm / mm_per_px
    f = max(1, int(size_px / 12))
    h, w = gray.shape
    small = cv2.resize(gray, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    r = max(1, int(round(size_px / f / 2)))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    bg = cv2.morphologyEx(small, cv2.MORPH_OPEN, k)
    bg = cv2.GaussianBlur(bg, (0, 0), r)
    return cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)


def foreground(gray: np.ndarray, bg: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Bright-object mask from the background-flattened image.

    Returns ``(mask, threshold, noise)``; the threshold is Otsu's on the
    flattened image, never below 6 x the background noise (robust sigma).
    """
    top = gray - bg
    step = max(1, int(math.sqrt(top.size / 2e6)))
    sample = top[::step, ::step]
    noise = float(1.4826 * np.median(np.abs(sample - np.median(sample))))
    t8 = np.clip(sample, 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(t8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    thr = max(float(otsu), 6.0 * noise, 4.0)
    return top > thr, thr, noise


def fill_holes(m: np.ndarray) -> np.ndarray:
    return ndi.binary_fill_holes(m)


def split_cluster(own: np.ndarray, half_width_px: float) -> np.ndarray:
    """Distance-transform watershed of one object's mask; returns labels (0 = outside)."""
    dist = cv2.distanceTransform(np.pad(own, 1).view(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    h = max(1.0, 0.3 * half_width_px)
    peaks = h_maxima(dist, h)
    markers, n = ndi.label(peaks)
    if n < 2:
        return own.astype(np.int32)
    return watershed(-dist, markers, mask=own).astype(np.int32)
