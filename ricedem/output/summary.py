"""The engine part of a run's `summary.json`: what ran, how long, how fast."""
from __future__ import annotations

from ricemill.version import package_version


def run_summary(sim) -> dict:
    """Scene, time step, steps, simulated and wall time, throughput, sizes, effects, Rayleigh
    ratio, list rebuilds and the rule that called them (docs/engine_api.md), contacts and
    threads of a Simulation. `wall_s` and the throughputs are this process's: a resumed run
    counts the steps it ran itself. `compile_s`: the part of `wall_s` spent compiling kernels
    (with loading the flag-specialised step kernels from Numba's cache) or waiting for the
    compile helper; `particle_steps_per_s_without_compile` None when it was all of it."""
    wall, comp = sim.wall_clock, sim.compile_clock      # run() keeps compile_clock within wall_clock
    pss = sim.n_active * sim.steps_run / wall if wall > 0 else 0.0
    pss_run = sim.n_active * sim.steps_run / (wall - comp) if wall > comp else None
    return {"format_version": 1, "ricemill_version": package_version(), "scene": sim.scene.name,
            "dt": sim.dt, "steps": sim.step_count, "steps_run": sim.steps_run, "simulated_s": sim.t,
            "wall_s": wall, "compile_s": comp, "particle_steps_per_s": pss,
            "particle_steps_per_s_without_compile": pss_run,
            "n_particles": sim.n_active, "n_spheres": sim.n_spheres_active,
            "effects": sim.effects, "rayleigh_time_s": sim.t_rayleigh,
            "dt_over_rayleigh": sim.dt / sim.t_rayleigh, "neighbour_rebuilds": sim.n_rebuilds,
            "neighbour_rule": sim.skin_test,
            "n_contacts": sim.n_contacts(), "threads": sim.threads,
            "initial_state": _initial(sim.initial_state_meta)}


def _initial(meta) -> dict | None:
    """Where a warm start came from and how many of its grains were relocated (engine/fit.py)."""
    if not meta:
        return None
    return {k: meta.get(k) for k in ("source", "t", "rpm", "fidelity", "relocated") if k in meta}
