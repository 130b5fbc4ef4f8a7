"""The public entry point: photos on disk -> tables, summary and figures."""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from . import distribution
from .core import AnalysisError, MeasureOptions, analyze
from .io import ImageReadError, collect_images, read_image, write_json
from .segment import SegmentOptions

KERNEL_COLUMNS = ["image", "kernel_id", "x_px", "y_px", "major_mm", "minor_mm", "feret_mm",
                  "min_feret_mm", "area_mm2", "aspect", "solidity", "split", "angle_deg"]
IMAGE_COLUMNS = ["image", "status", "error", "mm_per_px", "ref_side_px", "n_kernels", "n_edge",
                 "n_debris", "n_rejected", "seconds"]


@dataclass
class MeasureResult:
    kernels: pd.DataFrame
    images: pd.DataFrame
    summary: dict
    psd: pd.DataFrame
    out_dir: Path | None = None
    outlines: dict = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        ok = int((self.images["status"] == "ok").sum()) if len(self.images) else 0
        failed = len(self.images) - ok
        if ok == 0:
            return 2
        return 3 if failed else 0


def _one(args):
    path, opts, want_outlines = args
    t0 = time.perf_counter()
    row = {"image": str(path), "status": "ok", "error": "", "mm_per_px": np.nan, "ref_side_px": np.nan,
           "n_kernels": 0, "n_edge": 0, "n_debris": 0, "n_rejected": 0}
    kernels: list[dict] = []
    extra = None
    try:
        rgb = read_image(path)
        res = analyze(rgb, opts)
        row.update(mm_per_px=res.reference.mm_per_px, ref_side_px=res.reference.size_px,
                   n_kernels=len(res.kernels), n_edge=res.n_edge, n_debris=res.n_debris,
                   n_rejected=res.n_rejected)
        for k in res.kernels:
            kernels.append({"image": str(path), **k})
        if want_outlines:
            extra = (res.outlines, res.reference.polygon)
    except (ImageReadError, AnalysisError) as exc:
        row.update(status="error", error=str(exc))
    except Exception as exc:  # a bug must not lose the other photos; report it on the row
        row.update(status="error", error=f"internal error ({type(exc).__name__}: {exc}); please report it")
    row["seconds"] = time.perf_counter() - t0
    return row, kernels, extra


def measure_images(paths, *, out_dir=None, ref_mm: float = 15.0, ref_shape: str = "square",
                   mm_per_px: float | None = None, dpi: float | None = None, metric: str = "major",
                   bin_mm: float = 0.25, jobs: int = 1, overlays: bool = True, progress: bool = False,
                   subpixel: bool = True, split: bool = True, downscale: float = 1.0,
                   min_area_mm2: float = 1.0, log=None) -> MeasureResult:
    """Measure every kernel in the given photos or folders.

    Returns a :class:`MeasureResult` whose ``kernels``, ``images`` and
    ``psd`` tables and ``summary`` dict follow CONTRACTS.md.  With ``out_dir``
    the same are written there, plus ``overlays/`` and ``psd.png``.
    A photo that cannot be measured becomes an error row; it never stops the
    others.  ``ValueError`` is raised for invalid options.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    if not ref_mm > 0:
        raise ValueError(f"--ref-mm must be a positive size in mm, got {ref_mm}")
    if mm_per_px is not None and not mm_per_px > 0:
        raise ValueError(f"--mm-per-px must be positive, got {mm_per_px}")
    if dpi is not None and not dpi > 0:
        raise ValueError(f"--dpi must be positive, got {dpi}")
    if metric not in ("major", "feret"):
        raise ValueError(f"--metric must be 'major' or 'feret', got {metric!r}")
    if not bin_mm > 0:
        raise ValueError(f"--bin-mm must be positive, got {bin_mm}")
    if ref_shape not in ("square", "strip", "disc"):
        raise ValueError(f"--ref-shape must be square, strip or disc, got {ref_shape!r}")
    opts = MeasureOptions(ref_shape=ref_shape, ref_mm=ref_mm, mm_per_px=mm_per_px, dpi=dpi,
                          subpixel=subpixel, downscale=downscale,
                          segment=replace(SegmentOptions(), split=split, min_area_mm2=min_area_mm2))
    images, problems = collect_images(paths)
    rows: list[dict] = [{"image": str(p), "status": "error", "error": why, "mm_per_px": np.nan,
                         "ref_side_px": np.nan, "n_kernels": 0, "n_edge": 0, "n_debris": 0,
                         "n_rejected": 0, "seconds": 0.0} for p, why in problems]
    if log is not None:
        for p, why in problems:
            log(f"{p}: {why}")
    kernels: list[dict] = []
    outlines: dict = {}
    want = bool(out_dir) and overlays
    tasks = [(p, opts, want) for p in images]
    bar = None
    if progress and len(tasks) > 1:
        from tqdm import tqdm
        bar = tqdm(total=len(tasks), unit="photo", desc="measuring")
    if jobs and jobs > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as ex:
            results = []
            for r in ex.map(_one, tasks):
                results.append(r)
                if bar:
                    bar.update()
    else:
        results = []
        for t in tasks:
            results.append(_one(t))
            if bar:
                bar.update()
    if bar:
        bar.close()
    for (row, ks, extra), p in zip(results, images):
        rows.append(row)
        kernels.extend(ks)
        if extra is not None:
            outlines[str(p)] = extra
        if log is not None and row["status"] == "error":
            log(f"{row['image']}: {row['error']}")
    kdf = pd.DataFrame(kernels, columns=KERNEL_COLUMNS)
    idf = pd.DataFrame(rows, columns=IMAGE_COLUMNS)
    sizes = kdf["major_mm" if metric == "major" else "feret_mm"].to_numpy(float)
    hist, summ = distribution.summarize(sizes, bin_mm)
    psd = pd.DataFrame({"lower_mm": hist.lower_mm, "upper_mm": hist.upper_mm, "center_mm": hist.center_mm,
                        "count": hist.count, "number_fraction": hist.number_fraction,
                        "cumulative_undersize": hist.cumulative_undersize})
    from . import __version__
    summary = {"metric": metric, **summ,
               "images_ok": int((idf["status"] == "ok").sum()), "images_failed": int((idf["status"] != "ok").sum()),
               "n_edge": int(idf["n_edge"].sum()), "n_debris": int(idf["n_debris"].sum()),
               "n_rejected": int(idf["n_rejected"].sum()), "n_split": int(kdf["split"].sum()) if len(kdf) else 0,
               "options": {"ref_mm": ref_mm, "ref_shape": ref_shape, "mm_per_px": mm_per_px, "dpi": dpi,
                           "bin_mm": bin_mm, "subpixel": subpixel, "split": split, "downscale": downscale,
                           "min_area_mm2": min_area_mm2},
               "software": {"ricemill": __version__},
               "format_version": 1}
    result = MeasureResult(kdf, idf, summary, psd, Path(out_dir) if out_dir else None, outlines)
    if out_dir:
        write_outputs(result, overlays=overlays)
    return result


def write_outputs(result: MeasureResult, overlays: bool = True) -> None:
    out = result.out_dir
    out.mkdir(parents=True, exist_ok=True)
    result.kernels.to_csv(out / "kernels.csv", index=False, float_format="%.6g")
    result.images.to_csv(out / "images.csv", index=False, float_format="%.6g")
    result.psd.to_csv(out / "psd.csv", index=False, float_format="%.6g")
    write_json(out / "summary.json", result.summary)
    from . import plots
    plots.psd_figure(result.psd, result.summary, out / "psd.png")
    if overlays:
        (out / "overlays").mkdir(exist_ok=True)
        for img, (polys, refpoly) in result.outlines.items():
            ks = result.kernels[result.kernels["image"] == img]
            plots.overlay(img, polys, refpoly, ks, out / "overlays" / (Path(img).stem + ".jpg"))
