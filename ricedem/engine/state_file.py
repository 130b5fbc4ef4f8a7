"""Saved body states: start a scene from where another run left off (a warm start).

A state file (`.npz`) holds, for every body of a scene, its position, orientation, velocity
and angular velocity, plus the angle of every rotating wall, so that a new run can start from
a settled bed or from a mill already at steady state instead of filling it again. It is much
smaller than a checkpoint: no neighbour lists and no contact history (tangential springs start
from zero, which the first few steps re-establish).

Written by `ricedem save-state RUN_DIR --out FILE` (from a run's checkpoint) or
`write_state(sim, path)`; read by the engine when a scene sets `simulation.initial_state`.
Numbers are stored in float32 (positions to ~10 nm in a 0.2 m domain, far below any overlap
that matters) to keep shipped states small.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ricemill.version import package_version

from ..scene import driven_walls
from .bodies import place_spheres, set_omega, sphere_counts

FORMAT = 1


class StateFileError(ValueError):
    """A state file that cannot be read or does not fit the scene (the message names both)."""


def wall_angles(walls: list[dict], t: float, phase=None) -> dict[str, float]:
    """Angle (rad) of each rotating wall at time t: rpm 2 pi / 60 (t - start) + phase."""
    out = {}
    for i, w in enumerate(walls):
        m = w.get("motion")
        if m and m["type"] == "rotate":
            p0 = 0.0 if phase is None else float(phase[i])
            out[w["name"]] = m["rpm"] * 2 * math.pi / 60.0 * max(0.0, t - m["start"]) + p0
    return out


def geometry_fingerprint(scene_data: dict) -> str:
    """Hash of what a saved state depends on: walls (without their motion) and templates."""
    import hashlib
    walls = [{k: (Path(str(v)).name if k == "file" else v) for k, v in w.items() if k != "motion"}
             for w in scene_data["walls"]]
    blob = json.dumps({"walls": walls, "templates": scene_data["templates"]}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _meta(scene_data: dict, t: float, source: str, n_spheres) -> dict:
    ver = package_version()
    rpm = [w["motion"]["rpm"] for w in driven_walls(scene_data)]
    return {"format": FORMAT, "ricemill_version": ver, "t": float(t), "source": source,
            "fidelity": scene_data.get("fidelity"), "rpm": rpm[0] if rpm else None,
            "dt": scene_data["simulation"]["dt"], "n_bodies": int(len(n_spheres)),
            "geometry": geometry_fingerprint(scene_data)}


def save_state(path, *, bpos, bquat, bvel, bomega, active, n_spheres, angles: dict, meta: dict):
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(
        tmp, bpos=np.asarray(bpos, np.float32), bquat=np.asarray(bquat, np.float32),
        bvel=np.asarray(bvel, np.float32), bomega=np.asarray(bomega, np.float32),
        active=np.asarray(active, bool), n_spheres=np.asarray(n_spheres, np.int16),
        wall_names=np.array(list(angles), dtype="U64"),
        wall_angles=np.array([angles[k] for k in angles], np.float64),
        meta=np.array(json.dumps(meta)))
    tmp.replace(path)
    return path


def write_state(sim, path, source: str = "") -> Path:
    """Save the current body state of a Simulation."""
    walls = sim.scene.data["walls"]
    o = np.argsort(sim.body_id)            # slots in id order (memory order may be sorted)
    ns = np.diff(sim.bs_start)[o]
    return save_state(path, bpos=sim.bpos[o], bquat=sim.bquat[o], bvel=sim.bvel[o],
                      bomega=sim.bomega[o], active=sim.active[o], n_spheres=ns,
                      angles=wall_angles(walls, sim.t, sim.wall_phase),
                      meta=_meta(sim.scene.data, sim.t, source or "Simulation", ns))


def state_from_run(run_dir, out_path) -> Path:
    """Write a state file from a run folder (its checkpoint.npz and scene_resolved.json)."""
    run = Path(run_dir)
    ck = run / "checkpoint.npz"
    sj = run / "scene_resolved.json"
    for f in (ck, sj):
        if not f.is_file():
            raise StateFileError(f"{f}: not found; save-state needs a run folder written with "
                                 "checkpoints (simulation.checkpoint_every > 0)")
    data = json.loads(sj.read_text())
    with np.load(ck) as z:
        need = ("bpos", "bquat", "bvel", "bomega", "active", "t", "spos")
        miss = [k for k in need if k not in z.files]
        if miss:
            raise StateFileError(f"{ck}: not a ricedem checkpoint (missing {', '.join(miss)})")
        st = {k: z[k] for k in need}
        phase = z["wall_phase"] if "wall_phase" in z.files else None
        if "body_id" in z.files:            # memory order -> id order
            o = np.argsort(z["body_id"])
            for k in ("bpos", "bquat", "bvel", "bomega", "active"):
                st[k] = st[k][o]
    t = float(st["t"])
    n_spheres = sphere_counts(data)
    if len(n_spheres) != len(st["bpos"]):
        raise StateFileError(f"{ck}: {len(st['bpos'])} bodies, but {sj} describes {len(n_spheres)}")
    meta = _meta(data, t, f"{run.resolve()} (checkpoint at t = {t:.6g} s)", n_spheres)
    return save_state(out_path, bpos=st["bpos"], bquat=st["bquat"], bvel=st["bvel"],
                      bomega=st["bomega"], active=st["active"], n_spheres=n_spheres,
                      angles=wall_angles(data["walls"], t, phase), meta=meta)


def read_state(path) -> dict:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise StateFileError(f"{path}: not a readable state file ({exc})") from None
    need = ("bpos", "bquat", "bvel", "bomega", "active", "n_spheres", "wall_names", "wall_angles", "meta")
    miss = [k for k in need if k not in d]
    if miss:
        raise StateFileError(f"{path}: not a ricedem state file (missing {', '.join(miss)}); "
                             "write one with `ricedem save-state RUN_DIR --out FILE`")
    d["meta"] = json.loads(str(d["meta"]))
    if d["meta"].get("format") != FORMAT:
        raise StateFileError(f"{path}: state format {d['meta'].get('format')!r}, this ricedem reads {FORMAT}")
    return d


def apply_state(sim, path) -> dict:
    """Put the bodies of `sim` where the state file says; returns the file's metadata.

    The state must describe the same bodies (count and spheres per body) and name every
    rotating wall of the scene. Rotating walls take the saved angle as their phase, so a
    rotor keeps its place relative to the grains whatever rpm and start time the new run uses.
    """
    d = read_state(path)
    ns = np.diff(sim.bs_start)
    if len(d["n_spheres"]) != len(ns) or np.any(d["n_spheres"] != ns):
        raise StateFileError(
            f"{path}: holds {len(d['n_spheres'])} bodies ({int(d['n_spheres'].sum())} spheres), the "
            f"scene {sim.scene.fname} {len(ns)} ({int(ns.sum())} spheres): the state was saved from "
            "a different particle set; save one from a run of this scene")
    fp = geometry_fingerprint(sim.scene.data)
    if d["meta"].get("geometry") not in (None, fp):
        import warnings
        if sim.scene.data["simulation"].get("initial_state_fit") == "relocate":
            what = "the grains its walls cut are moved to their factory's region (simulation.initial_state_fit)"
        else:
            what = ("grains may start inside a wall (the overlap guard stops such a run). Save a state "
                    "from a run of this scene, or set simulation.initial_state_fit = \"relocate\" to "
                    "move the grains the walls cut to their factory's region.")
        warnings.warn(f"{path}: saved from a scene with other walls or grain templates than "
                      f"{sim.scene.fname}; {what}", stacklevel=3)
    names = {str(n): float(a) for n, a in zip(d["wall_names"], d["wall_angles"])}
    walls = sim.scene.data["walls"]
    unphased = wall_angles(walls, sim.t)          # where the scene's own motion puts each rotor now
    for i, w in enumerate(walls):
        if w["name"] in unphased:
            if w["name"] not in names:
                raise StateFileError(f"{path}: has no angle for rotating wall {w['name']!r} of "
                                     f"{sim.scene.fname} (it has {sorted(names) or 'none'})")
            sim.wall_phase[i] = names[w["name"]] - unphased[w["name"]]
    q = d["bquat"].astype(np.float64)
    q /= np.linalg.norm(q, axis=1)[:, None]
    sim.bpos[:] = d["bpos"]
    sim.bquat[:] = q
    sim.bvel[:] = d["bvel"]
    sim.active[:] = d["active"]
    sim.bF[:] = 0.0
    sim.bT[:] = 0.0
    om = d["bomega"].astype(np.float64)
    for b in range(sim.B):
        set_omega(sim, b, om[b])
    place_spheres(sim)
    sim.force_rebuild = True
    return d["meta"]
