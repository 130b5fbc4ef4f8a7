"""Block averages: a mean and its standard error from correlated samples.

The samples of a DEM run are correlated in time, so the naive standard
error sqrt(var/n) is too small.  Cutting the averaging window into ``nb``
contiguous blocks that are each longer than the correlation time and using
the spread of the block means gives an honest error (Flyvbjerg & Petersen
1989).
"""
from __future__ import annotations

import numpy as np


def block_slices(n: int, n_blocks: int) -> list[slice]:
    """``n_blocks`` contiguous, nearly equal slices covering ``range(n)``."""
    if n_blocks < 1:
        raise ValueError(f"block_slices: n_blocks must be >= 1, got {n_blocks}")
    if n < n_blocks:
        raise ValueError(f"block_slices: {n} samples cannot fill {n_blocks} blocks")
    edges = np.linspace(0, n, n_blocks + 1).round().astype(int)
    return [slice(edges[i], edges[i + 1]) for i in range(n_blocks)]


def block_sums(x: np.ndarray, n_blocks: int) -> np.ndarray:
    """Sum of the samples in each block along axis 0: shape (n_blocks, ...)."""
    x = np.asarray(x, dtype=np.float64)
    return np.stack([x[s].sum(axis=0) for s in block_slices(len(x), n_blocks)])


def block_mean(x: np.ndarray, n_blocks: int = 10):
    """Mean over axis 0 and its standard error from ``n_blocks`` block means.

    Returns ``(mean, stderr)``; with one block, ``stderr`` is NaN.
    """
    x = np.asarray(x, dtype=np.float64)
    sl = block_slices(len(x), n_blocks)
    means = np.stack([x[s].mean(axis=0) for s in sl])
    mean = x.mean(axis=0)
    if n_blocks < 2:
        return mean, np.full_like(mean, np.nan)
    return mean, means.std(axis=0, ddof=1) / np.sqrt(n_blocks)


def block_ratio(num: np.ndarray, den: np.ndarray, n_blocks: int = 10):
    """Ratio of sums ``sum(num)/sum(den)`` and its standard error.

    For 'mean force per contact' = sum of forces / number of contacts.  The
    error is the spread of the per-block ratios over sqrt(n_blocks) (blocks
    whose denominator is zero are left out).  NaN where ``sum(den) == 0``.
    """
    num = np.asarray(num, dtype=np.float64)
    den = np.asarray(den, dtype=np.float64)
    if num.shape != den.shape:
        raise ValueError(f"block_ratio: shapes {num.shape} and {den.shape} differ")
    tn, td = num.sum(axis=0), den.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(td > 0, tn / np.where(td > 0, td, 1.0), np.nan)
        bn, bd = block_sums(num, n_blocks), block_sums(den, n_blocks)
        r = np.where(bd > 0, bn / np.where(bd > 0, bd, 1.0), np.nan)
    ok = np.isfinite(r).sum(axis=0)
    rr = np.where(np.isfinite(r), r, 0.0)
    m = rr.sum(axis=0) / np.maximum(ok, 1)
    var = (np.where(np.isfinite(r), rr - m, 0.0) ** 2).sum(axis=0) / np.maximum(ok - 1, 1)
    err = np.where(ok >= 2, np.sqrt(var / np.maximum(ok, 1)), np.nan)
    return ratio, err
