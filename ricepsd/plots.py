"""Figures: the PSD histogram with its cumulative curve, and overlay pictures."""
from __future__ import annotations

import math

import numpy as np


def _ticks(lo: float, hi: float, target: int = 6) -> list[float]:
    """Round tick values (1, 2, 2.5 or 5 times a power of ten) covering [lo, hi]."""
    span = max(hi - lo, 1e-9)
    raw = span / target
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _label(v: float) -> str:
    return f"{v:.10g}" if abs(v - round(v)) < 1e-9 else f"{v:.2f}".rstrip("0")


def psd_figure(psd, summary: dict, path) -> None:
    """The number-fraction histogram (bars, left axis) with the cumulative
    undersize curve (right axis, 0-100 %) and D10, D30, D60 marked, as a PNG
    of 840 x 504 px.  Drawn with Pillow (at twice the size, then reduced, for
    smooth lines), so the measuring command never loads a plotting library."""
    from PIL import Image, ImageDraw, ImageFont

    S = 2                                            # supersampling
    W, H = 840 * S, 504 * S
    x0, x1, y0, y1 = 78 * S, W - 78 * S, 56 * S, H - 58 * S   # plot area: left, right, top, bottom
    img = Image.new("RGB", (W, H), "white")
    dr = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=12 * S)
    small = ImageFont.load_default(size=10 * S)
    ink = (40, 40, 40)

    def save():
        img.resize((W // S, H // S), Image.LANCZOS).save(path)

    def vtext(text, xy, angle):
        box = dr.textbbox((0, 0), text, font=font)
        t = Image.new("RGBA", (box[2] + 2, box[3] + 2), (255, 255, 255, 0))
        ImageDraw.Draw(t).text((1, 1), text, font=font, fill=ink)
        t = t.rotate(angle, expand=True)
        img.paste(t, (int(xy[0] - t.width / 2), int(xy[1] - t.height / 2)), t)

    n = summary.get("n_kernels", 0)
    metric = summary.get("metric", "major")
    cu, cc = summary.get("CU"), summary.get("CC")
    title = f"n = {n}" + (f",  CU = {cu:.3f},  CC = {cc:.3f}" if cu is not None and cc is not None else "")
    dr.text(((x0 + x1) / 2, 6 * S), title, font=font, fill=ink, anchor="mt")
    dr.rectangle([x0, y0, x1, y1], outline=ink, width=S)
    dr.text(((x0 + x1) / 2, H - 8 * S), f"kernel {'major axis' if metric == 'major' else 'Feret length'} (mm)",
            font=font, fill=ink, anchor="mb")
    vtext("number fraction (%)", (16 * S, (y0 + y1) / 2), 90)
    if not n or len(psd) == 0:
        dr.text(((x0 + x1) / 2, (y0 + y1) / 2), "no kernels measured", font=font, fill=ink, anchor="mm")
        save()
        return
    lo, up = psd["lower_mm"].to_numpy(float), psd["upper_mm"].to_numpy(float)
    frac = psd["number_fraction"].to_numpy(float) * 100
    cum = psd["cumulative_undersize"].to_numpy(float) * 100
    pad = 0.04 * (up[-1] - lo[0])
    xa, xb = lo[0] - pad, up[-1] + pad
    fmax = max(float(frac.max()), 1e-6) * 1.05
    X = lambda v: x0 + (v - xa) / (xb - xa) * (x1 - x0)                 # noqa: E731
    YL = lambda v: y1 - v / fmax * (y1 - y0)                           # noqa: E731
    YR = lambda v: y1 - v / 115.0 * (y1 - y0)                          # noqa: E731
    for t in _ticks(xa, xb):
        dr.line([X(t), y1, X(t), y1 + 4 * S], fill=ink, width=S)
        dr.text((X(t), y1 + 6 * S), _label(t), font=small, fill=ink, anchor="mt")
    for t in _ticks(0.0, fmax, 5):
        dr.line([x0 - 4 * S, YL(t), x0, YL(t)], fill=ink, width=S)
        dr.text((x0 - 6 * S, YL(t)), _label(t), font=small, fill=ink, anchor="rm")
    for t in range(0, 101, 20):
        dr.line([x1, YR(t), x1 + 4 * S, YR(t)], fill=ink, width=S)
        dr.text((x1 + 6 * S, YR(t)), str(t), font=small, fill=ink, anchor="lm")
    vtext("cumulative undersize (%)", (W - 16 * S, (y0 + y1) / 2), 270)
    for a_, b_, f_ in zip(lo, up, frac):
        w_ = b_ - a_
        if f_ > 0:
            dr.rectangle([X(a_ + 0.025 * w_), YL(f_), X(b_ - 0.025 * w_), y1], fill=(0xc9, 0xa6, 0x6b),
                         outline=(0x7a, 0x5a, 0x2a), width=S)
    pts = [(X(v), YR(c)) for v, c in zip(np.concatenate([[lo[0]], up]), np.concatenate([[0.0], cum]))]
    dr.line(pts, fill=(0x1f, 0x4e, 0x79), width=2 * S, joint="curve")
    for key, col in (("D10", (0x2a, 0x9d, 0x8f)), ("D30", (0xc9, 0xa2, 0x27)), ("D60", (0xe7, 0x6f, 0x51))):
        d = summary.get(key)
        if d is None:
            continue
        xd = X(d)
        for ya in range(int(y0), int(y1), 8 * S):                       # dashed, over the whole plot
            dr.line([xd, ya, xd, min(ya + 4 * S, y1)], fill=col, width=S)
        dr.multiline_text((xd, y0 - 2 * S), f"{key}\n{d:.2f}", font=small, fill=col, anchor="md", align="center")
    save()


def overlay(image_path, polys, refpoly, kernels, out_path, max_side: int = 2000) -> None:
    """Outlines (green; split kernels orange), ids and the reference(s) (cyan) on the photo.

    ``refpoly``: one outline, a list of outlines, or None.
    """
    import cv2
    from .io import read_image

    rgb = read_image(image_path)
    if rgb.dtype != np.uint8:
        rgb = np.clip(rgb, 0, 255).astype(np.uint8)
    h, w = rgb.shape[:2]
    f = min(1.0, max_side / max(h, w))
    img = cv2.resize(rgb, (int(w * f), int(h * f)), interpolation=cv2.INTER_AREA) if f < 1 else rgb.copy()
    img = np.ascontiguousarray(img[..., ::-1])  # BGR for cv2 drawing
    splits = kernels["split"].to_numpy() if len(kernels) else np.zeros(0, bool)
    ids = kernels["kernel_id"].to_numpy() if len(kernels) else np.zeros(0, int)
    for k, poly in enumerate(polys):
        pts = np.round((poly - 0.5) * f * 4).astype(np.int32)
        col = (0, 140, 255) if k < len(splits) and splits[k] else (60, 220, 60)
        cv2.polylines(img, [pts], True, col, 1, lineType=cv2.LINE_AA, shift=2)
        if k < len(ids):
            c = poly.mean(axis=0) * f
            cv2.putText(img, str(ids[k]), (int(c[0]) + 4, int(c[1])), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        (255, 255, 255), 1, cv2.LINE_AA)
    refs = [] if refpoly is None else [refpoly] if isinstance(refpoly, np.ndarray) else list(refpoly)
    for rp in refs:  # every reference the scale comes from
        pts = np.round((rp - 0.5) * f * 4).astype(np.int32)
        cv2.polylines(img, [pts], True, (255, 255, 0), 2, lineType=cv2.LINE_AA, shift=2)
    cv2.imwrite(str(out_path), img, [cv2.IMWRITE_JPEG_QUALITY, 85])
