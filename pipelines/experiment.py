"""The milling experiment: sample mass, time and mass loss -> measured abrasion rate.

Pure computation.  The mass removed is either ``sample_mass - mass_after`` or
``sample_mass * milling_degree / 100`` (the milling degree is the percentage
of the brown rice's mass removed, 8 % in the seed).  Its standard
uncertainty ``mass_sd`` (grams) covers the weighing and the bran that sticks
to the chamber and the collection bin (the seed's section 2.2 brushes it
out); the rate's uncertainty is ``mass_sd / milling_time``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

DEFAULT_SAMPLE_MASS_G = 120.0
DEFAULT_MILLING_TIME_S = 60.0
DEFAULT_MILLING_DEGREE_PCT = 8.0
DEFAULT_MASS_SD_G = 0.5
DEFAULT_RPM = 1400.0


@dataclass(frozen=True)
class Experiment:
    sample_mass_g: float
    milling_time_s: float
    mass_removed_g: float
    mass_sd_g: float
    source: str          # "mass-after" | "milling-degree" | "default milling degree"
    rpm: float

    @property
    def rate_g_s(self) -> float:
        return self.mass_removed_g / self.milling_time_s

    @property
    def rate_sd_g_s(self) -> float:
        return self.mass_sd_g / self.milling_time_s

    @property
    def milling_degree_pct(self) -> float:
        return 100.0 * self.mass_removed_g / self.sample_mass_g

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(rate_g_s=self.rate_g_s, rate_sd_g_s=self.rate_sd_g_s,
                 milling_degree_pct=self.milling_degree_pct)
        return d


def _positive(name: str, v: float) -> float:
    if v is None or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive number, got {v}")
    return float(v)


def experiment(sample_mass_g: float = DEFAULT_SAMPLE_MASS_G, milling_time_s: float = DEFAULT_MILLING_TIME_S,
               mass_after_g: float | None = None, milling_degree_pct: float | None = None,
               mass_sd_g: float = DEFAULT_MASS_SD_G, rpm: float = DEFAULT_RPM) -> Experiment:
    """Check the experiment's numbers and derive the removed mass.

    Raises ``ValueError`` with an option-named message on contradictory or
    impossible values.
    """
    m = _positive("--sample-mass", sample_mass_g)
    t = _positive("--milling-time", milling_time_s)
    _positive("--rpm", rpm)
    if mass_sd_g is None or not math.isfinite(mass_sd_g) or mass_sd_g < 0:
        raise ValueError(f"--mass-sd must be zero or positive, got {mass_sd_g}")
    if mass_after_g is not None and milling_degree_pct is not None:
        raise ValueError("--mass-after and --milling-degree contradict each other: give one of them")
    if mass_after_g is not None:
        if not math.isfinite(mass_after_g) or not 0 < mass_after_g < m:
            raise ValueError(f"--mass-after must be between 0 and --sample-mass ({m:g} g), got {mass_after_g:g}")
        removed, source = m - mass_after_g, "mass-after"
    else:
        source = "milling-degree"
        if milling_degree_pct is None:
            milling_degree_pct, source = DEFAULT_MILLING_DEGREE_PCT, "default milling degree"
        if not math.isfinite(milling_degree_pct) or not 0 < milling_degree_pct < 100:
            raise ValueError(f"--milling-degree is a percentage between 0 and 100, got {milling_degree_pct:g}")
        removed = m * milling_degree_pct / 100.0
    return Experiment(m, t, removed, float(mass_sd_g), source, float(rpm))
