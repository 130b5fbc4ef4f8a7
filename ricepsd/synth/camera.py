"""What the camera does to the scene: uneven light, vignetting, PSF blur,
sensor noise, rounding to 8 bits and JPEG compression (in this order)."""
from __future__ import annotations

import math

import cv2
import numpy as np


def light(img: np.ndarray, illumination: float, vignetting: float,
          rng: np.random.Generator) -> float | None:
    """Multiply ``img`` in place by the illumination gain; returns the direction
    of the light's fall-off in degrees (``None`` when the gain is 1)."""
    if not (illumination > 0 or vignetting > 0):
        return None
    H, W = img.shape[:2]
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    xx += 0.5
    yy += 0.5
    cx, cy = W / 2.0, H / 2.0
    rmax = math.hypot(cx, cy)
    gain = np.ones((H, W), dtype=np.float32)
    phi = rng.uniform(0, 2 * np.pi)
    if illumination > 0:
        proj = ((xx - cx) * math.cos(phi) + (yy - cy) * math.sin(phi)) / rmax
        gain *= 1.0 - illumination * (0.5 + 0.5 * proj)
    if vignetting > 0:
        r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / rmax ** 2
        gain *= 1.0 - vignetting * r2
    img *= gain[..., None]
    return math.degrees(phi)


def sensor(img: np.ndarray, blur_px: float, noise_sd: float, jpeg_quality: int | None,
           rng: np.random.Generator) -> tuple[np.ndarray, bytes | None]:
    """Gaussian PSF (sigma ``blur_px``), Gaussian noise (``noise_sd`` grey
    levels per channel), rounding to uint8 and a JPEG round trip at
    ``jpeg_quality``; returns the RGB uint8 image and the JPEG bytes."""
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), sigmaX=float(blur_px), sigmaY=float(blur_px),
                               borderType=cv2.BORDER_REFLECT)
    if noise_sd > 0:
        img += rng.normal(0.0, noise_sd, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if jpeg_quality is None:
        return out, None
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                           [int(cv2.IMWRITE_JPEG_QUALITY), int(jpeg_quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out, buf.tobytes()
