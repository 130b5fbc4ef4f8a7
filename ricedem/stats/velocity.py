"""Distribution of the relative normal velocity at contacts (the seed's Fig. 4).

A fixed-width histogram that can be filled sample by sample; the share of
contacts above the breakage threshold (10 m/s, the seed's impact test) is
counted exactly, not read off the histogram.
"""
from __future__ import annotations

import numpy as np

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
        v = np.abs(np.asarray(vn, dtype=np.float64))
        self.n += v.size
        self.above += int(np.count_nonzero(v > self.threshold))
        self.overflow += int(np.count_nonzero(v >= self.edges[-1]))
        c, _ = np.histogram(v[v < self.edges[-1]], bins=self.edges)
        self.counts += c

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
