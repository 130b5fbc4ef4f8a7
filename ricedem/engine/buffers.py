"""Reusable buffers for the arrays that every list rebuild and force call fills.

Allocating the per-contact outputs and the rebuild's lists afresh page-faulted megabytes at
every rebuild (a sixth of a mill run's CPU time was spent in the kernel). A `Pool` hands out
views of buffers that grow by 25 % when too small and are otherwise reused. The force kernels
rewrite their outputs before anything reads them, so reuse needs no zeroing.
"""
from __future__ import annotations

import numpy as np


class Pool:
    def __init__(self):
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, n: int, tail=(), dtype=np.float64, fill=None) -> np.ndarray:
        """A length-n view of buffer `name` (reallocated when its row shape or dtype changes);
        `fill` sets the view's values."""
        a = self._bufs.get(name)
        if a is None or a.shape[0] < n or a.shape[1:] != tuple(tail) or a.dtype != dtype:
            a = np.zeros((int(n * 1.25) + 16,) + tuple(tail), dtype)
            self._bufs[name] = a
        v = a[:n]
        if fill is not None:
            v[...] = fill
        return v

    def rows(self, name: str, n: int, width: int, align: int = 64) -> np.ndarray:
        """An (n, width) float64 view whose rows start on `align`-byte boundaries (width * 8 a
        multiple of align)."""
        a = self._bufs.get(name)
        if a is None or a.shape[0] < n:
            m = int(n * 1.25) + 16
            raw = np.zeros(m * width + align // 8, np.float64)
            off = (-raw.ctypes.data % align) // 8
            a = raw[off:off + m * width].reshape(m, width)
            self._bufs[name] = a
        return a[:n]

    def double(self, name: str, parity: int, n: int, tail=(), dtype=np.int64) -> np.ndarray:
        """Double-buffered lists: a rebuild reads the old lists (history transfer) while it
        writes the new ones, and the next rebuild writes over the older pair (`parity` is the
        rebuild count's lowest bit). Arrays a list ever took from elsewhere (restore, reorder)
        are not pooled."""
        return self.get(f"{name}#{parity & 1}", n, tail, dtype)
