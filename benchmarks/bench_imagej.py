"""ricepsd side by side with ImageJ 1.x (Debian's `imagej`) on the same synthetic photos.

ImageJ runs the peer macro in ../shared/peers/imagej (Otsu threshold, fill
holes, watershed, Analyze Particles with Fit Ellipse and Feret, edge particles
excluded), exactly as a careful Fiji user would.  Its scale comes from its own
measurement of the reference square (sqrt(Area) of the square particle, as
the peer README advises) or strip (sqrt(Area x AR) of the largest strip);
ours from ricepsd's.  Both are scored against the generator's exact truth,
and timed end to end per photo: ImageJ the whole JVM run; ricepsd decode +
analysis in this process, and the whole `ricepsd measure` command
(``--no-overlays``, as the macro draws none) in a process of its own,
start-up included.  The commands' CPU seconds (all their processes and
threads) are given too: they vary less with the load of a shared machine.
The last case is an 18 MP flatbed scan of a scratched black board with two
100 mm ruler strips (``ricepsd.synth.SCAN_18MP``), where thousands of specks
must be counted as debris while every kernel is found.

    apt-get install -y imagej xvfb xauth
    python benchmarks/bench_imagej.py [--json out.json] [--repeat N] [--only NAME] [--peer-dir ../shared/peers/imagej]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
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
from ricepsd.distribution import characteristic_sizes  # noqa: E402
from ricepsd.io import read_image  # noqa: E402
from ricepsd.synth import SCAN_18MP, make_photo, write_photo  # noqa: E402
from ricemill.progress import say, track  # noqa: E402

CASES = [
    ("separated 12 px/mm, degraded", dict(px_per_mm=12.0, **REAL)),
    ("separated 20 px/mm, degraded", dict(px_per_mm=20.0, **REAL)),
    ("separated 7 px/mm, noise+blur+JPEG", dict(px_per_mm=7.0, noise_sd=3.0, blur_px=0.8, jpeg_quality=88)),
    ("touching clusters 14 px/mm", dict(px_per_mm=14.0, cluster_fraction=0.5, noise_sd=2.0, blur_px=0.6,
                                        jpeg_quality=90)),
    ("12 MP, 300 kernels, 20 px/mm", dict(px_per_mm=20.0, size=(4000, 3000), n_kernels=300,
                                          cluster_fraction=0.2, **REAL)),
    ("18 MP scan, scratched, 2 strips", dict(SCAN_18MP)),
    # where held-out photo sets showed ricepsd behind ImageJ (docs/ricepsd.md)
    ("tan, dark rim, degraded", dict(px_per_mm=12.0, shading=0.35, **REAL)),
    ("broken 30 %, degraded", dict(px_per_mm=12.0, broken_fraction=0.3, **REAL)),
    ("broken 30 % in clusters", dict(px_per_mm=12.0, broken_fraction=0.3, cluster_fraction=0.5, noise_sd=2.0,
                                     blur_px=0.6, jpeg_quality=90)),
    ("broken 50 %, blur 1.5 px", dict(px_per_mm=12.0, broken_fraction=0.5, blur_px=1.5, noise_sd=2.0)),
]
# the reference of a case, when it is not the 15 mm square
REFS = {"18 MP scan, scratched, 2 strips": dict(ref_shape="strip", ref_mm=100.0)}


def run_timed(cmd: list[str]) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run a command; its wall seconds and CPU seconds (user + system, all its processes and threads)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r, dt, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def ricepsd_command(img: Path, out: Path, ref: dict) -> tuple[float, float]:
    """Wall and CPU seconds of one `ricepsd measure` process on one photo, start-up included."""
    exe = Path(sys.executable).with_name("ricepsd")
    cmd = [str(exe), "measure", str(img), "--out", str(out), "--no-overlays", "--fresh", "--quiet"]
    if ref:
        cmd += ["--ref-shape", ref["ref_shape"], "--ref-mm", str(ref["ref_mm"])]
    r, dt, cpu = run_timed(cmd)
    if r.returncode != 0:
        raise RuntimeError(f"ricepsd failed on {img}: {r.stderr.strip()[-300:]}")
    return dt, cpu


def imagej_measure(run_sh: Path, img: Path, out_csv: Path, min_px: int):
    r, dt, cpu = run_timed(["bash", str(run_sh), str(img), str(out_csv), str(min_px), "watershed=1|exclude=1"])
    if r.returncode != 0:
        raise RuntimeError(f"ImageJ failed on {img}: {r.stderr.strip()[-300:]}")
    return pd.read_csv(out_csv), dt, cpu


def imagej_table(df: pd.DataFrame, ref_shape: str = "square", ref_mm: float = 15.0) -> tuple[pd.DataFrame, float]:
    """ImageJ particles -> kernels in mm, with the scale from its own square
    (sqrt(Area)) or strip (sqrt(Area * AR), the length of a rectangle of that
    area and second moments; the largest strip, since ImageJ's watershed
    may cut a long strip in two)."""
    df = df.rename(columns=lambda c: c.strip())
    if ref_shape == "strip":
        # the strips: filled rectangles far longer than a kernel (and their pieces)
        strips = df[(df["Solidity"] > 0.9) & (df["AR"] > 4.0)]
        strips = strips[strips["Area"] > 0.25 * strips["Area"].max()]
        st = strips.loc[strips["Area"].idxmax()]
        mm_per_px = ref_mm / math.sqrt(st["Area"] * st["AR"])
        k = df.drop(index=strips.index)
    else:
        # the reference square: the most square-filled large particle
        cand = df[(df["Solidity"] > 0.95) & (df["AR"] < 1.2)]
        sq = cand.loc[cand["Area"].idxmax()]
        mm_per_px = ref_mm / math.sqrt(sq["Area"])
        k = df.drop(index=sq.name)
    out = pd.DataFrame({"x_px": k["X"], "y_px": k["Y"], "major_mm": k["Major"] * mm_per_px,
                        "feret_mm": k["Feret"] * mm_per_px})
    return out.reset_index(drop=True), mm_per_px


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json")
    ap.add_argument("--repeat", type=int, default=1, help="run each tool this many times per photo, keep the fastest")
    ap.add_argument("--only", help="run only the cases whose name contains this")
    ap.add_argument("--peer-dir", default=str(Path(__file__).resolve().parents[2] / "shared" / "peers" / "imagej"))
    a = ap.parse_args(argv)
    run_sh = Path(a.peer_dir) / "run.sh"
    if not run_sh.exists() or not shutil.which("java") or not Path("/usr/share/java/ij.jar").exists():
        print(f"ImageJ peer not available (need {run_sh}, java and Debian's imagej); skipped")
        return
    rows = []
    hdr = (f"{'case':34s} {'tool':8s} {'found':>9s} {'major%':>7s} {'feret%':>7s} {'scale%':>7s} {'s/photo':>8s} "
           f"{'s command':>9s} {'cpu s':>6s} {'debris':>6s} {'D10%':>6s} {'D30%':>6s} {'D60%':>6s}")
    print(hdr)
    with tempfile.TemporaryDirectory() as td:
        cases = [c for c in CASES if not a.only or a.only in c[0]]
        for name, kw in track(cases, desc="ricepsd and ImageJ", unit="cases"):
            kw = dict(kw)
            kw.setdefault("size", (2400, 1800))
            kw.setdefault("n_kernels", 150)
            ph = make_photo(seed=303, **kw)
            p = write_photo(ph, Path(td) / "photo.jpg" if kw.get("jpeg_quality") else Path(td) / "photo.png")
            truth_scale = ph.meta["mm_per_px"]
            ref = REFS.get(name, {})
            min_px = int(1.0 / truth_scale ** 2)  # the same 1 mm^2 debris limit as ours
            t_ours = t_cmd = t_ij = c_cmd = c_ij = float("inf")
            for _ in range(a.repeat):  # the tools in turn, the fastest of each: the load of a shared machine varies
                t0 = time.perf_counter()   # ours, end to end
                res = analyze(read_image(p), MeasureOptions(**ref))
                t_ours = min(t_ours, time.perf_counter() - t0)
                t, c = ricepsd_command(p, Path(td) / "out", ref)
                t_cmd, c_cmd = min(t_cmd, t), min(c_cmd, c)
                ij_raw, t, c = imagej_measure(run_sh, p, Path(td) / "ij.csv", min_px)
                t_ij, c_ij = min(t_ij, t), min(c_ij, c)
            ours = pd.DataFrame(res.kernels)
            ij, ij_scale = imagej_table(ij_raw, **ref)
            for tool, k, sc, t, tc, cc, nd in (
                    ("ricepsd", ours, res.reference.mm_per_px, t_ours, t_cmd, c_cmd, res.n_debris),
                    ("ImageJ", ij, ij_scale, t_ij, t_ij, c_ij, None)):
                m, tr, missed = match(k, ph.truth)
                row = {"case": name, "tool": tool, "found": len(tr), "true": len(tr) + missed,
                       "major_err_pct": 100 * float(np.median(np.abs(m.major_mm / tr.major_ij_mm - 1))),
                       "feret_err_pct": 100 * float(np.median(np.abs(m.feret_mm / tr.feret_mm - 1))),
                       "scale_err_pct": 100 * (sc / truth_scale - 1), "seconds": t, "seconds_command": tc,
                       "cpu_seconds_command": cc,
                       "n_kernels": len(k), "n_debris": nd, "megapixels": ph.image.shape[0] * ph.image.shape[1] / 1e6}
                # D-values of every kernel the tool measured against the truth's (border kernels excluded)
                got = characteristic_sizes(k.major_mm)
                want = characteristic_sizes(ph.truth[~ph.truth["touches_border"]].major_ij_mm)
                for x in ("D10", "D30", "D60"):
                    row[f"{x}_err_pct"] = 100 * (got[x] / want[x] - 1) if got[x] and want[x] else None
                rows.append(row)
                say(f"{name:34s} {tool:8s} {row['found']:>4d}/{row['true']:<4d} {row['major_err_pct']:>7.3f} "
                      f"{row['feret_err_pct']:>7.3f} {row['scale_err_pct']:>7.3f} {t:>8.2f} {tc:>9.2f} {cc:>6.2f} "
                      f"{'-' if nd is None else nd:>6} {row['D10_err_pct']:>+6.2f} {row['D30_err_pct']:>+6.2f} "
                      f"{row['D60_err_pct']:>+6.2f}")
            say(f"{'':34s} ricepsd / ImageJ: {t_ours / t_ij:.2f} in process, {t_cmd / t_ij:.2f} as a command, "
                f"{c_cmd / c_ij:.2f} in CPU time")
    if a.json:
        Path(a.json).write_text(json.dumps({"machine": os.uname().nodename, "cpus": os.cpu_count(),
                                            "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
