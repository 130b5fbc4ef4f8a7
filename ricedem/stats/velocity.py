"""Distribution of the relative normal velocity at contacts (the seed's Fig. 4).

A fixed-width histogram that can be filled sample by sample; the share of
contacts above the breakage threshold (10 m/s, the seed's impact test) is
counted exactly, not read off the histogram.
"""
from __future__ import annotations

import numpy as np
from numba import njit

BREAKAGE_SPEED = 10.0  # m/s


class VelocityHistogram:
    """Histogram of |vn| on [0, v_max) with ``bins`` equal bins plus overflow."""

    def __init__(self, v_max: float = 12.0, bins: int = 1200, threshold: float = BREAKAGE_SPEED):
        if not v_max > 0 or bins < 1:
            raise ValueError(f"VelocityHistogram: need v_max > 0 and bins >= 1, got {v_max}, {bins}")
        self.edges = np.linspace(0.0, v_max, bins + 1)
        self.counts = np.zeros(bins, dtype=np.int64)
        self.overflow = 0
        self.n = 0
        self.above = 0
        self.threshold = threshold

    def add(self, vn) -> None:
        v = np.ascontiguousarray(np.abs(np.asarray(vn, dtype=np.float64)).ravel())
        stats = np.zeros(3, np.int64)
        _add_values(v, self.edges, self.scale, self.threshold, self.counts, stats)
        self.n += int(stats[0])
        self.above += int(stats[1])
        self.overflow += int(stats[2])

    @property
    def scale(self) -> float:
        """Bins per unit of v: `hist_bin`'s first estimate of a bin."""
        return (len(self.edges) - 1) / (self.edges[-1] - self.edges[0])

    @property
    def centers(self) -> np.ndarray:
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    def density(self) -> np.ndarray:
        """Probability density (1/(m/s)); integrates to 1 - overflow share."""
        if self.n == 0:
            return np.zeros_like(self.counts, dtype=np.float64)
        return self.counts / (self.n * np.diff(self.edges))

    def share_above(self) -> float:
        """Fraction of sampled contacts with |vn| above the threshold."""
        return self.above / self.n if self.n else float("nan")

    def mode(self) -> float:
        return float(self.centers[np.argmax(self.counts)]) if self.n else float("nan")

    def mean(self) -> float:
        return float((self.counts * self.centers).sum() / max(self.counts.sum(), 1))


@njit(inline="always", cache=True)
def hist_bin(v, edges, scale):
    """Bin of v in equal-width `edges` (v in [edges[0], edges[-1])): numpy's histogram rule, the
    estimate (v - edges[0]) * scale, scale = bins / (edges[-1] - edges[0]), corrected against
    the edges themselves."""
    nb = edges.shape[0] - 1
    i = int((v - edges[0]) * scale)
    if i >= nb:
        i = nb - 1
    if v < edges[i]:
        i -= 1
    elif i != nb - 1 and v >= edges[i + 1]:
        i += 1
    return i


@njit(inline="always", cache=True)
def add_value(v, edges, scale, threshold, counts, stats):
    """VelocityHistogram.add for one |v| (v >= 0): stats = (n, above, overflow) to add to."""
    stats[0] += 1
    if v > threshold:
        stats[1] += 1
    if v >= edges[edges.shape[0] - 1]:
        stats[2] += 1
    elif v >= edges[0]:
        counts[hist_bin(v, edges, scale)] += 1


@njit(cache=True)
def _add_values(v, edges, scale, threshold, counts, stats):
    for q in range(v.shape[0]):
        add_value(v[q], edges, scale, threshold, counts, stats)
