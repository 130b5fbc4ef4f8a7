"""The run's box and cells, the time-step check, and factory insertion: set-up work on an
`EngineState` that the stepping loop calls at the start and every few steps."""
from __future__ import annotations

import math

import numpy as np

from ..contact.params import rayleigh_time
from ..scene import SceneError
from .bodies import place_spheres
from .errors import TimeStepError
from .insertion import place_bodies, region_bounds


def setup_domain(st, d: dict) -> None:
    """Domain box (the scene's, or everything plus a margin), skin and cell grid."""
    dom = d["simulation"]["domain"]
    if dom is not None:
        lo, hi = np.asarray(dom["min"], float), np.asarray(dom["max"], float)
    else:
        pts = []
        act = st.active[st.sbody]
        if act.any():
            pts.append(st.spos[act])
        for f in d["factories"]:
            a, b = region_bounds(f["region"])
            pts += [a[None], b[None]]
        if st.T:
            pts.append(st.tri_v0.reshape(-1, 3))
            for i, w in enumerate(d["walls"]):
                if w["type"] == "mesh" and w["motion"] and w["motion"]["type"] == "rotate":
                    c = np.asarray(w["motion"]["point"])
                    r = st.wall_rmax[i]
                    pts.append((c + np.array([[-r, -r, 0], [r, r, 0]])))
        for w in d["walls"]:
            if w["type"] in ("plane", "cylinder"):
                pts.append(np.asarray(w["point"], float)[None])
            if w["type"] == "cylinder" and w["extent"]:
                a = np.asarray(w["axis"])
                p = np.asarray(w["point"])
                for z in w["extent"]:
                    c = p + a * z
                    pts.append(c[None] - w["radius"])
                    pts.append(c[None] + w["radius"])
        allp = np.vstack(pts)
        lo, hi = allp.min(0), allp.max(0)
        size = float(np.max(hi - lo))
        pad = 0.1 * size + 4 * st.rmax
        lo, hi = lo - pad, hi + pad
    st.lo, st.hi = lo, hi
    sk = d["simulation"]["skin"]
    st.skin = float(sk) if sk else 0.4 * st.rmin
    h = 2 * st.rmax + st.skin
    ext = hi - lo
    while np.prod(np.ceil(ext / h)) > max(8 * st.S, 2_000_000):
        h *= 1.25
    st.h = h
    st.inv_h = 1.0 / h
    st.nc = tuple(int(max(1, math.ceil(e / h))) for e in ext)


def rayleigh_limit(st, d: dict, materials: list[str]) -> tuple[float, str, float]:
    """(Rayleigh time, material, sphere radius) of the most demanding sphere."""
    mats = {m["name"]: m for m in d["materials"]}
    best = None
    for mi in np.unique(st.smat):
        m = mats[materials[mi]]
        rmin = float(st.srad[st.smat == mi].min())
        tr = rayleigh_time(rmin, m["density"], m["G"], m["nu"])
        if best is None or tr < best[0]:
            best = (tr, m["name"], rmin)
    return best


def check_dt(dt: float, best, sim: dict, fname: str) -> None:
    """Refuse a dt above simulation.dt_max_fraction x the Rayleigh time (unless forced)."""
    frac = sim["dt_max_fraction"]
    if dt > frac * best[0] and not sim["force_dt"]:
        raise TimeStepError(
            f"{fname}: simulation.dt = {dt:g} s is above {frac:g} x the Rayleigh "
            f"time {best[0]:.3g} s (material {best[1]!r}, sphere radius {best[2]:g} m); use "
            f"dt <= {frac * best[0]:.3g} s, or set simulation.force_dt = true (--force-dt)")


def insert_due(st, d: dict, templates: dict, fname: str) -> None:
    """Insert what each factory owes by now (all at once, or at its rate), at random
    non-overlapping places in its region."""
    for fi, f in enumerate(d["factories"]):
        if st.t + 1e-15 < f["start"]:
            continue
        if f["rate"] is None:
            target = f["count"]
        else:
            target = min(f["count"], int(math.floor(f["rate"] * (st.t - f["start"]))) + 1)
        n = target - st.fac_inserted[fi]
        if n <= 0:
            continue
        ids = np.nonzero((st.bfactory == fi) & ~st.active)[0][:n]
        if not len(ids):
            continue
        t = templates[st.template_keys[st.btemplate[ids[0]]]]
        rng = np.random.default_rng([d["simulation"]["seed"], f["seed"], st.step_count])
        cen, qs = free_places(st, f, t, len(ids), rng)
        k = len(cen)
        if k < len(ids) and f["rate"] is None:
            raise SceneError(f"{fname}: factories[{fi}] ({f['name']}): placed only "
                             f"{st.fac_inserted[fi] + k} of {f['count']} bodies in its region; "
                             "enlarge the region, lower count, or give a rate")
        put_bodies(st, ids[:k], cen, qs, f["velocity"])
        st.fac_inserted[fi] += k


def free_places(st, f: dict, t, n: int, rng):
    """Up to n places (centres, quaternions) for bodies of template t in factory f's region,
    clear of the active spheres there."""
    lo, hi = region_bounds(f["region"])
    m = 2 * t.bounding_radius + st.skin
    act = st.active[st.sbody]
    near = act & np.all(st.spos > lo - m, axis=1) & np.all(st.spos < hi + m, axis=1)
    return place_bodies(rng, f["region"], n, t.offsets, t.radii, t.bounding_radius,
                        np.ascontiguousarray(st.spos[near]), np.ascontiguousarray(st.srad[near]),
                        f["max_tries"], orient=t.n_spheres > 1)


def put_bodies(st, ids, cen, qs, velocity) -> None:
    """Make bodies `ids` active at centres `cen`, orientations `qs`, moving at `velocity`,
    without spin, force or torque; their spheres are placed and the lists marked stale."""
    if not len(ids):
        return
    st.bpos[ids] = cen
    st.bquat[ids] = qs
    st.bvel[ids] = velocity
    st.bL[ids] = 0.0
    st.bomega[ids] = 0.0
    st.bF[ids] = 0.0
    st.bT[ids] = 0.0
    st.active[ids] = True
    place_spheres(st, ids)
    st.force_rebuild = True
