"""Macroscopic steady state from the mean particle speed (the seed's Fig. 3).

The seed calls the mill steady 'when the time averaged velocity for all
particles just slightly fluctuates around its mean value'.  We make that
testable: the series is steady from time ``t_s`` on when, over the trailing
window ``[t_s, t_s + 2*window]``, (a) the means of the two halves differ by
less than ``rel_tol`` of their mean, and (b) the least-squares drift over the
window is less than ``rel_tol`` of the mean.  The earliest such ``t_s`` at or
after ``t_min`` is returned.

Several series may be given (rows of a 2-D ``v``); all of them must be flat.
The mill observer tests the mean speed and the chamber's hold-up (grains in
the 8 regions): a run started from another speed's steady state (the warm
presets at 700 rpm) drops its mean speed in 0.05 s and then refills the
chamber for 0.5 s, and the speed alone looked flat across that refill
(the early drop offset the later rise in both criteria).
"""
from __future__ import annotations

import numpy as np


def is_steady(t: np.ndarray, v: np.ndarray, rel_tol: float = 0.05) -> bool:
    """Is the series (t, v) flat within ``rel_tol``? (criteria (a) and (b))."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if len(t) < 4:
        return False
    mean = v.mean()
    if not mean > 0:
        return False
    half = len(v) // 2
    a, b = v[:half].mean(), v[half:].mean()
    if abs(b - a) > rel_tol * mean:
        return False
    span = t[-1] - t[0]
    if span <= 0:
        return False
    slope = np.polyfit(t - t[0], v, 1)[0]
    return abs(slope * span) <= rel_tol * mean


def detect_steady_state(t, v, window: float, rel_tol: float = 0.05, t_min: float = 0.0):
    """Earliest time >= ``t_min`` from which the series is steady.

    ``window`` is the half-length (s) of the test window.  Returns ``None``
    when the series is never steady (or too short to tell).
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    vs = v if v.ndim == 2 else v[None, :]
    if vs.ndim != 2 or t.ndim != 1 or vs.shape[1] != t.shape[0]:
        raise ValueError(f"detect_steady_state: t {t.shape} and v {v.shape} differ")
    if not window > 0:
        raise ValueError(f"detect_steady_state: window must be > 0, got {window}")
    starts = np.nonzero(t >= t_min)[0]
    for i in starts:
        t_end = t[i] + 2.0 * window
        if t_end > t[-1] + 1e-12:
            return None
        j = np.searchsorted(t, t_end, side="right")
        if all(is_steady(t[i:j], x[i:j], rel_tol) for x in vs):
            return float(t[i])
    return None
