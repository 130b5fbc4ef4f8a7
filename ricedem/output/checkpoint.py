"""Checkpoint files of a run folder (`checkpoint.npz`): the engine's full snapshot, so that a
run resumed with `--resume` continues bit for bit. Plain `.npz` (no pickle), written to a
temporary file and renamed, so a run killed while writing keeps its previous checkpoint."""
from __future__ import annotations

import os
import zipfile

import numpy as np


def save_checkpoint(sim, path) -> None:
    """Write `sim.snapshot()` to `path` atomically."""
    tmp = str(path) + ".tmp.npz"
    np.savez(tmp, **sim.snapshot())
    os.replace(tmp, path)


def load_checkpoint(sim, path) -> None:
    """Restore `sim` from `save_checkpoint`'s file; an unreadable file raises ValueError naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable checkpoint (truncated, edited or not an .npz: "
                         f"{str(exc).splitlines()[0]}); rerun without --resume") from None
    sim.restore(d)
