"""Shared helpers: synthetic photos with exact truth, and matching of measured kernels to truth."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

from ricepsd.synth import make_photo


def match(kernels: pd.DataFrame, truth: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """One-to-one nearest-centroid matching (within 0.3 kernel widths).

    Returns the matched measured rows, the matched truth rows and the number
    of truth kernels that no single measured kernel stands for.
    """
    tr = truth[~truth["touches_border"]].reset_index(drop=True)
    if len(kernels) == 0:
        return kernels, tr.iloc[:0], len(tr)
    tree = cKDTree(kernels[["x_px", "y_px"]].to_numpy())
    d, j = tree.query(tr[["x_px", "y_px"]].to_numpy())
    ok = d < 0.3 * tr["minor_px"].to_numpy()
    # a measured kernel claimed by two truths is a merge: count neither as found
    claimed = pd.Series(j[ok]).value_counts()
    dup = set(claimed[claimed > 1].index)
    ok &= ~np.isin(j, list(dup))
    return kernels.iloc[j[ok]].reset_index(drop=True), tr[ok].reset_index(drop=True), int((~ok).sum())


def rel_err(measured, truth) -> np.ndarray:
    return np.asarray(measured, float) / np.asarray(truth, float) - 1.0


@pytest.fixture(scope="session")
def photo_cache():
    cache: dict = {}

    def get(**kw):
        key = tuple(sorted(kw.items()))
        if key not in cache:
            kw.setdefault("size", (1600, 1200))
            kw.setdefault("n_kernels", 70)
            cache[key] = make_photo(**kw)
        return cache[key]

    return get
