"""The mill observer's resumable state as data only: an ``.npz`` of plain arrays.

Run folders are passed between people, so nothing in them may run code when
read: the file holds numeric arrays and one JSON text, is read with
``allow_pickle=False``, carries a format version and a SHA-256 of its
contents, and anything else (a truncated or edited file, a pickle) is refused
with one line naming the file.

Layout: ``t`` (sample times), ``count``/``fn``/``ds``/``wear`` (samples x
regions x types), ``wear_all`` (samples x 4), ``grains_in`` and ``grains_t``,
the chunk arrays ``chunk_<key>`` (chunks x ...), the chunk in progress ``open_<key>``,
the residence tracking ``res_zone``/``res_since`` (per grain), ``res_passes`` (exit time, time
in the chamber) and ``res_returns``, ``profile_t`` and ``profile_exact`` (timeseries rows x
slots x 4), and ``meta``: JSON with the version, the scalars, the chunk scalars (those of the
chunk in progress as ``open``, null when none) and the time series rows.
"""
from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from ricemill.jsonutil import json_default

STATE_FILE = "mill_observer_state.npz"
LEGACY_FILE = "mill_observer_state.pkl"
VERSION = 3
_SAMPLE_KEYS = ("count", "fn", "ds", "new", "wear", "wear_all", "grains_in", "torque")
_CHUNK_ARRAYS = ("grain", "presence", "profile", "pdf_counts", "impact_counts", "screen")
_CHUNK_SCALARS = ("first", "t0", "n", "pdf_n", "pdf_above", "pdf_overflow", "impact_n", "impact_above",
                  "impact_overflow", "impact_known")
_RESIDENCE = {"zone": np.int8, "since": np.float64, "passes": np.float64, "returns": np.float64}


class StateFileError(ValueError):
    """A state file that cannot be trusted or read; the message names the file."""


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _stack(rows, tail_shape) -> np.ndarray:
    return np.stack(rows).astype(np.float64) if rows else np.zeros((0, *tail_shape))


def save(path, *, t: float, step: int, stats: dict, timeseries: list, next_ts: float,
         profile_exact: list) -> Path:
    """Write the observer's state (``stats`` from ``ContactStatistics.state_dict``) atomically."""
    path = Path(path)
    arrays = {"t": np.asarray(stats["t"], np.float64), "grains_t": np.asarray(stats["_grains_t"], np.float64)}
    for k in _SAMPLE_KEYS:
        rows = stats.get(f"_{k}", [])
        arrays[k] = _stack(rows, (0,))
    chunks = stats["_chunks"]
    for k in _CHUNK_ARRAYS:
        rows = [c[k] for c in chunks if k in c]
        if len(rows) == len(chunks) and rows:
            arrays[f"chunk_{k}"] = _stack(rows, ())
    open_chunk = stats.get("_open")
    if open_chunk is not None:
        for k in _CHUNK_ARRAYS:
            if k in open_chunk:
                arrays[f"open_{k}"] = np.asarray(open_chunk[k])
    for k, dtype in _RESIDENCE.items():
        if stats.get("_residence") is not None:
            arrays[f"res_{k}"] = np.asarray(stats["_residence"][k], dtype)
    arrays["profile_t"] = np.array([p[0] for p in profile_exact], np.float64)
    arrays["profile_exact"] = _stack([p[1] for p in profile_exact], (0, 0))
    meta = {"version": VERSION, "t": float(t), "step": int(step), "next_ts": float(next_ts),
            "chunks": [{k: c[k] for k in _CHUNK_SCALARS if k in c} for c in chunks],
            "open": None if open_chunk is None else {k: open_chunk[k] for k in _CHUNK_SCALARS if k in open_chunk},
            "timeseries": timeseries}
    meta["sha256"] = _digest(arrays)
    arrays["meta"] = np.array(json.dumps(meta, allow_nan=True, default=json_default))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path)
    return path


def load(path) -> dict:
    """The saved state as plain Python/numpy (``stats`` ready for ``load_state_dict``)."""
    path = Path(path)
    fix = "delete it and rerun without --resume, or resume from a folder you made"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise StateFileError(f"{path}: not a readable mill observer state ({str(exc).splitlines()[0]}); "
                             f"{fix}") from None
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, ValueError):
        raise StateFileError(f"{path}: no valid meta record; {fix}") from None
    if meta.get("version") != VERSION:
        raise StateFileError(f"{path}: state format version {meta.get('version')!r}, this ricedem reads "
                             f"{VERSION}; {fix}")
    if _digest(arrays) != meta.get("sha256"):
        raise StateFileError(f"{path}: contents do not match their check (truncated or edited); {fix}")
    chunks = []
    for i, c in enumerate(meta["chunks"]):
        d = dict(c)
        for k in _CHUNK_ARRAYS:
            if f"chunk_{k}" in arrays:
                d[k] = arrays[f"chunk_{k}"][i]
        chunks.append(d)
    stats = {"t": arrays["t"].tolist(), "_grains_t": arrays["grains_t"].tolist(), "_chunks": chunks}
    if meta.get("open") is not None:
        stats["_open"] = dict(meta["open"], **{k: arrays[f"open_{k}"] for k in _CHUNK_ARRAYS
                                                if f"open_{k}" in arrays})
    if all(f"res_{k}" in arrays for k in _RESIDENCE):
        stats["_residence"] = {k: arrays[f"res_{k}"] for k in _RESIDENCE}
    for k in _SAMPLE_KEYS:
        stats[f"_{k}"] = list(arrays[k]) if k in arrays else []
    profile = list(zip(arrays["profile_t"].tolist(), list(arrays["profile_exact"])))
    return {"t": meta["t"], "step": meta["step"], "next_ts": meta["next_ts"], "stats": stats,
            "timeseries": meta["timeseries"], "profile_exact": profile}
