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
    if not speeds:
        raise click.UsageError("give at least one speed: --rpm 700 1050 1400")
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
@click.option("--refit", is_flag=True, help="Do not simulate: refit the runs already in OUT.")
def sweep(args, rpms, out, fidelity, sets, duration, jobs, refit):
    """One simulation per speed and the seed's Eq. (7) fit: OUT/sweep.json.

    ARGS: an optional scene (file or built-in name; default vertical-mill).
    """
    from pathlib import Path

    scene, rpms = _split_args(args, rpms)
    from .sweep import fit_sweep, read_summary, run_sweep

    try:
        if refit:
            summaries = [read_summary(Path(out) / f"rpm{r:g}") for r in rpms]
            res = fit_sweep(list(rpms), summaries)
            (Path(out) / "sweep.json").write_text(__import__("json").dumps(res, indent=2))
        else:
            res = run_sweep(list(rpms), Path(out), scene=scene, fidelity=fidelity, sets=sets,
                            jobs=jobs, duration=duration, log=lambda m: click.echo(m, err=True))
    except (RuntimeError, ValueError, FileNotFoundError) as e:
        click.echo(f"ricedem sweep: {e}", err=True)
        sys.exit(2)
    for r, a, e, s in zip(res["rpm"], res["abrasion_rate_g_s"], res["abrasion_rate_err_g_s"],
                          res["seed"]["abrasion_rate_g_s"]):
        click.echo(f"{r:7.0f} rpm  Ar = {a:.4g} +- {e if e is not None else float('nan'):.2g} g/s"
                   f"   (seed Eq. 7: {s:.4g} g/s)")
    if "p1" in res:
        click.echo(f"Ar = p1 n + p2: p1 = {res['p1']:.4g} +- {res['p1_err']:.2g}, "
                   f"p2 = {res['p2']:.4g} +- {res['p2_err']:.2g}, R^2 = {res['r2']:.4f}")
    click.echo(f"-> {Path(out) / 'sweep.json'}")
