"""Contact statistics of the mill: regions, contact types, Archard wear,
porosity, velocity PDF, steady state, block averages, Eq. (7) fit.

Pure numpy; the mill run (``ricedem.mill``) feeds it and writes the files.
"""
from .accumulate import ContactStatistics
from .archard import (H_RICE, K_RICE, RHO_RICE, archard_volume, contact_wear_rate,
                      grain_wear_rate, mass_rate_g_s)
from .blocks import block_mean, block_ratio, block_slices, block_sums
from .contacts import OTHER, PP, PR, PS, TYPE_NAMES, classify, wall_types
from .fit import LineFit, fit_line
from .porosity import porosity
from .regions import Regions
from .steady import detect_steady_state, is_steady
from .velocity import BREAKAGE_SPEED, VelocityHistogram

__all__ = [
    "ContactStatistics", "H_RICE", "K_RICE", "RHO_RICE", "archard_volume", "contact_wear_rate",
    "grain_wear_rate", "mass_rate_g_s", "block_mean", "block_ratio", "block_slices", "block_sums",
    "OTHER", "PP", "PR", "PS", "TYPE_NAMES", "classify", "wall_types", "LineFit", "fit_line",
    "porosity", "Regions", "detect_steady_state", "is_steady", "BREAKAGE_SPEED", "VelocityHistogram",
]
