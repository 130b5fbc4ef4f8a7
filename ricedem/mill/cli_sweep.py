"""``ricedem sweep``: thin click wrapper around :func:`ricedem.mill.sweep.run_sweep`."""
from __future__ import annotations

import sys

import click


def _split_args(args, rpms):
    """``--rpm 700 1050 1400``: click takes 700 for --rpm and leaves the other
    numbers as positional arguments; a non-numeric one is the scene."""
    scene, speeds = None, list(rpms)
    for a in args:
        try:
            speeds.append(float(a))
        except ValueError:
            if scene is not None:
                raise click.UsageError(f"two scenes given: {scene!r} and {a!r}")
            scene = a
    return scene, speeds


@click.command("sweep")
@click.argument("args", nargs=-1)
@click.option("--rpm", "rpms", type=float, multiple=True,
              help="Shaft speeds: --rpm 700 1050 1400.")
@click.option("--out", "out", default="ricedem-sweep", show_default=True, help="Output folder.")
@click.option("--fidelity", default=None, help="Fidelity preset of the scene (default: the scene's default).")
@click.option("--set", "sets", multiple=True, help="Scene override key.path=value (repeatable).")
@click.option("--duration", type=float, default=None, help="Simulated time per run, s.")
@click.option("--jobs", type=int, default=None, help="Runs at once (default: as many as cores and speeds).")
@click.option("--grid", "grids", multiple=True, metavar="KEY=V1,V2,...",
              help="Sweep any scene value (repeatable; the runs are the Cartesian product), "
                   "e.g. --grid rpm=700,1050,1400 --grid walls.ribs.params.rib_angle_deg=45,60,75.")
@click.option("--backend", type=click.Choice(["auto", "serial", "process", "dask"]), default="auto",
              show_default=True, help="How runs are spread (dask: pip install 'ricemill[dask]').")
@click.option("--scheduler", default=None, metavar="ADDRESS", help="An existing Dask cluster, e.g. tcp://host:8786.")
@click.option("--refit", is_flag=True, help="Do not simulate: refit the runs already in OUT.")
@click.option("--no-progress", is_flag=True,
              help="No progress display (runs done, running, left, ETA: a bar on a terminal, else a line "
                   "per finished run and every 30 s).")
def sweep(args, rpms, out, fidelity, sets, duration, jobs, grids, backend, scheduler, refit, no_progress):
    """One simulation per speed (or grid point) and the seed's Eq. (7) fit: OUT/sweep.json.

    ARGS: an optional scene (file or built-in name; default vertical-mill).
    Every run lands in its own folder when it finishes; running the same
    sweep again reuses finished runs and simulates only the missing ones.
    Progress on stderr: runs done, running and left, and the ETA.
    """
    from pathlib import Path

    scene, rpms = _split_args(args, rpms)
    from .sweep import fit_sweep, parse_grid, read_summary, run_grid, run_sweep, write_comparison

    try:
        grid = parse_grid(grids)
    except ValueError as e:
        raise click.UsageError(str(e))
    if rpms and "rpm" in grid:
        raise click.UsageError("give the speeds either with --rpm or with --grid rpm=..., not both")
    if rpms:
        grid = {"rpm": [float(r) for r in rpms], **grid}
    if not grid:
        raise click.UsageError("give at least one speed: --rpm 700 1050 1400 (or --grid KEY=V1,V2)")
    try:
        if list(grid) != ["rpm"] and not refit:
            res = run_grid(grid, Path(out), scene=scene, fidelity=fidelity, sets=sets, jobs=jobs,
                           duration=duration, backend=backend, scheduler=scheduler,
                           log=lambda m: click.echo(m, err=True), progress=not no_progress)
            for r in res["runs"]:
                click.echo(f"{r['settings']}: {'ok' if r['ok'] else 'FAILED'} -> {r['dir']}")
            for f in res.get("fits", []):
                click.echo(f"{f['settings']}: Ar = p1 n + p2, p1 = {f.get('p1', float('nan')):.4g}, "
                           f"p2 = {f.get('p2', float('nan')):.4g}, R^2 = {f.get('r2', float('nan')):.4f}")
            click.echo(f"-> {Path(out) / 'sweep.json'}")
            sys.exit(3 if res["errors"] else 0)
        rpms = grid["rpm"]
        if refit:
            summaries = [read_summary(Path(out) / f"rpm{r:g}") for r in rpms]
            res = fit_sweep(list(rpms), summaries)
            res["comparison"] = write_comparison(Path(out), [Path(out) / f"rpm{r:g}" for r in rpms],
                                                 list(rpms), res)
            (Path(out) / "sweep.json").write_text(__import__("json").dumps(res, indent=2))
        else:
            res = run_sweep(list(rpms), Path(out), scene=scene, fidelity=fidelity, sets=sets,
                            jobs=jobs, duration=duration, backend=backend, scheduler=scheduler,
                            log=lambda m: click.echo(m, err=True), progress=not no_progress)
    except (RuntimeError, ValueError, FileNotFoundError) as e:
        click.echo(f"ricedem sweep: {e}", err=True)
        sys.exit(2)
    reached = res.get("steady_state_reached") or [None] * len(res["rpm"])
    for r, a, e, s, ok in zip(res["rpm"], res["abrasion_rate_g_s"], res["abrasion_rate_err_g_s"],
                              res["seed"]["abrasion_rate_g_s"], reached):
        click.echo(f"{r:7.0f} rpm  Ar = {a:.4g} +- {e if e is not None else float('nan'):.2g} g/s"
                   f"   (seed Eq. 7: {s:.4g} g/s)"
                   + ("   NO STEADY STATE: averaged the run's last half; raise --duration" if ok is False else ""))
    if "p1" in res:
        click.echo(f"Ar = p1 n + p2: p1 = {res['p1']:.4g} +- {res['p1_err']:.2g}, "
                   f"p2 = {res['p2']:.4g} +- {res['p2_err']:.2g}, R^2 = {res['r2']:.4f}")
    card = (res.get("comparison") or {}).get("scorecard") or []
    if card:
        click.echo("the seed's DEM findings (scorecard.csv):")
        for row in card:
            click.echo(f"  {row['verdict']:>14}  {row['claim']} ({row['seed']})")
    click.echo(f"-> {Path(out) / 'sweep.json'}")
