"""Figures: the PSD histogram with its cumulative curve, and overlay pictures."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def psd_figure(psd, summary: dict, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    n = summary.get("n_kernels", 0)
    metric = summary.get("metric", "major")
    if n:
        w = psd["upper_mm"] - psd["lower_mm"]
        ax.bar(psd["center_mm"], psd["number_fraction"] * 100, width=w * 0.95, color="#c9a66b",
               edgecolor="#7a5a2a", label="number fraction")
        ax2 = ax.twinx()
        x = np.concatenate([[psd["lower_mm"].iloc[0]], psd["upper_mm"]])
        y = np.concatenate([[0], psd["cumulative_undersize"]]) * 100
        ax2.plot(x, y, color="#1f4e79", lw=1.8, label="cumulative undersize")
        for key, col in (("D10", "#2a9d8f"), ("D30", "#e9c46a"), ("D60", "#e76f51")):
            d = summary.get(key)
            if d is not None:
                ax2.axvline(d, color=col, ls="--", lw=1)
                ax2.text(d, 102, f"{key}\n{d:.2f}", color=col, ha="center", va="bottom", fontsize=7)
        ax2.set_ylim(0, 115)
        ax2.set_ylabel("cumulative undersize (%)")
    else:
        ax.text(0.5, 0.5, "no kernels measured", transform=ax.transAxes, ha="center")
    ax.set_xlabel(f"kernel {'major axis' if metric == 'major' else 'Feret length'} (mm)")
    ax.set_ylabel("number fraction (%)")
    cu, cc = summary.get("CU"), summary.get("CC")
    ax.set_title(f"n = {n}" + (f",  CU = {cu:.3f},  CC = {cc:.3f}" if cu is not None and cc is not None else ""),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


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
