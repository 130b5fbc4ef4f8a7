"""What the mill's contact statistics give beyond the region tables: shaft torque and power, the
screen pressure map, residence times and the circulation's per-grain wear spread.

Pure computation on a :class:`ricedem.stats.ContactStatistics` and its ``result()``; one code path
for both producers of a mill result folder (the mill observer of ``ricedem simulate`` and
``ricedem analyze liggghts``), so the two write the same summary keys with the same meaning.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from ricedem.scene import driven_walls
from ricedem.stats import circulation
from ricedem.stats.pressure import ScreenMap


def torque_walls(scene_data: dict, walls) -> tuple[dict, tuple | None]:
    """({part: [wall indices]}, (point, unit axis)) of the driven rotating walls (shaft, screw,
    ribs: ``ricedem.scene.driven_walls``), for ContactStatistics' torque; ({}, None) when no wall
    rotates. ``walls``: (name, part, index) of every wall of the run, as the contacts number them."""
    driven = driven_walls(scene_data)
    names = {w.get("name") for w in driven}
    parts: dict = {}
    for name, part, index in walls:
        if name in names:
            parts.setdefault(part, []).append(int(index))
    if not driven:
        return parts, None
    m = driven[0]["motion"]
    ax = np.asarray(m.get("axis", [0.0, 0.0, 1.0]), np.float64)
    return parts, (np.asarray(m.get("point", [0.0, 0.0, 0.0]), np.float64), ax / np.linalg.norm(ax))


def screen_map(dims, params: dict):
    """The screen pressure map's bins for the mill `dims` (MillDimensions) and the observer's
    `params`, or None when ``params["screen_map"]`` is off."""
    if not params.get("screen_map"):
        return None
    return ScreenMap(dims.screen_sides, dims.screen_apothem, dims.screen_rotation, dims.rib_z0,
                     dims.screen_top, int(params["screen_strips_per_face"]), int(params["screen_bands"]))


def circulation_spread(res: dict, grain_mass_kg: float):
    """(summary block, table rows) of the per-grain wear spread against window length, or None
    when the averaging window holds fewer than four chunks."""
    w = res["grain_chunk_volume_m3"]
    if w.shape[0] < 4:
        warnings.warn(f"mill statistics: {w.shape[0]} chunks of {res['chunk_s']:.3g} s in the averaging "
                      "window; no per-grain wear spread (grain_wear_convergence.csv) computed. Run longer.")
        return None
    pres = res["grain_chunk_presence"]
    return circulation.analyse(w, res["chunk_s"], pres if pres.shape == w.shape else None, grain_mass_kg)


def derived_results(stats, res: dict, rpm: float, grain_mass_kg: float) -> dict:
    """The summary blocks and tables derived from ``res = stats.result(...)``.

    Returns {"extra": summary keys, "screen": screen_pressure.csv rows or None,
    "residence_times_s": array, "convergence": grain_wear_convergence.csv rows or None}.
    Power is the power the shaft delivers: -torque (the grains' torque on the rotor) x omega.
    """
    extra: dict = {}
    conv = circulation_spread(res, grain_mass_kg)
    if conv is not None:
        extra["grain_wear_circulation"] = conv[0]
    if "torque_N_m" in res:
        omega = rpm * 2.0 * math.pi / 60.0
        extra["shaft_torque_N_m"] = res["torque_N_m"]
        extra["shaft_torque_err_N_m"] = res["torque_N_m_err"]
        extra["shaft_power_W"] = {k: -v * omega for k, v in res["torque_N_m"].items()}
        extra["shaft_power_err_W"] = {k: v * abs(omega) for k, v in res["torque_N_m_err"].items()}
    screen = None
    if "screen_force_N" in res:
        sm = stats.screen_map
        screen = sm.table(res["screen_force_N"])
        extra["screen_pressure"] = sm.summary(res["screen_force_N"])
        cn, fn = res["contact_number"][:, 2], res["mean_normal_force_N"][:, 2]
        extra["screen_pressure"]["regions_total_normal_force_N"] = float(np.nansum(cn * fn))
    resid = stats.residence(res["t_first"])
    extra["residence"] = {k: v for k, v in resid.items() if k != "times_s"}
    return {"extra": extra, "screen": screen, "residence_times_s": resid["times_s"],
            "convergence": conv[1] if conv is not None else None}
