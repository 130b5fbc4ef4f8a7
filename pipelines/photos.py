"""Photo sets: a folder of photos (measured with ricepsd) or a finished ``ricepsd measure`` folder.

I/O only.  A folder that holds ``kernels.csv`` is read as a ``ricepsd measure``
output (docs/contracts.md); any other folder must hold photos, which are measured
through ``ricepsd.measure_images`` (or, if that API is missing, the
``ricepsd measure`` command line).  :func:`check_photo_dir` is the fast check
that runs before any long work.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ricepsd import contract

from .errors import InputError

IMAGE_EXT = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}
METRIC_COLUMN = contract.METRIC_COLUMN


@dataclass
class PhotoSet:
    label: str                       # "before" | "after"
    path: Path
    kind: str                        # "photos" | "table"
    kernels: pd.DataFrame
    images: pd.DataFrame | None
    summary: dict | None
    metric: str
    measured_dir: Path | None = None
    failed: list = field(default_factory=list)

    @property
    def sizes_mm(self) -> np.ndarray:
        return self.kernels[METRIC_COLUMN[self.metric]].to_numpy(dtype=float)

    @property
    def widths_mm(self) -> np.ndarray | None:
        if contract.WIDTH_COLUMN in self.kernels:
            return self.kernels[contract.WIDTH_COLUMN].to_numpy(dtype=float)
        return None

    @property
    def n_images(self) -> int:
        return 0 if self.images is None else len(self.images)


def list_images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXT)


def check_photo_dir(path: Path, option: str) -> str:
    """'table' or 'photos'; raises InputError with one line otherwise."""
    if not path.exists():
        raise InputError(f"{option} {path}: no such folder; point {option} at a folder of photos "
                         "or a `ricepsd measure` output folder")
    if not path.is_dir():
        raise InputError(f"{option} {path}: not a folder; give the folder that holds the photos")
    if (path / contract.KERNELS_CSV).is_file():
        _read_kernels(path / contract.KERNELS_CSV, option, "major")  # header check only happens on read
        return "table"
    if not list_images(path):
        raise InputError(f"{option} {path}: no photos (png, jpg, tif, bmp) and no kernels.csv in it; "
                         "point it at the photos or at a `ricepsd measure` output folder")
    return "photos"


def _read_kernels(csv: Path, option: str, metric: str) -> pd.DataFrame:
    try:
        df = pd.read_csv(csv)
    except pd.errors.EmptyDataError:
        raise InputError(f"{option} {csv}: empty file; rerun `ricepsd measure`") from None
    except Exception as exc:  # parser errors carry a multi-line message
        raise InputError(f"{option} {csv}: not a readable CSV ({str(exc).splitlines()[0]})") from None
    col = METRIC_COLUMN[metric]
    if col not in df.columns:
        raise InputError(f"{option} {csv}: no '{col}' column (found {', '.join(map(str, df.columns[:8]))}); "
                         "it is not a `ricepsd measure` kernels table")
    return df


def read_table_set(path: Path, label: str, option: str, metric: str) -> PhotoSet:
    kernels = _read_kernels(path / contract.KERNELS_CSV, option, metric)
    images = None
    if (path / contract.IMAGES_CSV).is_file():
        try:
            images = pd.read_csv(path / contract.IMAGES_CSV)
        except Exception:
            raise InputError(f"{option} {path / contract.IMAGES_CSV}: not a readable CSV; rerun `ricepsd measure`") from None
    summary = None
    if (path / contract.SUMMARY_JSON).is_file():
        try:
            summary = json.loads((path / contract.SUMMARY_JSON).read_text())
        except (OSError, ValueError):
            raise InputError(f"{option} {path / contract.SUMMARY_JSON}: not valid JSON; rerun `ricepsd measure`") from None
    return PhotoSet(label, path, "table", kernels, images, summary, metric, path, _failed(images))


def _failed(images: pd.DataFrame | None) -> list:
    if images is None or "status" not in images:
        return []
    bad = images[images["status"].astype(str) != "ok"]
    names = bad["image"].astype(str).tolist() if "image" in bad else [str(i) for i in bad.index]
    errs = bad["error"].fillna("").astype(str).tolist() if "error" in bad else [""] * len(names)
    return [f"{n}: {e}" if e else n for n, e in zip(names, errs)]


def measure_set(path: Path, label: str, option: str, out_dir: Path, *, metric: str = "major",
                ref_mm: float = 15.0, mm_per_px: float | None = None, bin_mm: float = 0.25,
                jobs: int = 1) -> PhotoSet:
    """Measure the photos in ``path`` into ``out_dir`` with ricepsd and read the result."""
    images = list_images(path)
    out_dir.mkdir(parents=True, exist_ok=True)
    from ricepsd import measure_images
    try:
        res = measure_images([str(p) for p in images], out_dir=str(out_dir), ref_mm=ref_mm, mm_per_px=mm_per_px,
                             metric=metric, bin_mm=bin_mm, jobs=jobs, overlays=True, progress=False)
    except ValueError as exc:
        raise InputError(f"{option} {path}: {str(exc).splitlines()[0]}") from None
    kernels = res.kernels
    if METRIC_COLUMN[metric] not in kernels.columns and len(kernels) == 0:
        kernels = pd.DataFrame(columns=[METRIC_COLUMN[metric], contract.WIDTH_COLUMN, "image"])
    return PhotoSet(label, path, "photos", kernels, res.images, dict(res.summary), metric, out_dir,
                    _failed(res.images))
