"""The surface under the kernels: its colour, its unevenness and the soft
shadows objects cast on it."""
from __future__ import annotations

import math

import cv2
import numpy as np

from .materials import BACKGROUNDS


def background_colour(background) -> np.ndarray:
    """RGB of a named surface (:data:`BACKGROUNDS`) or of an RGB tuple."""
    if isinstance(background, str):
        if background not in BACKGROUNDS:
            raise ValueError(f"background must be one of {sorted(BACKGROUNDS)} or an RGB tuple")
        return np.array(BACKGROUNDS[background], dtype=np.float64)
    return np.asarray(background, dtype=np.float64)


def _smooth_noise(rng, h, w, cells, amp):
    lo = rng.normal(0.0, 1.0, (cells, max(2, int(round(cells * w / h)))))
    up = cv2.resize(lo.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    return up * amp


def board_image(h: int, w: int, bg_col: np.ndarray, background, texture: float,
                rng: np.random.Generator) -> np.ndarray:
    """The empty surface (H x W x 3 float32): its colour plus low-frequency
    unevenness of ``texture`` grey levels (and a fine weave on black cloth)."""
    img = np.empty((h, w, 3), dtype=np.float32)
    img[:] = bg_col.astype(np.float32)
    if texture > 0:
        tex = _smooth_noise(rng, h, w, 12, texture) \
            + _smooth_noise(rng, h, w, max(12, h // 20), 0.6 * texture)
        if background == "black_cloth":      # fine weave
            tex = tex + rng.normal(0.0, 0.5 * texture, (h, w)).astype(np.float32)
            tex = cv2.GaussianBlur(tex, (0, 0), 0.8)
        img += tex[..., None] * (bg_col / max(bg_col.mean(), 1.0) if bg_col.mean() > 40 else 1.0)
    return img


def cast_shadow(img: np.ndarray, bg_img: np.ndarray, alpha: np.ndarray, shadow: float,
                angle_deg: float, offset_px: float, blur_px: float) -> None:
    """Soft shadow cast away from the light, in place: the union of all objects
    (``alpha``), shifted by ``offset_px`` towards ``angle_deg`` and blurred,
    darkens the background that is still visible."""
    h, w = alpha.shape
    sdir = math.radians(angle_deg)
    M = np.float32([[1, 0, offset_px * math.cos(sdir)], [0, 1, offset_px * math.sin(sdir)]])
    sh = cv2.warpAffine(alpha, M, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
    sh = cv2.GaussianBlur(sh, (0, 0), max(0.5, blur_px))
    img -= (shadow * sh * (1.0 - alpha))[..., None] * bg_img


# Scratches of a worn black board as a flatbed scanner sees them: thin bright
# lines and arcs whose brightness comes and goes along their length.
SCRATCH_WIDTHS_PX = (1, 2, 3)
SCRATCH_WIDTH_WEIGHTS = (0.5, 0.35, 0.15)
SCRATCH_LENGTH_MM = (0.3, 30.0)        # log-uniform
SCRATCH_CONTRAST = (10.0, 150.0)       # peak grey levels above the board, log-uniform
SCRATCH_ARC_FRACTION = 0.3
SCRATCH_STEP_MM = 0.4                  # brightness changes along the scratch on this scale


def scratch_layer(h: int, w: int, n: int, ppm: float, rng: np.random.Generator
                  ) -> tuple[np.ndarray, dict]:
    """``n`` scratches as a brightness layer (H x W float32, grey levels to add).

    Each scratch is a straight line or (``SCRATCH_ARC_FRACTION``) a circular
    arc of radius 1-10 times its length, anywhere in the frame (ends may leave
    it), of length log-uniform in ``SCRATCH_LENGTH_MM``, 1-3 px wide
    (anti-aliased), with a peak contrast log-uniform in ``SCRATCH_CONTRAST``.
    Along the scratch the brightness is the peak times a smooth random factor
    in [0.05, 1], changing every ``SCRATCH_STEP_MM``, so a thresholded photo
    shows a bright scratch as one line and a faint one as a row of specks.
    Overlapping scratches: the later one is drawn over the earlier one.
    Returns the layer and a summary for ``meta``."""
    layer = np.zeros((h, w), dtype=np.uint8)
    lo, hi = SCRATCH_LENGTH_MM
    clo, chi = SCRATCH_CONTRAST
    length = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    contrast = np.exp(rng.uniform(math.log(clo), math.log(chi), n))
    width = rng.choice(SCRATCH_WIDTHS_PX, size=n, p=SCRATCH_WIDTH_WEIGHTS)
    arc = rng.random(n) < SCRATCH_ARC_FRACTION
    scale = 255.0 / chi                 # the layer holds contrast * scale (8 bits)
    for k in range(n):
        L = length[k] * ppm
        m = max(2, int(math.ceil(length[k] / SCRATCH_STEP_MM)) + 1)
        c = np.array([rng.uniform(0, w), rng.uniform(0, h)])
        phi = rng.uniform(0, np.pi)
        s = np.linspace(-0.5, 0.5, m) * L
        if arc[k]:
            R = L * rng.uniform(1.0, 10.0) * (1 if rng.random() < 0.5 else -1)
            t = s / R
            local = np.column_stack([R * np.sin(t), R * (1.0 - np.cos(t))])
        else:
            local = np.column_stack([s, np.zeros(m)])
        ca, sa = math.cos(phi), math.sin(phi)
        pts = local @ np.array([[ca, sa], [-sa, ca]]) + c
        raw = rng.normal(0.0, 1.0, m + 2)
        env = np.clip(0.55 + 0.45 * (raw[:-2] + raw[1:-1] + raw[2:]) / math.sqrt(3.0), 0.05, 1.0)
        q = np.round(pts * 16).astype(np.int32)
        th = int(width[k])
        for i in range(m - 1):
            v = int(round(contrast[k] * scale * 0.5 * (env[i] + env[i + 1])))
            cv2.line(layer, (int(q[i, 0]), int(q[i, 1])), (int(q[i + 1, 0]), int(q[i + 1, 1])), v,
                     thickness=th, lineType=cv2.LINE_AA, shift=4)
    info = {"n": int(n), "length_mm": list(SCRATCH_LENGTH_MM), "contrast": list(SCRATCH_CONTRAST),
            "widths_px": list(SCRATCH_WIDTHS_PX), "arc_fraction": SCRATCH_ARC_FRACTION,
            "total_length_mm": float(length.sum())}
    return layer.astype(np.float32) / np.float32(scale), info


def paper_grain(h: int, w: int, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """Fine grain of the surface (H x W float32): white noise blurred to about
    a pixel's correlation length, scaled to a standard deviation of
    ``amplitude`` grey levels."""
    g = rng.standard_normal((h, w), dtype=np.float32)
    g = cv2.GaussianBlur(g, (0, 0), 1.0)
    g *= np.float32(amplitude / max(float(g.std()), 1e-6))
    return g
