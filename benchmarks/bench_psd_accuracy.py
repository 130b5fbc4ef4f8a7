"""ricepsd accuracy and cost against the exact truth of synthetic photos.

Prints two tables and can write them as JSON:

1. accuracy per case (resolution, degradations, clusters, broken kernels,
   backgrounds, a scan of a scratched board): kernels found, median |error|
   of the major axis (ImageJ's area-equalised ellipse) and of the Feret
   length, scale error, D10/D30/D60 error, seconds per photo, objects
   counted as debris;
2. what accuracy costs in time on a 12-megapixel photo with ~300 kernels:
   sub-pixel vs pixel measurement, downscaling, splitting on/off.

    python benchmarks/bench_psd_accuracy.py [--json out.json] [--quick]

Single process, one thread for OpenCV, so seconds are per core.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402

from ricepsd.core import MeasureOptions, analyze  # noqa: E402
from ricepsd.distribution import characteristic_sizes  # noqa: E402
from ricepsd.io import read_image  # noqa: E402
from ricepsd.segment import SegmentOptions  # noqa: E402
from ricepsd.synth import SCAN_18MP, make_photo, write_photo  # noqa: E402
from ricemill.progress import say, track  # noqa: E402

cv2.setNumThreads(1)

REAL = dict(illumination=0.3, vignetting=0.3, noise_sd=3.0, blur_px=0.8, jpeg_quality=88)
CASES = [
    ("separated 12 px/mm, clean", dict(px_per_mm=12.0)),
    ("separated 12 px/mm, light+noise+blur+JPEG", dict(px_per_mm=12.0, **REAL)),
    ("separated 16 px/mm, light+noise+blur+JPEG", dict(px_per_mm=16.0, **REAL)),
    ("separated 20 px/mm, light+noise+blur+JPEG", dict(px_per_mm=20.0, **REAL)),
    ("separated 7 px/mm, noise+blur+JPEG", dict(px_per_mm=7.0, noise_sd=3.0, blur_px=0.8, jpeg_quality=88)),
    ("touching clusters 14 px/mm", dict(px_per_mm=14.0, cluster_fraction=0.5, noise_sd=2.0, blur_px=0.6, jpeg_quality=90)),
    ("touching clusters 8 px/mm", dict(px_per_mm=8.0, cluster_fraction=0.5, noise_sd=2.0, blur_px=0.6, jpeg_quality=90)),
    ("broken kernels 30 %, 14 px/mm", dict(px_per_mm=14.0, broken_fraction=0.3, noise_sd=2.0)),
    # the measures where held-out photo sets showed ricepsd behind ImageJ: tan kernels whose rim is
    # darker than their middle, phone degradations all together, broken kernels in a degraded photo
    ("tan, dark rim (shading 0.35), 12 px/mm", dict(px_per_mm=12.0, shading=0.35)),
    ("tan, dark rim, light+noise+blur+JPEG", dict(px_per_mm=12.0, shading=0.35, **REAL)),
    ("broken 30 %, light+noise+blur+JPEG", dict(px_per_mm=12.0, broken_fraction=0.3, **REAL)),
    ("broken 30 % in clusters, 12 px/mm", dict(px_per_mm=12.0, broken_fraction=0.3, cluster_fraction=0.5,
                                              noise_sd=2.0, blur_px=0.6, jpeg_quality=90)),
    ("broken 50 %, blur 1.5 px, 12 px/mm", dict(px_per_mm=12.0, broken_fraction=0.5, blur_px=1.5, noise_sd=2.0)),
    ("white on blue paper, shadows, 12 px/mm", dict(px_per_mm=12.0, background="blue_paper", colour="white",
                                                   shadow=0.5, noise_sd=3.0, jpeg_quality=85)),
    ("black cloth, coin+cap+label, 12 px/mm", dict(px_per_mm=12.0, background="black_cloth", colour="white",
                                                  distractors=True, noise_sd=2.0)),
    # a 300 dpi scan of paddy rice on a scratched black board, two 100 mm strips; the scratches per
    # area of the 18 MP scan (3000 on 17.9 MP)
    ("scan 300 dpi, scratched board, 2 strips", {k: v for k, v in SCAN_18MP.items() if k not in ("size", "n_kernels")}),
]
# the reference of a case, when it is not the 15 mm square
REFS = {"scan 300 dpi, scratched board, 2 strips": dict(ref_shape="strip", ref_mm=100.0)}


def match(k: pd.DataFrame, truth: pd.DataFrame):
    tr = truth[~truth["touches_border"]].reset_index(drop=True)
    if len(k) == 0:
        return k, tr.iloc[:0], len(tr)
    d, j = cKDTree(k[["x_px", "y_px"]].to_numpy()).query(tr[["x_px", "y_px"]].to_numpy())
    ok = d < 0.3 * tr["minor_px"].to_numpy()
    vc = pd.Series(j[ok]).value_counts()
    ok &= ~np.isin(j, vc[vc > 1].index)
    return k.iloc[j[ok]].reset_index(drop=True), tr[ok].reset_index(drop=True), int((~ok).sum())


def score(photo, opts: MeasureOptions, repeat: int = 1):
    best = best_cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = analyze(photo.image, opts)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    k = pd.DataFrame(res.kernels)
    m, t, missed = match(k, photo.truth)
    n_true = len(t) + missed
    row = {"found": len(t), "true": n_true, "extra": len(k) - len(t),
           "major_err_pct": 100 * float(np.median(np.abs(m.major_mm / t.major_ij_mm - 1))) if len(t) else None,
           "feret_err_pct": 100 * float(np.median(np.abs(m.feret_mm / t.feret_mm - 1))) if len(t) else None,
           "scale_err_pct": 100 * (res.reference.mm_per_px / photo.meta["mm_per_px"] - 1),
           "seconds": best, "cpu_seconds": best_cpu, "n_debris": res.n_debris}
    got, want = characteristic_sizes(k.major_mm), characteristic_sizes(t.major_ij_mm)
    row["D_err_pct_max"] = max(abs(100 * (got[x] / want[x] - 1)) for x in ("D10", "D30", "D60")) \
        if got["D10"] and want["D10"] else None
    return row


def fmt(v, nd=3):
    return "-" if v is None else (f"{v:.{nd}f}" if isinstance(v, float) else str(v))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write the tables as JSON here")
    ap.add_argument("--quick", action="store_true", help="smaller photos (a smoke run)")
    a = ap.parse_args(argv)
    size, n = ((1600, 1200), 80) if a.quick else ((2400, 1800), 150)
    rows = []
    print(f"{'case':44s} {'found':>9s} {'extra':>5s} {'major%':>7s} {'feret%':>7s} {'scale%':>7s} {'D%max':>6s} {'s/photo':>7s} "
          f"{'debris':>6s}")
    for name, kw in track(CASES, desc="accuracy", unit="cases"):
        if "scratches" in kw:
            w0, h0 = SCAN_18MP["size"]
            kw = dict(kw, scratches=round(kw["scratches"] * size[0] * size[1] / (w0 * h0)))
        ph = make_photo(size=size, n_kernels=n, seed=101, **kw)
        r = score(ph, MeasureOptions(**REFS.get(name, {})), repeat=1)
        r["case"] = name
        rows.append(r)
        say(f"{name:44s} {r['found']:>4d}/{r['true']:<4d} {r['extra']:>5d} {fmt(r['major_err_pct']):>7s} "
              f"{fmt(r['feret_err_pct']):>7s} {fmt(r['scale_err_pct']):>7s} {fmt(r['D_err_pct_max']):>6s} {r['seconds']:>7.2f} "
              f"{r['n_debris']:>6d}")

    # the cost of accuracy on a 12 MP phone photo with ~300 kernels
    big = make_photo(size=(4000, 3000), n_kernels=300, px_per_mm=20.0, seed=202, cluster_fraction=0.2,
                     **REAL)
    with tempfile.TemporaryDirectory() as td:
        p = write_photo(big, Path(td) / "big.jpg")
        c0 = time.process_time()
        rgb = read_image(p)
        t_read = time.process_time() - c0
    variants = [
        ("sub-pixel, split (default)", MeasureOptions()),
        ("pixel (ImageJ-like), split", MeasureOptions(subpixel=False)),
        ("sub-pixel, no split", MeasureOptions(segment=SegmentOptions(split=False))),
        ("sub-pixel, downscale 2", MeasureOptions(downscale=2.0)),
        ("sub-pixel, downscale 3", MeasureOptions(downscale=3.0)),
        ("pixel, downscale 2", MeasureOptions(subpixel=False, downscale=2.0)),
    ]
    cost = []
    print(f"\n12 MP photo (4000x3000, {len(big.truth)} kernels, 20 px/mm, 20 % in clusters); JPEG decode {t_read:.2f} s")
    print("(seconds are CPU seconds of this process: on a shared machine wall time also counts other jobs)")
    print(f"{'variant':32s} {'found':>9s} {'major%':>7s} {'feret%':>7s} {'s analyse':>9s} {'s end-to-end':>12s}")
    for name, o in track(variants, desc="12 MP cost", unit="variants"):
        r = score(big, o, repeat=2)
        r["variant"] = name
        r["end_to_end_s"] = r["cpu_seconds"] + t_read
        cost.append(r)
        say(f"{name:32s} {r['found']:>4d}/{r['true']:<4d} {fmt(r['major_err_pct']):>7s} {fmt(r['feret_err_pct']):>7s} "
              f"{r['cpu_seconds']:>9.2f} {r['end_to_end_s']:>12.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": os.uname().nodename, "cpus": os.cpu_count(),
                                            "accuracy": rows, "cost": cost, "read_s": t_read}, indent=2))


if __name__ == "__main__":
    main()
