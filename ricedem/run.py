"""`simulate_scene`: the plain function behind `ricedem simulate` (scene -> run folder)."""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from ricemill.cores import CoreShare

from .engine import InstabilityError, Simulation
from .plugins import PluginError, builtin_hook, load_callable
from .output.checkpoint import load_checkpoint, save_checkpoint
from .output import VtkWriter, write_particles_csv, write_state_csv, write_summary
from .scene import Scene, SceneError, driven_walls
from .stats.archard import MeshWear

CHECKPOINT = "checkpoint.npz"


def simulate_scene(scene: Scene, out_dir, duration=None, rpm=None, resume=False, vtk_every=None,
                   progress=True, threads=None, checkpoint_every=None) -> dict:
    """Run a scene into `out_dir`; returns the summary dict. Raises SceneError,
    TimeStepError (bad input) or InstabilityError (after writing the last good state)."""
    out = Path(out_dir)
    _check_writable(out)
    d = scene.data
    if rpm is not None:
        if scene.set_rpm(rpm) == 0:
            raise SceneError(f"{scene.fname}: --rpm {rpm:g}: the scene has no rotating wall")
    sim_cfg = d["simulation"]
    total = float(sim_cfg["duration"] if duration is None else duration)
    if total <= 0:
        raise SceneError(f"{scene.fname}: simulation.duration: must be > 0 (or give --duration)")
    ck_every = float(sim_cfg["checkpoint_every"] if checkpoint_every is None else checkpoint_every)
    for o in d["observers"]:
        try:
            check = builtin_hook(o["factory"], "check_run", f"{scene.fname}: observers")
        except PluginError as exc:
            raise SceneError(str(exc)) from None
        why = check(d, total) if check is not None else None
        if why:
            raise SceneError(f"{scene.fname}: observers: {why}")
    vtk = float(d["output"]["vtk_every"] if vtk_every is None else vtk_every)
    if not vtk >= 0:
        raise SceneError(f"{scene.fname}: --vtk-every {vtk:g}: must be >= 0 (0: no frames)")
    (out / "scene_resolved.json").write_text(scene.to_json())
    sim = Simulation(scene, threads=threads)
    ck = out / CHECKPOINT
    if resume:
        if not ck.exists():
            raise SceneError(f"--resume: no {CHECKPOINT} in {out}")
        try:
            load_checkpoint(sim, ck)
        except KeyError as exc:
            raise SceneError(f"--resume: {ck} does not match this scene (no {exc})") from None
        except ValueError as exc:
            msg = str(exc)
            raise SceneError(msg if msg.startswith(str(ck)) else f"--resume: {ck} does not match this scene "
                             f"({msg})") from None
        if len(sim.bpos) != sim.B:
            raise SceneError(f"--resume: {ck} holds a different number of bodies")
        print(f"resumed from {ck} at t = {sim.t:.6g} s (step {sim.step_count})", file=sys.stderr)
    observers = []
    sample_every = 10
    for o in d["observers"]:
        try:
            fac = load_callable(o["factory"], f"{scene.fname}: observers")
        except PluginError as exc:
            raise SceneError(str(exc)) from None
        try:
            observers.append(fac(sim, scene, o["params"], out))
        except ValueError as exc:       # a refused parameter or saved state: the message names it
            raise SceneError(str(exc)) from None
        sample_every = o["sample_every"]
    if observers:                      # the mesh frames' wear, at the observers' sampling
        observers.insert(0, MeshWear(sample_every))
    if vtk > 0:
        vtk = max(vtk, sim.dt)          # an interval below one step: a frame every step
    writer = VtkWriter(out, resume_t=sim.t if resume else None) if vtk > 0 else None
    if writer is not None:
        writer.meshes(sim)
        if sim.step_count == 0:
            writer.frame(sim)
    remaining = total - sim.t
    share = CoreShare(cores=sim.threads) if threads is None and sim.threads > 1 else None
    with share if share is not None else contextlib.nullcontext():
        if share is not None:              # no --threads: share the cores with other runs (ricemill.cores)
            sim.set_threads(share.threads())
            sim.add_callback(lambda s: s.set_threads(share.threads()), every=50)
        try:
            if remaining > 0.5 * sim.dt:
                sim.run(remaining, observers=observers, sample_every=sample_every, progress=progress,
                        on_checkpoint=(lambda s: save_checkpoint(s, ck)) if ck_every > 0 else None,
                        checkpoint_every=ck_every,
                        on_frame=writer.frame if writer else None, frame_every=vtk)
        except ValueError as exc:
            if isinstance(exc, SceneError):
                raise
            # an observer refusing the run's outcome (e.g. too short for its statistics)
            write_particles_csv(sim, out / "particles_final.csv")
            write_summary(sim, out / "summary.json", {"status": "observer_error", "error": str(exc)})
            raise SceneError(str(exc)) from None
        except InstabilityError as exc:
            lg = exc.last_good
            if lg is not None:
                write_state_csv(out / "last_good_particles.csv", lg["bpos"], lg["bvel"], lg["bomega"], lg["active"],
                                lg.get("body_id"))
                np.savez(out / "last_good_state.npz", **lg)
            write_summary(sim, out / "summary.json", {"status": "unstable", "error": str(exc),
                                                      "last_good_t": None if lg is None else float(lg["t"])})
            raise
    if writer is not None:
        if not writer.frames or writer.frames[-1][0] < sim.t - 0.5 * sim.dt:
            writer.frame(sim)           # the end state, when the interval does not divide the run
        writer.close()
    extra = {"status": "ok", "rpm": _rpm(d), "fidelity": d.get("fidelity"), "threads_shared": share is not None,
             "fidelity_purpose": d.get("fidelity_purpose"), "fidelity_accuracy": d.get("fidelity_accuracy")}
    for ob in observers:
        extra.update(getattr(ob, "summary_extra", {}) or {})
    write_particles_csv(sim, out / "particles_final.csv")
    if ck_every > 0:
        save_checkpoint(sim, ck)
    return write_summary(sim, out / "summary.json", extra)


def _check_writable(out: Path) -> None:
    """Refuse an output folder that cannot be made or written, before any work starts."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ricedem-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise SceneError(f"--out {out}: cannot write there ({exc.strerror or exc}); choose another --out") from None


def _rpm(d):
    w = driven_walls(d)
    return w[0]["motion"]["rpm"] if w else None
