"""Counts on the real phone photos in ../shared/real_photos (not committed; MIT licensed).

They have no reference square, so the scale is given (an estimate from the
coin / the kernels; it changes only the mm figures, not the counts).  Prints,
per photo, the kernels counted, the objects excluded (border, debris,
rejected) and the time, and writes the overlays so a person can check every
outline:

    python benchmarks/bench_real_photos.py [--out DIR] [--json PATH] [--photos ../shared/real_photos]

Manual counts (a person counting on the overlays) are kept in MANUAL below;
where none is given the column is empty.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ricepsd  # noqa: E402
from ricemill.progress import say, track  # noqa: E402

# photo -> (mm per px estimate, manual count or None)
PHOTOS = {
    "black-cloth-coin/sample_basmati.jpg": (0.034, 8),
    "black-cloth-coin/sample_kainaat.jpg": (0.034, 13),
    "black-cloth-coin/sample_saylla.jpg": (0.034, 8),
    "blue-paper-milled/image_3.jpg": (0.065, None),
    "blue-paper-milled/full_grain_1.jpg": (0.065, None),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--photos", default=str(Path(__file__).resolve().parents[2] / "shared" / "real_photos"))
    ap.add_argument("--out", default="benchmarks/results/real_photos")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    root = Path(a.photos)
    if not root.exists():
        print(f"no real photos at {root}; skipped")
        return
    rows = []
    print(f"{'photo':40s} {'kernels':>7s} {'manual':>6s} {'split':>5s} {'border':>6s} {'debris':>6s} {'rejected':>8s} {'s':>5s}")
    for rel, (mpp, manual) in track(PHOTOS.items(), total=len(PHOTOS), desc="real photos", unit="photos"):
        p = root / rel
        if not p.exists():
            continue
        t0 = time.perf_counter()
        res = ricepsd.measure_images([p], out_dir=Path(a.out) / p.stem, mm_per_px=mpp)
        dt = time.perf_counter() - t0
        im = res.images.iloc[0]
        row = {"photo": rel, "kernels": int(im.n_kernels), "manual": manual, "split": int(res.kernels.split.sum()),
               "border": int(im.n_edge), "debris": int(im.n_debris), "rejected": int(im.n_rejected), "seconds": dt}
        rows.append(row)
        say(f"{rel:40s} {row['kernels']:>7d} {'' if manual is None else manual:>6} {row['split']:>5d} {row['border']:>6d} "
              f"{row['debris']:>6d} {row['rejected']:>8d} {dt:>5.2f}")
    print(f"overlays in {a.out}/")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
