"""Per-grain wear over a long milling time, from a short window of the mill.

A mill run averages over a window of a second or less, but a kernel is milled
for a minute.  Over the window most grains sit outside the chamber (in the
hopper, the annulus or the screw) and wear nothing; over a minute every grain
passes through the chamber many times.  Multiplying each grain's window rate
by the milling time therefore inflates the spread between grains.

The grains are identical and the mill is at steady state, so each grain's
wear per interval ``delta`` (a chunk of samples) is a stationary series
``w_c`` whose mean ``m`` and autocovariance ``gamma(k)`` are pooled over all
grains and time origins.  The wear over ``n`` chunks, ``W_n = sum w_c``, then
has mean ``n m`` and variance

    Var W_n = n gamma(0) + 2 sum_{k=1}^{n-1} (n - k) gamma(k).

``gamma(k)`` is measured for lags up to half the window; beyond, it follows
the exponential decay fitted to its measured tail (a grain's chance of still
being in the chamber after a lag decays with the chamber's exchange rate, as
for a two-state in/out process).  ``cv_model(T)`` = sqrt(Var W) / (n m) gives
the spread at any milling time T; the measured spread of the window sums
checks it for every window length the run covers.

Circulation figures from the per-chunk chamber presence of each grain
(the share of a chunk's samples with the grain's centre in the 8 regions):
the chamber's hold-up fraction, the exits per second (a grain counted in the
chamber in one chunk and out of it in the next) and the mean time in the
chamber per pass (in-chamber time / exits).

Pure numpy; the mill observer feeds it, ``pipelines`` evaluates
:func:`cv_model` at the experiment's milling time.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["autocovariance", "fit_tail", "variance_of_total", "cv_model", "cv_measured",
           "circulation_figures", "analyse"]


def autocovariance(w: np.ndarray, max_lag: int) -> np.ndarray:
    """Pooled autocovariance of the rows-in-time series ``w`` (chunks x grains).

    ``gamma(k) = mean over grains and c of (w[c] - m)(w[c + k] - m)`` with
    ``m`` the grand mean, for ``k = 0 .. max_lag``.
    """
    w = np.asarray(w, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 2:
        raise ValueError(f"autocovariance: need a (chunks >= 2, grains) array, got shape {w.shape}")
    max_lag = int(min(max_lag, w.shape[0] - 1))
    x = w - w.mean()
    m = w.shape[0]
    return np.array([float(np.mean(x[: m - k] * x[k:])) for k in range(max_lag + 1)])


def fit_tail(gamma: np.ndarray, delta: float, k_min: int = 2) -> tuple[float, float]:
    """Exponential ``A exp(-k delta / tau)`` fitted (least squares on the log)
    to ``gamma[k_min:]`` where it is positive; returns (A, tau in s).

    ``tau`` is ``inf`` when the tail does not decay (the window is too short
    to see the exchange); the model then keeps the last correlation.
    """
    g = np.asarray(gamma, dtype=np.float64)
    k = np.arange(len(g))
    sel = (k >= k_min) & (g > 0)
    if sel.sum() < 3:
        return (float(g[-1]) if len(g) else 0.0), math.inf
    slope, icpt = np.polyfit(k[sel] * delta, np.log(g[sel]), 1)
    if slope >= 0:
        return float(np.mean(g[sel])), math.inf
    return float(math.exp(icpt)), float(-1.0 / slope)


def variance_of_total(n_chunks: float, gamma, amp: float, tau: float, delta: float) -> float:
    """Var of the sum of ``n_chunks`` consecutive chunk wears (see module docs).

    Lags up to ``len(gamma) - 1`` use the measured ``gamma``; longer lags the
    fitted tail ``amp exp(-k delta / tau)``.  ``n_chunks`` may be fractional
    (the milling time need not be a whole number of chunks): the sum runs over
    whole lags below it with the weights ``n - k``.
    """
    g = np.asarray(gamma, dtype=np.float64)
    n = float(n_chunks)
    if not n > 0:
        raise ValueError(f"variance_of_total: n_chunks must be > 0, got {n_chunks}")
    kmax = int(math.ceil(n)) - 1
    var = n * g[0]
    lm = min(len(g) - 1, kmax)
    if lm >= 1:
        k = np.arange(1, lm + 1)
        var += 2.0 * float(np.sum((n - k) * g[1:lm + 1]))
    if kmax > lm:
        k = np.arange(lm + 1, kmax + 1, dtype=np.float64)
        tail = amp * (np.exp(-k * delta / tau) if math.isfinite(tau) else np.ones_like(k))
        var += 2.0 * float(np.sum((n - k) * tail))
    return max(var, 0.0)


def cv_model(t_s: float, summary: dict) -> float:
    """Coefficient of variation of the per-grain wear over ``t_s`` seconds,
    from the ``grain_wear_circulation`` block that :func:`analyse` returns
    (and ``summary.json`` carries)."""
    d = float(summary["chunk_s"])
    m = float(summary["mean_volume_per_chunk_m3"])
    if not m > 0:
        return math.nan
    n = t_s / d
    var = variance_of_total(n, summary["autocov_m6"], float(summary["tail_amplitude_m6"]),
                            _tau(summary["tail_time_s"]), d)
    return math.sqrt(var) / (n * m)


def _tau(v) -> float:
    return math.inf if v is None else float(v)


def cv_measured(w: np.ndarray, n: int) -> tuple[float, float]:
    """(CV across grains, share of grains with no wear) of the sums over
    ``n`` consecutive chunks, averaged over all window starts."""
    w = np.asarray(w, dtype=np.float64)
    c = np.cumsum(np.vstack([np.zeros((1, w.shape[1])), w]), axis=0)
    sums = c[n:] - c[:-n]                       # (starts, grains)
    mean = sums.mean(axis=1)
    ok = mean > 0
    if not ok.any():
        return math.nan, 1.0
    cv = float(np.mean(sums[ok].std(axis=1) / mean[ok]))
    return cv, float(np.mean(sums <= 0))


def circulation_figures(presence: np.ndarray, delta: float, grain_mass_kg: float | None = None) -> dict:
    """Hold-up fraction, exits per second, mean chamber time per pass.

    ``presence``: (chunks, grains), each grain's share of a chunk's samples in
    the chamber.  A grain counts as in the chamber in a chunk when the share
    is at least one half; an exit is an in -> out change between chunks.
    """
    p = np.asarray(presence, dtype=np.float64)
    inside = p >= 0.5
    m, n = inside.shape
    exits = int(np.sum(inside[:-1] & ~inside[1:])) if m > 1 else 0
    span = (m - 1) * delta
    frac = float(p.mean())
    out = {"chamber_fraction": frac, "exits": exits,
           "exits_per_s": exits / span if span > 0 else math.nan}
    in_time = float(inside[:-1].sum()) * delta
    out["mean_chamber_time_per_pass_s"] = in_time / exits if exits else math.nan
    out["passes_per_grain_per_s"] = out["exits_per_s"] / n if n else math.nan
    if grain_mass_kg:
        out["mass_flow_g_s"] = out["exits_per_s"] * grain_mass_kg * 1e3
    return out


def analyse(w: np.ndarray, delta: float, presence: np.ndarray | None = None,
            grain_mass_kg: float | None = None,
            windows_s=(1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0)) -> tuple[dict, list[dict]]:
    """Everything above for one run: (summary block, convergence rows).

    ``w``: per-grain wear volume per chunk (chunks x grains), m3.  The rows
    give, for window lengths from one chunk to the whole window and then the
    longer ``windows_s``, the measured CV (where the run covers the window)
    and the model's.
    """
    w = np.asarray(w, dtype=np.float64)
    m_chunks = w.shape[0]
    if m_chunks < 4:
        raise ValueError(f"grain wear circulation: {m_chunks} chunks in the averaging window; need >= 4 "
                         "(run longer)")
    max_lag = m_chunks // 2
    gamma = autocovariance(w, max_lag)
    amp, tau = fit_tail(gamma, delta)
    block = {
        "chunk_s": float(delta), "n_chunks": int(m_chunks), "n_grains": int(w.shape[1]),
        "mean_volume_per_chunk_m3": float(w.mean()),
        "autocov_m6": [float(x) for x in gamma],
        "tail_amplitude_m6": amp, "tail_time_s": tau if math.isfinite(tau) else None,
        "method": "pooled autocovariance of per-grain chunk wear, measured to half the window, "
                  "exponential tail beyond (ricedem/stats/circulation.py)",
    }
    if presence is not None:
        block.update(circulation_figures(presence, delta, grain_mass_kg))
    rows = []
    lengths = sorted(set(int(round(x)) for x in np.geomspace(1, m_chunks, 12)))
    for n in lengths:
        cv, zero = cv_measured(w, n)
        rows.append({"window_s": n * delta, "cv_measured": cv, "zero_share_measured": zero,
                     "cv_model": cv_model(n * delta, block)})
    for t in windows_s:
        if t > m_chunks * delta:
            rows.append({"window_s": float(t), "cv_measured": math.nan, "zero_share_measured": math.nan,
                         "cv_model": cv_model(t, block)})
    return block, rows
