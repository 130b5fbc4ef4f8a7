"""The seed's Eq. (7): Ar = p1 * n + p2, a straight line in the shaft speed."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class LineFit:
    p1: float
    p2: float
    r2: float
    p1_err: float   # one standard error
    p2_err: float
    cov: tuple      # ((var p1, cov), (cov, var p2))
    error_source: str  # 'sigma' (from the points' uncertainties) or 'residuals'

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cov"] = [list(r) for r in self.cov]
        return d

    def predict(self, n):
        return self.p1 * np.asarray(n, dtype=np.float64) + self.p2


def fit_line(x, y, sigma=None) -> LineFit:
    """Least-squares line ``y = p1 x + p2`` with R^2 and parameter errors.

    With ``sigma`` (one standard error per point, all > 0) the fit is
    weighted and the covariance comes from those errors (absolute sigma).
    Without it the covariance comes from the residual variance, which needs
    at least three points.  ``r2 = 1 - SS_res/SS_tot`` (unweighted residuals
    of the fitted line, as the seed's R^2 = 0.973 is quoted).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"fit_line: x {x.shape} and y {y.shape} must be equal 1-d")
    if len(x) < 2 or np.ptp(x) == 0:
        raise ValueError("fit_line: need at least two distinct x values")
    a = np.column_stack([x, np.ones_like(x)])
    use_sigma = sigma is not None and np.all(np.isfinite(sigma)) and np.all(np.asarray(sigma) > 0)
    if use_sigma:
        w = 1.0 / np.asarray(sigma, dtype=np.float64) ** 2
    else:
        w = np.ones_like(x)
    aw = a * w[:, None]
    cov0 = np.linalg.inv(a.T @ aw)
    p = cov0 @ (aw.T @ y)
    res = y - a @ p
    ss_res = float(res @ res)
    ss_tot = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")
    if use_sigma:
        cov = cov0
        src = "sigma"
    elif len(x) > 2:
        cov = cov0 * ss_res / (len(x) - 2)
        src = "residuals"
    else:
        cov = np.full((2, 2), np.nan)
        src = "residuals"
    return LineFit(
        p1=float(p[0]), p2=float(p[1]), r2=r2,
        p1_err=float(np.sqrt(cov[0, 0])), p2_err=float(np.sqrt(cov[1, 1])),
        cov=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        error_source=src,
    )
