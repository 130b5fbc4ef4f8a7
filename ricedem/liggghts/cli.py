"""click commands: ``ricedem export liggghts`` and ``ricedem analyze liggghts``.

:func:`register` attaches them to the ``ricedem`` group (called from the end of ricedem/cli.py);
when another module already made an ``export`` / ``analyze`` group the commands join it.
Exit codes as ``ricedem simulate``: 0 ok, 2 bad scene / folder / usage (one line, no traceback).
"""
from __future__ import annotations

import sys
import warnings

import click


def _fail(msg, code=2):
    click.echo(f"ricedem: error: {msg}", err=True)
    sys.exit(code)


@click.command("liggghts")
@click.argument("scene")
@click.option("--out", "out", required=True, help="folder for in.ricemill, particles.data, meshes/")
@click.option("--set", "sets", multiple=True, metavar="KEY.PATH=VALUE",
              help="override a scene value, e.g. --set simulation.duration=0.5 (repeatable)")
@click.option("--fidelity", default=None, help="apply the scene's [fidelity.NAME] preset")
@click.option("--rpm", type=float, default=None, help="speed of the driven rotating walls (rpm)")
@click.option("--duration", type=float, default=None, help="simulated time (s); default from the scene")
@click.option("--rolling", type=click.Choice(["cdt", "epsd2"]), default="cdt", show_default=True,
              help="LIGGGHTS rolling-friction model (cdt matches ricedem; see docs/liggghts.md)")
def export_liggghts(scene, out, sets, fidelity, rpm, duration, rolling):
    """Write a LIGGGHTS-PUBLIC deck (in.ricemill) and STL meshes for SCENE into --out."""
    from ricedem.scene import SceneError, load_scene

    from .export import ExportError, export_scene
    overrides = {}
    for s in sets:
        if "=" not in s:
            _fail(f"--set {s!r}: expected KEY.PATH=VALUE")
        k, v = s.split("=", 1)
        overrides[k.strip()] = v.strip()
    if duration is not None:
        overrides["simulation.duration"] = repr(float(duration))
    try:
        sc = load_scene(scene, overrides=overrides, fidelity=fidelity)
        meta = export_scene(sc, out, rolling=rolling, rpm=rpm)
    except (SceneError, ExportError) as exc:
        _fail(str(exc))
    except OSError as exc:
        _fail(f"{exc.filename or out}: {exc.strerror}")
    for n in meta["notes"]:
        click.echo(f"ricedem: note: {n}", err=True)
    click.echo(f"ricedem: wrote {out}/in.ricemill ({meta['n_particles']} grains, {meta['steps']} steps of "
               f"{meta['dt']:g} s, {len(meta['mesh_order'])} meshes); run it with: cd {out} && "
               f"mpirun -np N liggghts -in in.ricemill -log log.liggghts; then: ricedem analyze liggghts {out}",
               err=True)


@click.command("liggghts")
@click.argument("run_dir", metavar="DIR")
@click.option("--out", "out", default=None, help="folder for the result files (default: DIR)")
@click.option("--contact-point", type=click.Choice(["ricedem", "surface"]), default="ricedem",
              show_default=True, help="where a wall contact is placed for the region binning")
def analyze_liggghts(run_dir, out, contact_point):
    """Read the dumps of a LIGGGHTS run of an exported deck into regions.csv, porosity.csv,
    velocity_pdf.csv, timeseries.csv and summary.json (as `ricedem simulate` writes them)."""
    from .analyze import AnalyzeError, analyze_dir
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summ = analyze_dir(run_dir, out, contact_point=contact_point)
    except AnalyzeError as exc:
        _fail(str(exc))
    except OSError as exc:
        _fail(f"{exc.filename or run_dir}: {exc.strerror}")
    for w in caught:
        click.echo(f"ricedem: warning: {w.message}", err=True)
    a = summ["abrasion_rate_g_s"]
    click.echo(f"ricedem: {summ['n_frames']} dumped steps, abrasion {a['total']:.4g} g/s "
               f"(pp {a['pp']:.3g}, pr {a['pr']:.3g}, ps {a['ps']:.3g}); results in {out or run_dir}", err=True)


def _group(main, name, help_text):
    grp = main.commands.get(name)
    if grp is None:
        grp = click.Group(name, help=help_text)
        main.add_command(grp)
    if not isinstance(grp, click.Group):      # someone made `ricedem NAME` a plain command: leave it
        warnings.warn(f"ricedem {name} is a command, not a group; 'ricedem {name} liggghts' is not available")
        return None
    return grp


def register(main) -> None:
    """Attach `export liggghts` and `analyze liggghts` to the ricedem click group (never raises
    for a name clash: the rest of ricedem must keep working)."""
    for name, help_text, cmd in (("export", "Write a scene for another DEM engine.", export_liggghts),
                                 ("analyze", "Read another engine's run into ricedem's result files.",
                                  analyze_liggghts)):
        grp = _group(main, name, help_text)
        if grp is not None:
            grp.add_command(cmd)
