"""ricepsd side by side with ImageJ 1.x (Debian's `imagej`) on the same synthetic photos.

ImageJ runs the peer macro in ../shared/peers/imagej (Otsu threshold, fill
holes, watershed, Analyze Particles with Fit Ellipse and Feret, edge particles
excluded), exactly as a careful Fiji user would.  Its scale comes from its own
measurement of the reference square (sqrt(Area) of the square particle, as
the peer README advises); ours from ricepsd's.  Both are scored against the
generator's exact truth, and timed end to end per photo (ImageJ: the whole
JVM run; ricepsd: decode + analysis in this process).

    apt-get install -y imagej xvfb xauth
    python benchmarks/bench_imagej.py [--json out.json] [--peer-dir ../shared/peers/imagej]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_psd_accuracy import REAL, match  # noqa: E402
from ricepsd.core import MeasureOptions, analyze  # noqa: E402
from ricepsd.io import read_image  # noqa: E402
from ricepsd.synth import make_photo, write_photo  # noqa: E402

CASES = [
    ("separated 12 px/mm, degraded", dict(px_per_mm=12.0, **REAL)),
    ("separated 20 px/mm, degraded", dict(px_per_mm=20.0, **REAL)),
    ("separated 7 px/mm, noise+blur+JPEG", dict(px_per_mm=7.0, noise_sd=3.0, blur_px=0.8, jpeg_quality=88)),
    ("touching clusters 14 px/mm", dict(px_per_mm=14.0, cluster_fraction=0.5, noise_sd=2.0, blur_px=0.6,
                                        jpeg_quality=90)),
    ("12 MP, 300 kernels, 20 px/mm", dict(px_per_mm=20.0, size=(4000, 3000), n_kernels=300,
                                          cluster_fraction=0.2, **REAL)),
]


def imagej_measure(run_sh: Path, img: Path, out_csv: Path, min_px: int):
    t0 = time.perf_counter()
    r = subprocess.run(["bash", str(run_sh), str(img), str(out_csv), str(min_px), "watershed=1|exclude=1"],
                       capture_output=True, text=True, timeout=600)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"ImageJ failed on {img}: {r.stderr.strip()[-300:]}")
    return pd.read_csv(out_csv), dt


def imagej_table(df: pd.DataFrame) -> tuple[pd.DataFrame, float]:
    """ImageJ particles -> kernels in mm, with the scale from its own square."""
    df = df.rename(columns=lambda c: c.strip())
    # the reference square: the most square-filled large particle
    cand = df[(df["Solidity"] > 0.95) & (df["AR"] < 1.2)]
    sq = cand.loc[cand["Area"].idxmax()]
    mm_per_px = 15.0 / math.sqrt(sq["Area"])
    k = df.drop(index=sq.name)
    out = pd.DataFrame({"x_px": k["X"], "y_px": k["Y"], "major_mm": k["Major"] * mm_per_px,
                        "feret_mm": k["Feret"] * mm_per_px})
    return out.reset_index(drop=True), mm_per_px


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json")
    ap.add_argument("--peer-dir", default=str(Path(__file__).resolve().parents[2] / "shared" / "peers" / "imagej"))
    a = ap.parse_args(argv)
    run_sh = Path(a.peer_dir) / "run.sh"
    if not run_sh.exists() or not shutil.which("java") or not Path("/usr/share/java/ij.jar").exists():
        print(f"ImageJ peer not available (need {run_sh}, java and Debian's imagej); skipped")
        return
    rows = []
    hdr = f"{'case':34s} {'tool':8s} {'found':>9s} {'major%':>7s} {'feret%':>7s} {'scale%':>7s} {'s/photo':>8s}"
    print(hdr)
    with tempfile.TemporaryDirectory() as td:
        for name, kw in CASES:
            kw = dict(kw)
            kw.setdefault("size", (2400, 1800))
            kw.setdefault("n_kernels", 150)
            ph = make_photo(seed=303, **kw)
            p = write_photo(ph, Path(td) / "photo.jpg" if kw.get("jpeg_quality") else Path(td) / "photo.png")
            truth_scale = ph.meta["mm_per_px"]
            # ours, end to end
            t0 = time.perf_counter()
            res = analyze(read_image(p), MeasureOptions())
            t_ours = time.perf_counter() - t0
            ours = pd.DataFrame(res.kernels)
            min_px = int(1.0 / truth_scale ** 2)  # the same 1 mm^2 debris limit as ours
            ij_raw, t_ij = imagej_measure(run_sh, p, Path(td) / "ij.csv", min_px)
            ij, ij_scale = imagej_table(ij_raw)
            for tool, k, sc, t in (("ricepsd", ours, res.reference.mm_per_px, t_ours), ("ImageJ", ij, ij_scale, t_ij)):
                m, tr, missed = match(k, ph.truth)
                row = {"case": name, "tool": tool, "found": len(tr), "true": len(tr) + missed,
                       "major_err_pct": 100 * float(np.median(np.abs(m.major_mm / tr.major_ij_mm - 1))),
                       "feret_err_pct": 100 * float(np.median(np.abs(m.feret_mm / tr.feret_mm - 1))),
                       "scale_err_pct": 100 * (sc / truth_scale - 1), "seconds": t}
                rows.append(row)
                print(f"{name:34s} {tool:8s} {row['found']:>4d}/{row['true']:<4d} {row['major_err_pct']:>7.3f} "
                      f"{row['feret_err_pct']:>7.3f} {row['scale_err_pct']:>7.3f} {t:>8.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": os.uname().nodename, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
