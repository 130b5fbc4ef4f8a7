"""The contract of a ricedem mill run folder: files, their columns, and summary.json keys.

The writer (ricedem/mill/output.py) and every reader (pipelines/dem.py) import these names,
so a file or key cannot be renamed on one side only. docs/contracts.md describes them.
"""
from __future__ import annotations

# files every mill run folder holds, with the columns a reader may rely on
RUN_FILES = {
    "regions.csv": ("region", "contact_type", "contact_number", "mean_normal_force_N",
                    "mean_sliding_distance_m", "abrasion_rate_g_s"),
    "porosity.csv": ("region", "porosity"),
    "timeseries.csv": ("t", "mean_speed_m_s", "n_contacts"),
    "velocity_pdf.csv": ("v_m_s", "density"),
    "grain_wear.csv": ("grain", "volume_rate_m3_s"),
}
# files written when the observer is asked for them
OPTIONAL_FILES = {
    "regions_err.csv": ("region", "contact_type", "contact_number_err", "mean_normal_force_N_err",
                        "mean_sliding_distance_m_err", "abrasion_rate_g_s_err"),
    "wear_profile.csv": ("slot", "segment_lo_rel", "segment_hi_rel", "pp_m3_s", "pr_m3_s", "ps_m3_s",
                         "total_m3_s"),
    "grain_wear_convergence.csv": ("window_s", "cv_measured", "cv_model"),
    "screen_pressure.csv": ("face", "strip", "z_lo_m", "z_hi_m", "area_m2", "mean_normal_force_N", "pressure_Pa"),
}

SUMMARY_FORMAT_VERSION = 1
COMPILE_SAY_S = 5.0      # a run's closing line and its report line name `compile_s` from this long
# summary.json keys of a mill run
RATE = "abrasion_rate_g_s"                   # {"total", "pp", "pr", "ps"} g/s
RATE_ERR = "abrasion_rate_err_g_s"           # one standard error (block averages), same keys
SHARE_ABOVE_BREAKAGE = "share_contacts_above_breakage"
N_CONTACTS_SAMPLED = "n_contacts_sampled"
# |vn| at the first step of each contact (impact speeds, the seed's Fig. 4): share above the
# breakage speed and how many impacts the samples caught (null / 0 when unknown)
IMPACT_SHARE_ABOVE_BREAKAGE = "impact_share_above_breakage"
N_IMPACTS_SAMPLED = "n_impacts_sampled"
CONSTANTS = "constants"                      # the physical constants the run used (below)
# keys of summary["constants"]
ARCHARD_K = "archard_K"                      # Archard wear coefficient (-)
HARDNESS_PA = "hardness_Pa"                  # H of Eq. (3)
DENSITY_KG_M3 = "grain_density_kg_m3"        # converts worn volume to mass
BREAKAGE_SPEED_M_S = "breakage_speed_m_s"    # impact speed above which kernels break


def constants(k: float, h: float, rho: float, breakage_speed: float) -> dict:
    """The `constants` entry of summary.json."""
    return {ARCHARD_K: float(k), HARDNESS_PA: float(h), DENSITY_KG_M3: float(rho),
            BREAKAGE_SPEED_M_S: float(breakage_speed)}
