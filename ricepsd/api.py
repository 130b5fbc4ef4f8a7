"""The public entry point: photos on disk -> tables, summary and figures."""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ricemill.jsonutil import json_default

from . import distribution
from .core import AnalysisError, MeasureOptions, analyze
from .io import ImageReadError, collect_images, read_image, write_imagej_rois, write_json
from .segment import SegmentOptions

from .contract import (IMAGE_COLUMNS, IMAGES_CSV, KERNEL_COLUMNS, KERNELS_CSV, PSD_CSV, ROI_FOLDER,  # noqa: F401
                       SUMMARY_JSON)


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
           "n_kernels": 0, "n_edge": 0, "n_debris": 0, "n_rejected": 0, "n_ref_candidates": 0,
           "ref_candidates": "", "ref_rel_uncertainty": np.nan}
    up = opts.downscale if opts.downscale and opts.downscale > 1.0 else 1.0
    kernels: list[dict] = []
    extra = None
    try:
        rgb = read_image(path)
        res = analyze(rgb, opts)
        row.update(mm_per_px=res.reference.mm_per_px, ref_side_px=res.reference.size_px,
                   n_kernels=len(res.kernels), n_edge=res.n_edge, n_debris=res.n_debris,
                   n_rejected=res.n_rejected)
        row.update(_reference_fields(res.reference, up))
        for k in res.kernels:
            kernels.append({"image": str(path), **k})
        if not res.kernels:
            row.update(status="error", error=no_kernels_message(res.n_edge, res.n_debris, res.n_rejected,
                                                                opts.segment.min_area_mm2))
        if want_outlines:
            extra = (res.outlines, res.reference.polygons)
    except (ImageReadError, AnalysisError) as exc:
        row.update(status="error", error=str(exc))
        if getattr(exc, "candidates", None):
            row.update(n_ref_candidates=len(exc.candidates),
                       ref_candidates=";".join(c.text(up) for c in exc.candidates),
                       ref_info={"how": "none (candidates disagree)", "candidates": [
                           _candidate_json(c, up, False) for c in exc.candidates]})
    except Exception as exc:  # a bug must not lose the other photos; report it on the row
        row.update(status="error", error=f"internal error ({type(exc).__name__}: {exc}); please report it")
    row["seconds"] = time.perf_counter() - t0
    return row, kernels, extra


def _candidate_json(c, up: float, used: bool) -> dict:
    return {"size_px": c.size_px * up, "sigma_px": c.sigma_px * up, "x_px": c.x_px * up, "y_px": c.y_px * up,
            "used": used}


def _reference_fields(ref, up: float) -> dict:
    """The images.csv columns about the reference, and its summary.json entry (``ref_info``)."""
    if not ref.candidates:
        return {"ref_info": {"how": ref.how}}
    best = ref.best_single_rel_uncertainty
    info = {"how": ref.how, "size_px": ref.size_px * up, "sigma_px": ref.sigma_px * up,
            "rel_uncertainty": ref.rel_uncertainty, "best_single_rel_uncertainty": best,
            "uncertainty_ratio": ref.rel_uncertainty / best if best > 0 else None,
            "candidates": [_candidate_json(c, up, i in ref.used) for i, c in enumerate(ref.candidates)]}
    return {"n_ref_candidates": len(ref.candidates), "ref_candidates": ";".join(c.text(up) for c in ref.candidates),
            "ref_rel_uncertainty": ref.rel_uncertainty, "ref_info": info}


def no_kernels_message(n_edge: int, n_debris: int, n_rejected: int, min_area_mm2: float) -> str:
    return (f"no kernels found ({n_edge} object(s) on the border, {n_debris} debris (specks under {min_area_mm2:g} mm^2 "
            f"and threads thinner than a kernel), "
            f"{n_rejected} rejected); spread the kernels apart on a darker background, inside the frame")


def overlay_names(photos) -> dict[str, str]:
    """The overlay file name of each photo, unique within the batch.

    ``name.ext`` becomes ``name_ext.jpg`` (so ``a.jpg`` and ``a.png`` give
    ``a_jpg.jpg`` and ``a_png.jpg``).  Photos from different folders with the
    same file name are named by their path below the folders' common parent,
    with ``__`` for each ``/`` (``day1/a.jpg`` -> ``day1__a_jpg.jpg``).  A name
    still taken gets ``-2``, ``-3`` ... before ``.jpg``.
    """
    def base(p: Path) -> str:
        return (p.stem + "_" + p.suffix[1:] if p.suffix else p.name) + ".jpg"

    photos = [Path(p) for p in photos]
    count: dict[str, int] = {}
    for p in photos:
        count[base(p)] = count.get(base(p), 0) + 1
    clash = [Path(os.path.abspath(p)) for p in photos if count[base(p)] > 1]
    root = Path(os.path.commonpath([str(p.parent) for p in clash])) if clash else None
    out: dict[str, str] = {}
    used: set[str] = set()
    for p in photos:
        name = base(p)
        if count[name] > 1:
            rel = Path(os.path.abspath(p)).parent.relative_to(root)
            name = "__".join([*rel.parts, name])
        stem, k = name[:-4], 2
        while name in used:
            name, k = f"{stem}-{k}.jpg", k + 1
        used.add(name)
        out[str(p)] = name
    return out


def roi_set_name(overlay_name: str) -> str:
    """The ImageJ ROI set's file name for a photo: its overlay name with ``.zip`` (``a_jpg.jpg`` -> ``a_jpg.zip``)."""
    return str(Path(overlay_name).with_suffix(".zip"))


def measure_images(paths, *, out_dir=None, ref_mm: float = 15.0, ref_shape: str = "square",
                   ref_pick: str | None = None,
                   mm_per_px: float | None = None, dpi: float | None = None, metric: str = "major",
                   bin_mm: float = 0.25, jobs: int = 1, overlays: bool = True, progress: bool = False,
                   subpixel: bool = True, split: bool = True, downscale: float = 1.0,
                   min_area_mm2: float = 1.0, log=None, backend: str = "auto", scheduler: str | None = None,
                   resume: bool = True, imagej_rois: bool = False) -> MeasureResult:
    """Measure every kernel in the given photos or folders.

    Returns a :class:`MeasureResult` whose ``kernels``, ``images`` and
    ``psd`` tables and ``summary`` dict follow docs/contracts.md.  With ``out_dir``
    the same are written there, plus ``overlays/`` and ``psd.png``, and with
    ``imagej_rois`` each photo's kernel outlines as an ImageJ ROI set in
    ``rois/`` (:func:`roi_set_name`; ROIs named by kernel id).
    A photo that cannot be measured (unreadable, no reference, references that
    disagree, no kernel) becomes an error row; it never stops the others.
    ``ref_pick`` chooses one of several references (``ricepsd.reference.PICKS``).
    ``ValueError`` is raised for invalid options.

    Photos are measured one per job: in this process, on a pool of ``jobs``
    processes, or on Dask (``backend="dask"``, or ``scheduler`` =
    an existing cluster's address); see :mod:`ricemill.jobs`.  With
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
    from .reference import PICKS
    if ref_pick is not None and ref_pick not in PICKS:
        raise ValueError(f"--ref-pick must be one of {', '.join(PICKS)}, got {ref_pick!r}")
    opts = MeasureOptions(ref_shape=ref_shape, ref_mm=ref_mm, ref_pick=ref_pick, mm_per_px=mm_per_px, dpi=dpi,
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
    want = bool(out_dir) and (overlays or imagej_rois)  # keep the outlines
    # the outline kind is part of a stored result's identity: results stored when pixel-measured
    # kernels were outlined by their convex hull are measured again, not reused as ROIs
    store = _PartStore(Path(out_dir) / "parts", (opts, want, "pixel outlines traced"), log) if out_dir else None
    results: list = [None] * len(images)
    todo = []
    for n_, p in enumerate(images):
        got = store.load(p) if (store is not None and resume) else None
        if got is not None:
            results[n_] = got
        else:
            todo.append(n_)
    bar = None
    if progress and len(todo) > 1:  # a bar on a terminal, plain lines in a log
        from ricemill.progress import make_progress
        bar = make_progress(len(todo), desc="measuring", unit="photos")
    tasks = [(images[n_], opts, want) for n_ in todo]
    if jobs and jobs > 1 or scheduler or backend not in ("auto", "serial"):
        from ricemill.jobs import run_jobs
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
    names = overlay_names(images) if want else {}
    for (row, ks, extra), p in zip(results, images):
        row = dict(row, overlay="", rois="")
        rows.append(row)
        kernels.extend(ks)
        if extra is not None:
            outlines[str(p)] = extra
            if overlays:
                row["overlay"] = names.get(str(p), "")
            if imagej_rois and ks and str(p) in names:
                row["rois"] = roi_set_name(names[str(p)])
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
               "references": [{"image": r["image"], **r["ref_info"]} for r in rows if r.get("ref_info")],
               "options": {"ref_mm": ref_mm, "ref_shape": ref_shape, "ref_pick": ref_pick, "mm_per_px": mm_per_px, "dpi": dpi,
                           "bin_mm": bin_mm, "subpixel": subpixel, "split": split, "downscale": downscale,
                           "min_area_mm2": min_area_mm2},
               "software": {"ricemill": __version__},
               "format_version": 1}
    result = MeasureResult(kdf, idf, summary, psd, Path(out_dir) if out_dir else None, outlines)
    if out_dir:
        write_outputs(result, overlays=overlays, imagej_rois=imagej_rois)
    return result


PART_FORMAT = "ricepsd-part"
PART_VERSION = 1
_PART_KEYS = {"meta", "outline_xy", "outline_len", "ref_xy", "ref_len", "sha256"}


class PartFileError(Exception):
    """A stored per-photo result that is not a valid ricepsd part file; the message is one line."""


def _part_digest(meta: bytes, arrays) -> str:
    import hashlib
    h = hashlib.sha256(f"{PART_FORMAT}/{PART_VERSION}".encode())
    h.update(len(meta).to_bytes(8, "little"))
    h.update(meta)
    for a in arrays:
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def encode_part(ident: str, res) -> dict:
    """A photo's result ``(row, kernels, extra)`` as plain arrays for ``np.savez``.

    ``meta`` is UTF-8 JSON (format, version, identity, the images.csv row,
    the kernel rows); the outlines are one float64 (n, 2) array with their
    lengths; ``sha256`` covers all of it.
    """
    row, kernels, extra = res
    polys, refpolys = extra if extra is not None else ([], [])
    meta = json.dumps({"format": PART_FORMAT, "version": PART_VERSION, "ident": ident, "row": row,
                       "kernels": kernels, "outlines": extra is not None},
                      default=json_default, allow_nan=True).encode()
    xy, lens = _stack(polys)
    ref, ref_lens = _stack(refpolys)
    digest = _part_digest(meta, (xy, lens, ref, ref_lens))
    return {"meta": np.frombuffer(meta, np.uint8), "outline_xy": xy, "outline_len": lens, "ref_xy": ref,
            "ref_len": ref_lens, "sha256": np.frombuffer(digest.encode(), np.uint8)}


def _stack(polys) -> tuple[np.ndarray, np.ndarray]:
    xy = (np.concatenate([np.asarray(q, np.float64).reshape(-1, 2) for q in polys]) if len(polys)
          else np.zeros((0, 2), np.float64))
    return xy, np.array([len(q) for q in polys], np.int64)


def _unstack(xy: np.ndarray, lens: np.ndarray) -> list[np.ndarray]:
    if xy.ndim != 2 or xy.shape[1] != 2 or lens.ndim != 1 or (lens < 0).any() or int(lens.sum()) != len(xy):
        raise PartFileError("outline arrays do not fit together")
    return list(np.split(xy, np.cumsum(lens)[:-1])) if len(lens) else []


def decode_part(path) -> tuple[str, tuple]:
    """Read a part file without pickle; ``(ident, (row, kernels, extra))`` or :class:`PartFileError`."""
    import zipfile
    try:
        z = np.load(path, allow_pickle=False)
        if not hasattr(z, "files"):
            raise PartFileError("not an npz archive")
        with z:
            keys = set(z.files)
            if keys != _PART_KEYS:
                raise PartFileError(f"unexpected contents {sorted(keys)}")
            arr = {k: z[k] for k in _PART_KEYS}
    except PartFileError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc):
            raise PartFileError("holds pickled data, which is never loaded") from None
        raise PartFileError(f"not a part file ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise PartFileError(f"unreadable ({type(exc).__name__}: {exc})") from None
    want = {"meta": np.uint8, "outline_xy": np.float64, "outline_len": np.int64, "ref_xy": np.float64,
            "ref_len": np.int64, "sha256": np.uint8}
    for k, dt in want.items():
        if arr[k].dtype != dt:
            raise PartFileError(f"{k} has dtype {arr[k].dtype}, expected {np.dtype(dt)}")
    meta = arr["meta"].tobytes()
    xy, lens, ref, ref_lens = arr["outline_xy"], arr["outline_len"], arr["ref_xy"], arr["ref_len"]
    if arr["sha256"].tobytes().decode("ascii", "replace") != _part_digest(meta, (xy, lens, ref, ref_lens)):
        raise PartFileError("SHA-256 check failed (edited or damaged)")
    try:
        m = json.loads(meta)
    except ValueError:
        raise PartFileError("metadata is not JSON") from None
    if not isinstance(m, dict) or m.get("format") != PART_FORMAT:
        raise PartFileError("not a ricepsd part file")
    if m.get("version") != PART_VERSION:
        raise PartFileError(f"format version {m.get('version')!r}, this ricepsd reads {PART_VERSION}")
    polys, refpolys = _unstack(xy, lens), _unstack(ref, ref_lens)
    extra = (polys, refpolys) if m.get("outlines") else None
    return m["ident"], (m["row"], m["kernels"], extra)


class _PartStore:
    """One file per measured photo, written atomically, keyed by the photo and the options.

    A stored result is reused only when the photo file (path, size, mtime),
    the measuring options and the ricemill version are all unchanged, so a
    re-run never mixes results made with other settings.  The files hold plain
    arrays and JSON (:func:`encode_part`), are read with ``allow_pickle=False``
    and checked against their SHA-256; anything else is ignored with a warning
    and the photo is measured again.
    """

    def __init__(self, folder: Path, opts, log=None):
        from . import __version__
        self.folder = folder
        self.tag = repr((opts, __version__))
        self.log = log

    def _key(self, photo: Path) -> tuple[Path, str]:
        import hashlib
        st = photo.stat()
        ident = f"{os.path.abspath(photo)}|{st.st_size}|{st.st_mtime_ns}|{self.tag}"
        h = hashlib.sha1(ident.encode()).hexdigest()[:16]
        return self.folder / f"{photo.stem}-{h}.npz", ident

    def load(self, photo: Path):
        try:
            path, ident = self._key(photo)
        except OSError:
            return None
        if not path.is_file():
            return None
        try:
            stored_ident, res = decode_part(path)
        except PartFileError as exc:
            if self.log is not None:
                self.log(f"{path}: stored result ignored ({exc}); measuring {photo} again")
            return None
        return res if stored_ident == ident else None

    def save(self, photo: Path, res) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        path, ident = self._key(photo)
        tmp = path.with_name(f"{path.stem}.tmp{os.getpid()}.npz")
        np.savez(tmp, **encode_part(ident, res))
        os.replace(tmp, path)


def write_outputs(result: MeasureResult, overlays: bool = True, imagej_rois: bool = False) -> None:
    out = result.out_dir
    out.mkdir(parents=True, exist_ok=True)
    result.kernels.to_csv(out / KERNELS_CSV, index=False, float_format="%.6g")
    result.images.to_csv(out / IMAGES_CSV, index=False, float_format="%.6g")
    result.psd.to_csv(out / PSD_CSV, index=False, float_format="%.6g")
    write_json(out / SUMMARY_JSON, result.summary)
    from . import plots
    plots.psd_figure(result.psd, result.summary, out / "psd.png")
    if overlays:
        (out / "overlays").mkdir(exist_ok=True)
        names = overlay_names(list(result.outlines))
        if "overlay" in result.images:
            names.update({str(i): str(n) for i, n in zip(result.images["image"], result.images["overlay"])
                          if isinstance(n, str) and n})
        for img, (polys, refpoly) in result.outlines.items():
            ks = result.kernels[result.kernels["image"] == img]
            plots.overlay(img, polys, refpoly, ks, out / "overlays" / names[img])
    if imagej_rois:
        _write_roi_sets(result, out / ROI_FOLDER)


def _write_roi_sets(result: MeasureResult, folder: Path) -> None:
    """One ImageJ ROI set per photo with kernels: its outlines, each ROI named by its kernel id."""
    names = {img: roi_set_name(n) for img, n in overlay_names(list(result.outlines)).items()}
    if "rois" in result.images:
        names.update({str(i): str(n) for i, n in zip(result.images["image"], result.images["rois"])
                      if isinstance(n, str) and n})
    folder.mkdir(exist_ok=True)
    for img, (polys, _) in result.outlines.items():
        ids = result.kernels.loc[result.kernels["image"] == img, "kernel_id"].tolist()
        if not ids:
            continue
        write_imagej_rois(folder / names[img], polys, [str(int(k)) for k in ids])
