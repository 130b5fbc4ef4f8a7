"""The numbers the verdict uses, each with its uncertainty.

Pure computation on arrays: kernel sizes in mm, DEM quantities in SI or g/s.
No files, no figures.  Every interval is a percentile bootstrap over kernels
(independent resampling of the before and after sets) with a fixed seed, so a
rerun on the same inputs gives the same numbers.

Definitions (also in ``docs/verdict.md``):

* D_p: the empirical p-quantile of the kernel sizes with Hazen plotting
  positions, the same definition ``ricepsd`` uses for ``summary.json``.
* mode: the maximum of a Gaussian kernel density estimate with Silverman's
  bandwidth (fixed per sample, evaluated on a 0.01 mm grid); a histogram mode
  jumps by a whole bin between resamples.
* fragment: a kernel shorter than 3/4 of a whole kernel (the rice trade's
  "broken kernel"); a whole kernel is the before set's mode, and after
  milling that mode scaled by D90(after)/D90(before).
* second mode: Silverman's (1981) critical-bandwidth test of unimodality with
  a smoothed bootstrap.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ricemill.jsonutil import to_jsonable

from . import wear as wear_mod

GRID_MM = 0.01          # KDE grid step
BROKEN_FRACTION = 0.75  # fragment: shorter than this share of a whole kernel
SECOND_MODE_MIN_SHARE = 0.03  # a mode counts when its basin holds this share of the kernels
Z95 = 1.959963984540054


@dataclass
class Estimate:
    """A number with a 95 % interval; ``lo``/``hi`` are None when unknown."""

    value: float | None
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    method: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("value", "lo", "hi"):
            v = d[k]
            if v is not None:
                v = float(v)
                d[k] = v if math.isfinite(v) else None
        return d

    @property
    def known(self) -> bool:
        return self.value is not None and math.isfinite(self.value)

    def fmt(self, digits: int = 3) -> str:
        if not self.known:
            return "n/a"
        s = f"{self.value + 0.0:.{digits}g}"   # + 0.0: no "-0"
        if self.lo is not None and self.hi is not None:
            s += f" [{self.lo + 0.0:.{digits}g}, {self.hi + 0.0:.{digits}g}]"
        return s + (f" {self.unit}" if self.unit else "")


def _interval(value, boot, unit="", method="bootstrap 95% percentile") -> Estimate:
    boot = np.asarray(boot, dtype=float)
    boot = boot[np.isfinite(boot)]
    if boot.size < 10:
        return Estimate(float(value), None, None, unit, method + " (too few finite replicates)")
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return Estimate(float(value), float(lo), float(hi), unit, method)


# --------------------------------------------------------------------- sizes

def clean_sizes(sizes) -> np.ndarray:
    a = np.asarray(sizes, dtype=float).ravel()
    return np.sort(a[np.isfinite(a) & (a > 0)])


def hazen_quantiles(samples: np.ndarray, ps) -> np.ndarray:
    """Hazen quantiles along the last axis of (already sorted) ``samples``.

    Returns shape ``(len(ps),) + samples.shape[:-1]``.
    """
    n = samples.shape[-1]
    out = []
    for p in ps:
        h = p * n - 0.5  # zero-based position
        h = min(max(h, 0.0), n - 1.0)
        i = int(math.floor(h))
        j = min(i + 1, n - 1)
        f = h - i
        out.append(samples[..., i] * (1 - f) + samples[..., j] * f)
    return np.array(out)


def silverman_bandwidth(x: np.ndarray) -> float:
    n = x.size
    sd = np.std(x, ddof=1) if n > 1 else 0.0
    q75, q25 = np.percentile(x, [75, 25]) if n else (0.0, 0.0)
    s = min(sd, (q75 - q25) / 1.34) if q75 > q25 else sd
    h = 0.9 * s * n ** (-0.2) if n else 0.0
    return float(max(h, 2 * GRID_MM))


class Grid:
    """A common size grid for densities of several samples."""

    def __init__(self, lo: float, hi: float, step: float = GRID_MM):
        self.lo = math.floor(lo / step) * step
        self.n = int(math.ceil((hi - self.lo) / step)) + 1
        self.step = step
        self.x = self.lo + step * np.arange(self.n)

    @classmethod
    def covering(cls, *samples, pad: float = 1.0) -> "Grid":
        allx = np.concatenate([np.asarray(s, float).ravel() for s in samples if len(s)])
        return cls(max(0.0, allx.min() - pad), allx.max() + pad)

    def bin_index(self, x) -> np.ndarray:
        return np.clip(np.rint((np.asarray(x) - self.lo) / self.step).astype(np.int64), 0, self.n - 1)

    def densities(self, idx_rows: np.ndarray, h: float) -> np.ndarray:
        """Binned Gaussian KDE of each row of grid indices -> (rows, grid)."""
        idx_rows = np.atleast_2d(idx_rows)
        b, n = idx_rows.shape
        flat = (np.arange(b)[:, None] * self.n + idx_rows).ravel()
        counts = np.bincount(flat, minlength=b * self.n).reshape(b, self.n).astype(float)
        dens = gaussian_filter1d(counts, sigma=h / self.step, axis=1, mode="constant", truncate=4.0)
        return dens / (n * self.step)


def count_modes(dens: np.ndarray, rel_floor: float = 1e-3) -> np.ndarray:
    """Number of local maxima of each row (ignoring the flat zero tails)."""
    d = np.atleast_2d(dens)
    floor = rel_floor * d.max(axis=1, keepdims=True)
    left = d[:, 1:-1] > d[:, :-2]
    right = d[:, 1:-1] >= d[:, 2:]
    peak = left & right & (d[:, 1:-1] > floor)
    return peak.sum(axis=1)


@dataclass
class SizeSet:
    """One set of kernel sizes with its bootstrap resamples (sorted rows)."""

    sizes: np.ndarray
    boot: np.ndarray           # (B, n) sorted resamples
    h: float                   # KDE bandwidth, mm
    idx: np.ndarray | None = None  # (B, n) indices into ``sizes`` behind ``boot``

    @property
    def n(self) -> int:
        return int(self.sizes.size)


def make_set(sizes, rng: np.random.Generator, n_boot: int) -> SizeSet:
    s = clean_sizes(sizes)
    if s.size == 0:
        return SizeSet(s, np.zeros((n_boot, 0)), 0.0, np.zeros((n_boot, 0), dtype=np.int64))
    idx = rng.integers(0, s.size, size=(n_boot, s.size))
    boot = np.sort(s[idx], axis=1)
    return SizeSet(s, boot, silverman_bandwidth(s), idx)


def kde_modes(ss: SizeSet, grid: Grid) -> tuple[float, np.ndarray]:
    """(mode of the sample, modes of the resamples) in mm."""
    d0 = grid.densities(grid.bin_index(ss.sizes)[None, :], ss.h)[0]
    mode0 = float(grid.x[int(np.argmax(d0))])
    modes = np.empty(ss.boot.shape[0])
    chunk = max(1, 2_000_000 // max(grid.n, 1))
    for a in range(0, ss.boot.shape[0], chunk):
        d = grid.densities(grid.bin_index(ss.boot[a:a + chunk]), ss.h)
        modes[a:a + chunk] = grid.x[np.argmax(d, axis=1)]
    return mode0, modes


def characteristic(ss: SizeSet) -> dict:
    """D10, D30, D60, CU, CC, median, IQR of the sample and of each resample."""
    ps = (0.10, 0.30, 0.60, 0.50, 0.25, 0.75)
    q0 = hazen_quantiles(ss.sizes, ps)
    qb = hazen_quantiles(ss.boot, ps)

    def derive(q):
        d10, d30, d60, med, q25, q75 = q
        return {"D10": d10, "D30": d30, "D60": d60, "median": med,
                "IQR": q75 - q25, "CU": d60 / d10, "CC": d30 ** 2 / (d60 * d10)}

    return {"point": derive(q0), "boot": derive(qb)}


# ----------------------------------------------------------------- fragments

def wilson(k: int, n: int) -> tuple[float, float, float]:
    """Share k/n with its Wilson 95 % score interval."""
    if n <= 0:
        return float("nan"), float("nan"), float("nan")
    p = k / n
    z = Z95
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return p, lo, hi


def share_estimate(k: int, n: int) -> Estimate:
    p, lo, hi = wilson(k, n)
    return Estimate(p, lo, hi, "", "Wilson 95% score interval")


def share_difference(k1: int, n1: int, k2: int, n2: int) -> Estimate:
    """k1/n1 - k2/n2 with Newcombe's hybrid score 95 % interval (method 10).

    Unlike a percentile bootstrap it does not collapse to [0, 0] when no
    kernel falls below the threshold, so "no fragments" is only claimed as far
    as the sample size supports it.
    """
    p1, l1, u1 = wilson(k1, n1)
    p2, l2, u2 = wilson(k2, n2)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return Estimate(d, lo, hi, "", "Newcombe hybrid score 95% interval")

def silverman_test(x: np.ndarray, grid: Grid, rng: np.random.Generator, n_boot: int = 200,
                   min_share: float = SECOND_MODE_MIN_SHARE) -> dict:
    """Silverman's test of H0 "one mode" -> p-value and the second mode.

    The critical bandwidth h_crit is the smallest bandwidth at which the KDE
    has one mode.  Smoothed bootstrap samples from the KDE at h_crit (shrunk to
    keep the sample variance) are counted for more than one mode at h_crit; the
    share is the p-value.  The modes are then located on the KDE at 0.8 h_crit
    (where the sample shows them), see :func:`kde_peaks`.
    """
    x = clean_sizes(x)
    n = x.size
    out = {"p_value": None, "h_crit_mm": None, "modes_mm": [], "second_mode_mm": None,
           "second_mode_share": None, "main_mode_mm": None}
    if n < 10:
        return out
    idx = grid.bin_index(x)[None, :]

    def nmodes(h):
        return int(count_modes(grid.densities(idx, h))[0])

    lo, hi = GRID_MM, max(np.ptp(x), 10 * GRID_MM)
    while nmodes(hi) > 1:
        hi *= 2
    if nmodes(lo) <= 1:
        h_crit = lo
    else:
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if nmodes(mid) > 1:
                lo = mid
            else:
                hi = mid
            if hi - lo < 0.2 * GRID_MM:
                break
        h_crit = hi
    sd = np.std(x, ddof=1)
    scale = 1.0 / math.sqrt(1.0 + h_crit ** 2 / sd ** 2) if sd > 0 else 1.0
    mean = x.mean()
    pick = x[rng.integers(0, n, size=(n_boot, n))]
    y = mean + (pick - mean + h_crit * rng.standard_normal((n_boot, n))) * scale
    multi = count_modes(grid.densities(grid.bin_index(y), h_crit)) > 1
    p = float(multi.mean())
    out.update(p_value=p, h_crit_mm=float(h_crit), **kde_peaks(x, grid, 0.8 * h_crit, min_share))
    return out


def kde_peaks(x: np.ndarray, grid: Grid, h: float, min_share: float = SECOND_MODE_MIN_SHARE) -> dict:
    """The peaks of the KDE at bandwidth ``h``, each with the share of kernels in its basin.

    The basins are cut at the minima between neighbouring peaks.  The
    whole-kernel mode (``main_mode_mm``) is the longest peak whose basin holds
    at least ``min_share`` of the kernels; ``second_mode_mm`` is the densest
    other such peak (so always shorter); ``second_mode_share`` is the share of
    kernels below the whole-kernel basin.
    """
    d = grid.densities(grid.bin_index(x)[None, :], h)[0]
    pk = np.flatnonzero((d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:]) & (d[1:-1] > 1e-3 * d.max())) + 1
    res = {"modes_mm": [], "main_mode_mm": None, "second_mode_mm": None, "second_mode_share": None,
           "antimode_mm": None}
    if pk.size == 0:
        return res
    cuts = [pk[i] + int(np.argmin(d[pk[i]:pk[i + 1] + 1])) for i in range(pk.size - 1)]
    edges = np.concatenate([[-np.inf], grid.x[cuts], [np.inf]])
    shares = np.histogram(x, edges)[0] / x.size
    res["modes_mm"] = [{"mm": float(grid.x[k]), "share": float(sh), "density": float(d[k])}
                       for k, sh in zip(pk, shares)]
    kept = [i for i in range(pk.size) if shares[i] >= min_share]
    if not kept:
        kept = [int(np.argmax(shares))]
    main = kept[-1]
    res["main_mode_mm"] = float(grid.x[pk[main]])
    others = [i for i in kept if i != main]
    if others:
        sec = max(others, key=lambda i: d[pk[i]])
        res.update(second_mode_mm=float(grid.x[pk[sec]]), second_mode_share=float(shares[:main].sum()),
                   antimode_mm=float(edges[main]))
    return res


# ---------------------------------------------------------------------- DEM

def impact_share(v, density, share_above=None, n_sampled=None, threshold: float = 10.0,
                 what: str = "contacts") -> Estimate:
    """Share of DEM contacts whose relative normal velocity exceeds ``threshold``; ``what`` names
    the population counted: "impacts" (|vn| at each contact's first step) or "contacts" (all
    contacts, time-sampled).

    When the DEM counted the share exactly (``share_above`` with the number of
    sampled contacts) that count is used, with a Wilson 95 % interval
    (Rule-of-three-like upper bound when none were above).  Otherwise the
    share is integrated from the velocity PDF (trapezoid), interval unknown.
    """
    if share_above is not None and n_sampled:
        n = int(n_sampled)
        p, lo, hi = wilson(int(round(float(share_above) * n)), n)
        label = "impacts (first contact steps)" if what == "impacts" else "time-sampled contacts"
        return Estimate(float(share_above), lo, hi, "", f"count of {n} {label}, Wilson 95%")
    v = np.asarray(v, float)
    f = np.asarray(density, float)
    if v.size < 2:
        return Estimate(None, method="no velocity PDF")
    total = np.trapezoid(f, v)
    if not total > 0:
        return Estimate(None, method="velocity PDF integrates to zero")
    above = v >= threshold
    if not above.any():
        return Estimate(0.0, None, None, "", f"PDF ends at {v.max():.3g} m/s, below the threshold")
    part = np.trapezoid(f[above], v[above]) if above.sum() > 1 else f[above][0] * (v[1] - v[0])
    if share_above is not None:
        return Estimate(float(share_above), None, None, "", "DEM count (sample size unknown)")
    return Estimate(float(part / total), None, None, "", "integrated from the velocity PDF")


def _mc_normal(rng, mean, sd, n):
    if sd is None or not (sd > 0):
        return np.full(n, float(mean))
    return rng.normal(mean, sd, n)


def archard_comparison(pred_g_s: float, pred_sd: float | None, meas_g_s: float, meas_sd: float | None,
                       k_dem: float, rng: np.random.Generator, n_mc: int = 20000) -> dict:
    """Ratio DEM/measured abrasion rate and the K the measured rate implies.

    Archard's V = K Fn ds / H is linear in K, so the K that reproduces the
    measured rate is ``K_dem * measured / predicted``.  Intervals by Monte
    Carlo over independent normal errors of both rates.
    """
    p = _mc_normal(rng, pred_g_s, pred_sd, n_mc)
    m = _mc_normal(rng, meas_g_s, meas_sd, n_mc)
    ok = (p > 0) & (m > 0)
    ratio = p[ok] / m[ok]
    kk = k_dem * m[ok] / p[ok]
    method = "Monte Carlo over normal errors of both rates, 95%"
    if pred_sd is None or not pred_sd > 0:
        method += " (DEM rate uncertainty unknown, taken as zero)"
    r0 = pred_g_s / meas_g_s if meas_g_s > 0 else float("nan")
    k0 = k_dem * meas_g_s / pred_g_s if pred_g_s > 0 else float("nan")
    return {
        "ratio": _interval(r0, ratio, "", method) if ratio.size else Estimate(r0),
        "implied_K": _interval(k0, kk, "", method) if kk.size else Estimate(k0),
        "K_dem": k_dem,
        "predicted_g_s": Estimate(pred_g_s, *( (pred_g_s - Z95 * pred_sd, pred_g_s + Z95 * pred_sd)
                                              if pred_sd and pred_sd > 0 else (None, None)), "g/s", "DEM"),
        "measured_g_s": Estimate(meas_g_s, *((meas_g_s - Z95 * meas_sd, meas_g_s + Z95 * meas_sd)
                                            if meas_sd and meas_sd > 0 else (None, None)), "g/s",
                                 "mass balance"),
    }


# ---------------------------------------------------------------- assembling

@dataclass
class SizeInputs:
    before_mm: np.ndarray
    after_mm: np.ndarray
    before_width_mm: np.ndarray | None = None   # minor axes, same order as before_mm
    n_boot: int = 1000
    seed: int = 0
    after_width_mm: np.ndarray | None = None    # minor axes after milling (for the width comparison)


@dataclass
class WearInputs:
    grain_volume_rate_m3_s: np.ndarray
    milling_time_s: float
    geometry: str = "uniform"
    aspect: float = 2.2 / 6.6
    removed_fraction: float | None = None  # measured mass removed / sample mass, for the calibrated variant
    scale: float = 1.0                  # DEM rate at the experiment speed / DEM rate of this run
    profile: object | None = None       # pipelines.wear.WearProfile of the DEM run, for geometry "dem"
    spread_cv: float | None = None      # CV of the per-grain wear over the milling time (circulation model)
    spread_method: str = ""             # how the per-grain spread was obtained, in words
    window_s: float | None = None       # the DEM's averaging window, s


def _estimate_hook(o):
    if isinstance(o, Estimate):
        return o.to_dict()
    if isinstance(o, dict) and set(o) >= {"value", "lo", "hi", "unit", "method"}:
        return Estimate(**{k: o[k] for k in ("value", "lo", "hi", "unit", "method")}).to_dict()
    return o


def jsonable(o):
    """`o` as plain JSON values, with every Estimate (or Estimate-shaped dict) in its own form."""
    return to_jsonable(o, _estimate_hook)


def size_evidence(inp: SizeInputs) -> tuple[dict, dict]:
    """Shift, spread, CU/CC, fragments and second mode from the two size sets.

    Returns (evidence dict of Estimates and plain numbers, internals for the
    prediction and the figures).
    """
    rng = np.random.default_rng(inp.seed)
    b = make_set(inp.before_mm, rng, inp.n_boot)
    a = make_set(inp.after_mm, rng, inp.n_boot)
    ev: dict = {"n_before": b.n, "n_after": a.n, "n_boot": inp.n_boot, "seed": inp.seed}
    internals = {"before": b, "after": a, "rng": rng}
    if b.n < 10 or a.n < 10:
        ev["note"] = "fewer than 10 kernels in a set: no size evidence computed"
        return ev, internals
    grid = Grid.covering(b.sizes, a.sizes)
    internals["grid"] = grid
    mb, mb_boot = kde_modes(b, grid)
    ma, ma_boot = kde_modes(a, grid)
    cb, ca = characteristic(b), characteristic(a)
    mm = "mm"
    ev["mode_before"] = _interval(mb, mb_boot, mm)
    ev["mode_after"] = _interval(ma, ma_boot, mm)
    ev["mode_shift"] = _interval(ma - mb, ma_boot - mb_boot, mm)
    for key in ("median", "D10", "D30", "D60", "IQR", "CU", "CC"):
        unit = "" if key in ("CU", "CC") else mm
        ev[f"{key}_before"] = _interval(cb["point"][key], cb["boot"][key], unit)
        ev[f"{key}_after"] = _interval(ca["point"][key], ca["boot"][key], unit)
    ev["median_shift"] = _interval(ca["point"]["median"] - cb["point"]["median"],
                                   ca["boot"]["median"] - cb["boot"]["median"], mm)
    ev["iqr_ratio"] = _interval(ca["point"]["IQR"] / cb["point"]["IQR"],
                                ca["boot"]["IQR"] / cb["boot"]["IQR"])
    ev["cu_ratio"] = _interval(ca["point"]["CU"] / cb["point"]["CU"],
                               ca["boot"]["CU"] / cb["boot"]["CU"])
    # fragments: shorter than 3/4 of the set's own main mode
    # whole-kernel length: the mode before milling; after milling the same mode moved like the
    # longest tenth of the kernels (D90), which stays whole under breakage and shrinks with the
    # rest under abrasion, so the reference holds even when broken pieces outnumber whole kernels
    d90b, d90a = hazen_quantiles(b.sizes, [0.9])[0], hazen_quantiles(a.sizes, [0.9])[0]
    whole_after = mb * d90a / d90b
    kb = int(np.sum(b.sizes < BROKEN_FRACTION * mb))
    ka = int(np.sum(a.sizes < BROKEN_FRACTION * whole_after))
    ev["whole_kernel_after_mm"] = whole_after
    ev["fragment_threshold_before_mm"] = BROKEN_FRACTION * mb
    ev["fragment_threshold_after_mm"] = BROKEN_FRACTION * whole_after
    ev["fragment_share_before"] = share_estimate(kb, b.n)
    ev["fragment_share_after"] = share_estimate(ka, a.n)
    ev["fragment_excess"] = share_difference(ka, a.n, kb, b.n)
    ev["second_mode_before"] = silverman_test(b.sizes, grid, rng)
    ev["second_mode_after"] = silverman_test(a.sizes, grid, rng)
    internals.update(mode_before_boot=mb_boot, mode_after_boot=ma_boot,
                     median_before_boot=cb["boot"]["median"], median_after_boot=ca["boot"]["median"])
    return ev, internals


def _ks_rows(x_rows: np.ndarray, y_rows: np.ndarray) -> np.ndarray:
    """Two-sample KS distance of paired sorted rows."""
    out = np.empty(x_rows.shape[0])
    nx, ny = x_rows.shape[1], y_rows.shape[1]
    for i, (x, y) in enumerate(zip(x_rows, y_rows)):
        z = np.concatenate([x, y])
        fx = np.searchsorted(x, z, side="right") / nx
        fy = np.searchsorted(y, z, side="right") / ny
        out[i] = np.abs(fx - fy).max()
    return out


def grain_volume_sampler(w: WearInputs, rates: np.ndarray):
    """(draw(rng, shape) -> worn volumes in mm^3 over the milling time, description).

    With the circulation model's spread (``spread_cv``): a gamma distribution
    with the DEM's mean per-grain wear over the milling time and that
    coefficient of variation (every grain passes through the chamber many
    times in a minute).  Without it: each grain's rate over the DEM's window
    times the milling time, whose spread is inflated by the grains that sat
    outside the chamber during the window.
    """
    t = w.milling_time_s
    mean = float(rates.mean() * t * 1e9)
    cv = w.spread_cv
    if cv is not None and np.isfinite(cv) and cv > 0 and mean > 0:
        k = 1.0 / cv ** 2
        text = (f"gamma distribution with the DEM's mean per-grain wear over {t:g} s and CV {cv:.3g} "
                f"({w.spread_method})")
        return (lambda rng, shape: rng.gamma(k, mean / k, size=shape)), text
    text = (f"each DEM grain's rate over its {w.window_s:.3g} s window times {t:g} s "
            if w.window_s else f"each DEM grain's window rate times {t:g} s ")
    text += "(the run gives no circulation model: the spread between grains is inflated)"
    return (lambda rng, shape: rates[rng.integers(0, rates.size, size=shape)] * t * 1e9), text


def prediction_evidence(size_ev: dict, internals: dict, inp: SizeInputs, w: WearInputs) -> dict:
    """Predicted after-milling sizes from the DEM's per-grain wear, against the measurement.

    Each before kernel gets a worn volume drawn from the DEM's per-grain wear
    over the milling time (:func:`grain_volume_sampler`) and shrinks by the
    stated wear geometry (:mod:`pipelines.wear`).  Every bootstrap replicate
    redraws the before kernels, the worn volumes and the after kernels.  The
    result for ``w.geometry`` is at the top level; ``by_geometry`` holds the
    same for every geometry that the inputs allow (``dem`` needs the DEM's
    wear profile), for the side-by-side table.
    """
    geoms = [g for g in wear_mod.GEOMETRIES if g != "dem" or w.profile is not None]
    if w.geometry not in geoms:
        return {"available": False, "reason": f"wear geometry {w.geometry!r} needs the DEM's wear profile "
                                              "(wear_profile.csv), which this DEM run does not have"}
    out = _prediction_one(size_ev, internals, inp, w, w.geometry)
    if not out.get("available"):
        return out
    out["by_geometry"] = {}
    for g in geoms:
        res = out if g == w.geometry else _prediction_one(size_ev, internals, inp, w, g)
        out["by_geometry"][g] = {k: v for k, v in res.items() if k in ("dem", "calibrated", "geometry_text")}
    return out


def _median_width_shift(inp: SizeInputs) -> float | None:
    """Median minor axis after minus before (mm), when both sets give widths."""
    if inp.before_width_mm is None or inp.after_width_mm is None:
        return None
    wb = np.asarray(inp.before_width_mm, float)
    wa = np.asarray(inp.after_width_mm, float)
    wb, wa = wb[np.isfinite(wb) & (wb > 0)], wa[np.isfinite(wa) & (wa > 0)]
    if wb.size < 10 or wa.size < 10:
        return None
    return float(np.median(wa) - np.median(wb))


def _prediction_one(size_ev: dict, internals: dict, inp: SizeInputs, w: WearInputs, geometry: str) -> dict:
    b, a = internals["before"], internals["after"]
    rng = np.random.default_rng(inp.seed + 1)
    rates = np.asarray(w.grain_volume_rate_m3_s, float)
    rates = rates[np.isfinite(rates) & (rates >= 0)] * w.scale
    if rates.size == 0 or b.n < 10 or a.n < 10:
        return {"available": False, "reason": "no per-grain wear rates or too few kernels"}
    draw, draw_text = grain_volume_sampler(w, rates)
    widths_all = None
    if inp.before_width_mm is not None and len(inp.before_width_mm) == len(inp.before_mm):
        bw = np.asarray(inp.before_width_mm, float)
        bl = np.asarray(inp.before_mm, float)
        okw = np.isfinite(bl) & (bl > 0)
        order = np.argsort(bl[okw], kind="stable")
        widths_all = bw[okw][order]
        if not np.all(np.isfinite(widths_all) & (widths_all > 0) & (widths_all <= b.sizes)):
            widths_all = None
    width_source = "measured minor axis" if widths_all is not None else f"length x {w.aspect:.3g}"
    if widths_all is None:
        widths_all = b.sizes * w.aspect

    def predict(lengths, widths, vols_mm3):
        return wear_mod.worn_length(lengths, widths, vols_mm3, geometry, w.profile)

    t = w.milling_time_s
    dem_mean = float(rates.mean() * t * 1e9)       # mm3 per grain over the milling time
    kernel_mean = float(np.mean(wear_mod.ellipsoid_volume(b.sizes, widths_all)))
    variants = {"dem": 1.0}
    if w.removed_fraction is not None and 0 < w.removed_fraction < 1 and dem_mean > 0:
        # the measured mass loss spread over the sample's kernels (each loses, on average, the milling
        # degree times the mean kernel volume; density cancels), shaped like the DEM's per-grain wear
        variants["calibrated"] = w.removed_fraction * kernel_mean / dem_mean
    out: dict = {"available": True, "geometry": geometry, "width_source": width_source,
                 "geometry_text": wear_mod.DESCRIPTION[geometry], "milling_time_s": t,
                 "grain_volume_method": draw_text, "spread_cv": w.spread_cv,
                 "n_grains": int(rates.size), "rate_scale": w.scale,
                 "mean_grain_volume_loss_mm3": dem_mean, "mean_kernel_volume_mm3": kernel_mean,
                 "calibrated_mean_volume_loss_mm3": (w.removed_fraction * kernel_mean
                                                     if "calibrated" in variants else None)}
    B = b.boot.shape[0]
    for name, factor in variants.items():
        vols = draw(rng, b.n) * factor
        pred, pred_w = wear_mod.worn_dimensions(b.sizes, widths_all, vols, geometry, w.profile)
        ok_w = pred > 0
        width_shift = float(np.median(pred_w[ok_w]) - np.median(widths_all)) if ok_w.any() else float("nan")
        gone = int(np.sum(~(pred > 0)))
        pred = np.sort(pred[pred > 0])
        if pred.size < 10:
            out[name] = {"kernels_worn_away": gone, "note": "the wear removes almost every kernel"}
            continue
        pset = SizeSet(pred, np.zeros((0, pred.size)), silverman_bandwidth(pred))
        # bootstrap: resample before kernels (with their widths) and grains
        bidx = b.idx
        gv = draw(rng, (B, b.n)) * factor
        pboot = predict(b.sizes[bidx], widths_all[bidx], gv)
        pboot = np.where(pboot > 0, pboot, 0.0)
        pboot = np.sort(pboot, axis=1)
        gmode = Grid.covering(pred, a.sizes, b.sizes)
        d0 = gmode.densities(gmode.bin_index(pred)[None, :], pset.h)[0]
        pmode = float(gmode.x[np.argmax(d0)])
        pmodes = np.empty(B)
        chunk = max(1, 2_000_000 // gmode.n)
        for s in range(0, B, chunk):
            d = gmode.densities(gmode.bin_index(pboot[s:s + chunk]), pset.h)
            pmodes[s:s + chunk] = gmode.x[np.argmax(d, axis=1)]
        pmed = hazen_quantiles(pred, [0.5])[0]
        pmed_boot = hazen_quantiles(pboot, [0.5])[0]
        bmed = size_ev["median_before"].value
        amed = size_ev["median_after"].value
        mb_boot, mdb = internals["median_before_boot"], internals["median_after_boot"]
        meas_shift = amed - bmed
        meas_shift_boot = mdb - mb_boot
        pred_shift = pmed - bmed
        # the same before resample for the prediction and the before median
        pred_shift_boot = pmed_boot - mb_boot
        mode_b = size_ev["mode_before"].value
        ks0 = _ks_rows(pred[None, :], a.sizes[None, :])[0]
        ks_boot = _ks_rows(pboot, a.boot)
        ks_ref = _ks_rows(b.sizes[None, :], a.sizes[None, :])[0]
        ks_ref_boot = _ks_rows(b.boot, a.boot)
        from scipy.stats import ks_2samp
        p_ks = float(ks_2samp(pred, a.sizes).pvalue)
        # small-size tails, each below 3/4 of its own whole-kernel length (as for the fragment share):
        # compares the shape of the lower tails even where the prediction misses the shift
        d90 = hazen_quantiles(b.sizes, [0.9])[0]
        thr = BROKEN_FRACTION * mode_b * hazen_quantiles(pred, [0.9])[0] / d90
        thr_meas = size_ev["fragment_threshold_after_mm"]
        k_pred = int(np.sum(pred < thr))
        k_meas = int(np.sum(a.sizes < thr_meas))
        explained = pred_shift / meas_shift if meas_shift != 0 else float("nan")
        with np.errstate(divide="ignore", invalid="ignore"):
            expl_boot = pred_shift_boot / meas_shift_boot
        out[name] = {
            "factor": factor,
            "kernels_worn_away": gone,
            "sizes_mm": pred,
            "mode": _interval(pmode, pmodes, "mm"),
            "median": _interval(pmed, pmed_boot, "mm"),
            "mode_shift": _interval(pmode - mode_b, pmodes - internals["mode_before_boot"], "mm"),
            "median_shift": _interval(pred_shift, pred_shift_boot, "mm"),
            "median_width_shift_mm": width_shift,
            "measured_median_width_shift_mm": _median_width_shift(inp),
            "measured_median_shift": _interval(meas_shift, meas_shift_boot, "mm"),
            "shift_explained": _interval(explained, expl_boot),
            "ks_distance": _interval(ks0, ks_boot),
            "ks_p_value": p_ks,
            "ks_distance_unmilled": _interval(ks_ref, ks_ref_boot),
            "tail_threshold_mm": thr,
            "tail_threshold_measured_mm": thr_meas,
            "tail_share_predicted": share_estimate(k_pred, pred.size),
            "tail_share_measured": share_estimate(k_meas, a.n),
            "tail_excess": share_difference(k_meas, a.n, k_pred, pred.size),
        }
    return out
