"""Number-fraction size distributions and the characteristic sizes of the seed.

Pure computation on arrays of kernel sizes (mm); no I/O.

Two ways of reading D10, D30 and D60 are offered, both documented in
``docs/ricepsd.md``:

* from the individual kernel sizes (:func:`characteristic_sizes`): the
  empirical quantile with Hazen plotting positions ``(i - 0.5) / n`` and
  linear interpolation between order statistics;
* from the binned cumulative undersize curve (:func:`binned_characteristic_sizes`),
  the seed's way: the cumulative number fraction is known at the upper edge of
  every bin (and is 0 at the lower edge of the first bin); D_p is read off by
  linear interpolation between those points.

A quantile D_p is only reported when at least one kernel lies on each side of
it, i.e. ``n * p >= 1`` and ``n * (1 - p) >= 1``; otherwise it is ``None`` and
the reason is listed in ``notes``.  CU and CC are ``None`` when a D they need
is ``None``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PERCENTS = (10, 30, 60)


def min_kernels_for(p: float) -> int:
    """Smallest sample size with at least one kernel on each side of D_p."""
    f = p / 100.0
    return int(max(math.ceil(1.0 / f - 1e-12), math.ceil(1.0 / (1.0 - f) - 1e-12)))


def _clean(sizes) -> np.ndarray:
    a = np.asarray(sizes, dtype=float).ravel()
    a = a[np.isfinite(a)]
    if np.any(a < 0):
        raise ValueError("sizes must be non-negative")
    return np.sort(a)


def quantile_hazen(sorted_sizes: np.ndarray, p: float) -> float:
    """Empirical p-quantile (0 < p < 1) with Hazen positions (i - 0.5) / n and linear interpolation.

    numpy's ``method="hazen"`` (Hyndman and Fan's definition 5), clamped to the
    smallest and largest size beyond the first and last position.
    """
    return float(np.quantile(sorted_sizes, p, method="hazen"))


def _coefficients(d: dict) -> tuple[float | None, float | None]:
    d10, d30, d60 = d["D10"], d["D30"], d["D60"]
    cu = cc = None
    if d10 is not None and d60 is not None and d10 > 0:
        cu = d60 / d10
        if d30 is not None and d60 > 0:
            cc = d30 * d30 / (d60 * d10)
    return cu, cc


def characteristic_sizes(sizes) -> dict:
    """D10, D30, D60, CU = D60/D10 and CC = D30^2/(D60 D10) from individual sizes.

    Returns a dict with keys ``n, D10, D30, D60, CU, CC, notes``; values that
    the sample cannot support are ``None`` with a reason in ``notes``.
    """
    s = _clean(sizes)
    n = int(s.size)
    out: dict = {"n": n, "notes": []}
    for p in PERCENTS:
        need = min_kernels_for(p)
        if n < need:
            out[f"D{p}"] = None
            out["notes"].append(f"D{p} undefined: {n} kernel(s), needs at least {need}")
        else:
            out[f"D{p}"] = quantile_hazen(s, p / 100.0)
    out["CU"], out["CC"] = _coefficients(out)
    return out


def bin_edges(sizes, bin_mm: float = 0.25) -> np.ndarray:
    """Bin edges aligned on multiples of ``bin_mm`` covering every size."""
    if not (bin_mm > 0 and math.isfinite(bin_mm)):
        raise ValueError(f"bin width must be a positive number of mm, got {bin_mm!r}")
    s = _clean(sizes)
    if s.size == 0:
        return np.array([0.0, bin_mm])
    lo = math.floor(s[0] / bin_mm + 1e-9)
    hi = math.floor(s[-1] / bin_mm + 1e-9) + 1
    return np.arange(lo, hi + 1, dtype=float) * bin_mm


@dataclass
class Histogram:
    lower_mm: np.ndarray
    upper_mm: np.ndarray
    count: np.ndarray

    @property
    def center_mm(self) -> np.ndarray:
        return 0.5 * (self.lower_mm + self.upper_mm)

    @property
    def n(self) -> int:
        return int(self.count.sum())

    @property
    def number_fraction(self) -> np.ndarray:
        n = self.n
        return self.count / n if n else np.zeros_like(self.count, dtype=float)

    @property
    def cumulative_undersize(self) -> np.ndarray:
        """Fraction of kernels smaller than each bin's upper edge."""
        return np.cumsum(self.number_fraction)


def histogram(sizes, bin_mm: float = 0.25, edges=None) -> Histogram:
    """Counts per size interval [lower, upper); the last interval is closed."""
    s = _clean(sizes)
    e = bin_edges(s, bin_mm) if edges is None else np.asarray(edges, dtype=float)
    # index by floor on the aligned grid so that a size exactly on an edge goes up
    counts = np.zeros(e.size - 1, dtype=np.int64)
    if s.size:
        idx = np.searchsorted(e, s, side="right") - 1
        idx = np.clip(idx, 0, e.size - 2)
        np.add.at(counts, idx, 1)
    return Histogram(e[:-1].copy(), e[1:].copy(), counts)


def binned_characteristic_sizes(hist: Histogram) -> dict:
    """D10/D30/D60/CU/CC read off the binned cumulative undersize curve.

    The curve is the polyline through (lower edge of the first bin, 0) and
    (upper edge of bin k, cumulative fraction up to bin k).  D_p is the first
    size at which the polyline reaches p (linear interpolation inside the bin
    where it crosses).  The same sample-size rule as for individual sizes holds.
    """
    n = hist.n
    out: dict = {"n": n, "notes": []}
    x = np.concatenate([[hist.lower_mm[0]], hist.upper_mm])
    y = np.concatenate([[0.0], hist.cumulative_undersize])
    for p in PERCENTS:
        need = min_kernels_for(p)
        if n < need:
            out[f"D{p}"] = None
            out["notes"].append(f"D{p} undefined: {n} kernel(s), needs at least {need}")
            continue
        f = p / 100.0
        k = int(np.searchsorted(y, f, side="left"))  # first point with y >= f
        k = max(k, 1)
        y0, y1 = y[k - 1], y[k]
        x0, x1 = x[k - 1], x[k]
        out[f"D{p}"] = float(x0 + (f - y0) / (y1 - y0) * (x1 - x0)) if y1 > y0 else float(x1)
    out["CU"], out["CC"] = _coefficients(out)
    return out


def summarize(sizes, bin_mm: float = 0.25) -> tuple[Histogram, dict]:
    """Histogram plus the summary block of ``summary.json``."""
    s = _clean(sizes)
    hist = histogram(s, bin_mm)
    indiv = characteristic_sizes(s)
    binned = binned_characteristic_sizes(hist)
    n = int(s.size)
    summary = {
        "n_kernels": n,
        "bin_mm": bin_mm,
        **{k: indiv[k] for k in ("D10", "D30", "D60", "CU", "CC")},
        "binned": {k: binned[k] for k in ("D10", "D30", "D60", "CU", "CC")},
        "mode_center_mm": float(hist.center_mm[int(np.argmax(hist.count))]) if n else None,
        "median_mm": float(np.median(s)) if n else None,
        "mean_mm": float(s.mean()) if n else None,
        "std_mm": float(s.std(ddof=1)) if n >= 2 else None,
        "min_mm": float(s[0]) if n else None,
        "max_mm": float(s[-1]) if n else None,
        "notes": indiv["notes"] + ([] if n else ["no kernels measured"]),
    }
    return hist, summary
