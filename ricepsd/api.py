"""The public entry point: photos on disk -> tables, summary and figures."""
from __future__ import annotations

import os
import time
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
                   min_area_mm2: float = 1.0, log=None, backend: str = "auto", scheduler: str | None = None,
                   resume: bool = True) -> MeasureResult:
    """Measure every kernel in the given photos or folders.

    Returns a :class:`MeasureResult` whose ``kernels``, ``images`` and
    ``psd`` tables and ``summary`` dict follow docs/contracts.md.  With ``out_dir``
    the same are written there, plus ``overlays/`` and ``psd.png``.
    A photo that cannot be measured becomes an error row; it never stops the
    others.  ``ValueError`` is raised for invalid options.

    Photos are measured one per job: in this process, on a pool of ``jobs``
    processes, or on Dask (``backend="dask"``, or ``scheduler`` =
    an existing cluster's address); see :mod:`pipelines.jobs`.  With
    ``out_dir`` each photo's result is stored in ``out_dir/parts/`` as soon as
    it is measured, so an interrupted batch re-run with the same options
    measures only the photos still missing (``resume=False`` measures all).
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
    store = _PartStore(Path(out_dir) / "parts", (opts, want)) if out_dir else None
    results: list = [None] * len(images)
    todo = []
    for n_, p in enumerate(images):
        got = store.load(p) if (store is not None and resume) else None
        if got is not None:
            results[n_] = got
        else:
            todo.append(n_)
    bar = None
    if progress and len(todo) > 1:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), unit="photo", desc="measuring")
    tasks = [(images[n_], opts, want) for n_ in todo]
    if jobs and jobs > 1 or scheduler or backend not in ("auto", "serial"):
        from pipelines.jobs import run_jobs
        stream = run_jobs(_one, tasks, backend=backend, jobs=jobs, scheduler=scheduler)
    else:
        stream = ((i, _one(t), None) for i, t in enumerate(tasks))
    for i, res, exc in stream:
        n_ = todo[i]
        if exc is not None:  # the job itself died (a worker lost twice): an error row, not a stop
            res = ({"image": str(images[n_]), "status": "error", "error": f"job failed: {exc}",
                    "mm_per_px": np.nan, "ref_side_px": np.nan, "n_kernels": 0, "n_edge": 0, "n_debris": 0,
                    "n_rejected": 0, "seconds": 0.0}, [], None)
        elif store is not None:
            store.save(images[n_], res)
        results[n_] = res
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


class _PartStore:
    """One file per measured photo, written atomically, keyed by the photo and the options.

    A stored result is reused only when the photo file (path, size, mtime),
    the measuring options and the ricemill version are all unchanged, so a
    re-run never mixes results made with other settings.
    """

    def __init__(self, folder: Path, opts):
        from . import __version__
        self.folder = folder
        self.tag = repr((opts, __version__))

    def _key(self, photo: Path) -> tuple[Path, str]:
        import hashlib
        st = photo.stat()
        ident = f"{os.path.abspath(photo)}|{st.st_size}|{st.st_mtime_ns}|{self.tag}"
        h = hashlib.sha1(ident.encode()).hexdigest()[:16]
        return self.folder / f"{photo.stem}-{h}.pkl", ident

    def load(self, photo: Path):
        import pickle
        try:
            path, ident = self._key(photo)
            with open(path, "rb") as fh:
                stored_ident, res = pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError, ValueError):
            return None
        return res if stored_ident == ident else None

    def save(self, photo: Path, res) -> None:
        import pickle
        self.folder.mkdir(parents=True, exist_ok=True)
        path, ident = self._key(photo)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        with open(tmp, "wb") as fh:
            pickle.dump((ident, res), fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)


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
