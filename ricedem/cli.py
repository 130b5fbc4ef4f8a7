"""`ricedem` command line: thin click wrappers around plain functions.

Commands: `simulate` (ricedem.run.simulate_scene), `verify` (ricedem.verify.run_all),
`save-state` (ricedem.engine.state_file.state_from_run).
Exit codes: 0 ok, 2 bad scene/usage (one line, no traceback), 3 verification failed,
4 the run became unstable (last good state written).
Other command modules register themselves below (see `_register_extra`).
"""
from __future__ import annotations

import json
import os
import sys

import click


@click.group()
def main():
    """ricedem: DEM simulation of a rice mill (Hertz-Mindlin, multi-sphere grains, meshes)."""


def _fail(msg, code=2):
    click.echo(f"ricedem: error: {msg}", err=True)
    sys.exit(code)


@main.command()
@click.argument("scene", required=False, default="vertical-mill")
@click.option("--rpm", type=float, default=None, help="speed of the driven rotating walls (rpm)")
@click.option("--out", "out", default="ricedem-out", show_default=True, help="output folder")
@click.option("--duration", type=float, default=None, help="simulated time (s); default from the scene")
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE",
              help="override a scene value, e.g. --set simulation.dt=1e-5 (repeatable)")
@click.option("--fidelity", default=None, help="apply the scene's [fidelity.NAME] preset")
@click.option("--resume", is_flag=True, help="continue from OUT/checkpoint.npz (same command line)")
@click.option("--vtk-every", type=float, default=None,
              help="write a ParaView frame (vtk/*.vtu + .pvd) every S seconds of simulated time; "
                   "0: none; default: the scene's [output] vtk_every")
@click.option("--checkpoint-every", type=float, default=None, help="checkpoint interval (s)")
@click.option("--force-dt", is_flag=True, help="accept a dt above the Rayleigh limit")
@click.option("--threads", type=int, default=None, help="Numba threads (default: all cores)")
@click.option("--no-progress", is_flag=True, help="no progress bar")
@click.option("--allow-plugins", is_flag=True,
              help="run builder/factory code from outside ricedem that the scene names (only for scenes you trust)")
def simulate(scene, rpm, out, duration, sets, fidelity, resume, vtk_every, checkpoint_every,
             force_dt, threads, no_progress, allow_plugins):
    """Run SCENE (a TOML file or a built-in name; default vertical-mill) into --out."""
    if allow_plugins:
        from .plugins import ENV
        os.environ[ENV] = "1"
    from .engine import InstabilityError, TimeStepError
    from .run import simulate_scene
    from .scene import SceneError, load_scene
    overrides = {}
    for s in sets:
        if "=" not in s:
            _fail(f"--set {s!r}: expected KEY.PATH=VALUE")
        k, v = s.split("=", 1)
        overrides[k.strip()] = v.strip()
    if force_dt:
        overrides["simulation.force_dt"] = "true"
    try:
        sc = load_scene(scene, overrides=overrides, fidelity=fidelity)
        fid = sc.data.get("fidelity")
        if fid:
            how = "asked for" if fidelity else "the scene's default; --fidelity to choose another"
            click.echo(f"ricedem: {sc.name}: fidelity preset {fid!r} ({how})", err=True)
        summ = simulate_scene(sc, out, duration=duration, rpm=rpm, resume=resume,
                              vtk_every=vtk_every, progress=not no_progress, threads=threads,
                              checkpoint_every=checkpoint_every)
    except (SceneError, TimeStepError) as exc:
        _fail(str(exc), 2)
    except InstabilityError as exc:
        _fail(f"{exc} -- last good state written to {out}/last_good_particles.csv", 4)
    except OSError as exc:
        _fail(f"{exc.filename or ''}: {exc.strerror}", 2)
    from .contract import COMPILE_SAY_S
    comp = summ.get("compile_s", 0.0)
    bare = summ.get("particle_steps_per_s_without_compile")
    rate = f"{summ['particle_steps_per_s']:.3g} particle-steps/s"
    if comp >= COMPILE_SAY_S:
        rate += f", {bare:.3g} without the compiling" if bare else ""
        how = f"{summ['wall_s']:.1f} s, {comp:.1f} s of it compiling kernels ({rate})"
    else:
        how = f"{summ['wall_s']:.1f} s ({rate})"
    ran = summ.get("steps_run", summ["steps"])
    steps = f"{summ['steps']} steps" + (f" ({ran} of them in this run)" if ran != summ["steps"] else "")
    click.echo(f"ricedem: {steps}, {summ['simulated_s']:.4g} s simulated in {how}; results in {out}", err=True)


@main.command()
@click.option("--json", "as_json", is_flag=True, help="print the table as JSON")
@click.option("--case", "cases", multiple=True, help="run only these cases (repeatable)")
def verify(as_json, cases):
    """Analytical single-contact benchmarks (Chung & Ooi 2011 tests 1-8 and more)."""
    from .verify import CASES, run_all
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        _fail(f"--case {unknown[0]!r}: known cases: {', '.join(CASES)}")
    rows = run_all(list(cases) or None)
    ok = all(r.ok for r in rows)
    if as_json:
        click.echo(json.dumps({"pass": ok, "rows": [r.as_dict() for r in rows]}, indent=2))
    else:
        w = max(len(r.case) for r in rows)
        q = max(len(r.quantity) for r in rows)
        click.echo(f"{'case':<{w}}  {'quantity':<{q}}  {'expected':>12}  {'got':>12}  {'error':>9}  {'tol':>8}")
        for r in rows:
            click.echo(f"{r.case:<{w}}  {r.quantity:<{q}}  {r.expected:>12.6g}  {r.got:>12.6g}  "
                       f"{r.error:>9.2e}  {r.tol:>8.1e}  {'ok' if r.ok else 'FAIL'}")
        click.echo(f"{sum(r.ok for r in rows)}/{len(rows)} within tolerance")
    sys.exit(0 if ok else 3)


@main.command("save-state")
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--out", "out", required=True, help="state file to write (.npz)")
def save_state(run_dir, out):
    """Save the bodies of RUN_DIR's last checkpoint as a state file.

    A scene starts from it with `simulation.initial_state = "FILE"` (a warm start: no fill,
    no settling). The file holds positions, orientations, velocities and the rotor angle.
    """
    from .engine.state_file import StateFileError, read_state, state_from_run
    if not out.endswith(".npz"):
        _fail(f"--out {out}: the state file must end in .npz")
    try:
        p = state_from_run(run_dir, out)
        m = read_state(p)["meta"]
    except StateFileError as exc:
        _fail(str(exc), 2)
    except OSError as exc:
        _fail(f"{exc.filename or out}: {exc.strerror}", 2)
    import os
    click.echo(f"ricedem: state of {m['n_bodies']} bodies at t = {m['t']:.6g} s "
               f"(rpm {m['rpm']}) written to {p} ({os.path.getsize(p) / 1e3:.0f} kB)", err=True)


def _register_extra():
    """Commands that live in other modules (e.g. `sweep` from ricedem.mill) add themselves here."""
    from .liggghts.cli import register
    from .mill.cli_sweep import sweep   # `ricedem sweep` (the mill's Eq. 7 speed sweep)
    main.add_command(sweep)
    from .mill.cli_sensitivity import sensitivity   # `ricedem sensitivity` (the seed's open choices)
    main.add_command(sensitivity)
    register(main)                      # `ricedem export liggghts`, `ricedem analyze liggghts`


_register_extra()
