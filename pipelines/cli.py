"""``ricemill`` command line: thin wrappers around :mod:`pipelines.validate`."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import InputError


def _version() -> str:
    from .dem import ricemill_version
    return ricemill_version()


class OneLineErrors(click.Group):
    """Usage errors as one line ("ricemill validate: <what> (see --help)") with exit status 2."""

    def main(self, args=None, prog_name=None, **extra):
        extra.pop("standalone_mode", None)
        try:
            return super().main(args=args, prog_name=prog_name or "ricemill", standalone_mode=False, **extra)
        except click.UsageError as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":   # bare `ricemill`: show the help
                click.echo(exc.format_message(), err=True)
                sys.exit(2)
            where = exc.ctx.command_path if exc.ctx is not None else "ricemill"
            click.echo(f"{where}: {exc.format_message()} (see {where} --help)", err=True)
            sys.exit(2)
        except click.Abort:
            click.echo("Aborted.", err=True)
            sys.exit(1)
        except click.ClickException as exc:
            click.echo(f"ricemill: {exc.format_message()}", err=True)
            sys.exit(exc.exit_code)


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), prog_name="ricemill")
def main():
    """ricemill: join photo size distributions and the DEM mill into one validation report."""


@main.command("validate")
@click.option("--before", type=click.Path(path_type=Path), default=Path("sample_images/before"),
              show_default=True, help="Photos taken before milling, or a `ricepsd measure` output folder.")
@click.option("--after", type=click.Path(path_type=Path), default=Path("sample_images/after"),
              show_default=True, help="Photos taken after milling, or a `ricepsd measure` output folder.")
@click.option("--dem", type=click.Path(path_type=Path), multiple=True,
              help="Finished ricedem run folder(s), one per speed, or a sweep folder. Repeat the option or "
                   "list several folders after it. Default: run the built-in mill (cached).")
@click.option("--no-dem", is_flag=True, help="Judge from the photos only; do not run the DEM.")
@click.option("--out", type=click.Path(path_type=Path), default=Path("report"), show_default=True)
@click.option("--sample-mass", type=float, default=120.0, show_default=True, help="Brown rice milled, g.")
@click.option("--milling-time", type=float, default=60.0, show_default=True, help="Milling time, s.")
@click.option("--mass-after", type=float, default=None, help="Mass after milling, g.")
@click.option("--milling-degree", type=float, default=None,
              help="Milling degree, percent of the mass removed (8 if neither this nor --mass-after).")
@click.option("--mass-sd", type=float, default=0.5, show_default=True,
              help="Standard uncertainty of the removed mass, g.")
@click.option("--rpm", type=float, default=1400.0, show_default=True, help="Shaft speed of the experiment.")
@click.option("--mm-per-px", type=float, default=None, help="Scale for all photos (skips the reference square).")
@click.option("--ref-mm", type=float, default=15.0, show_default=True, help="Side of the reference square, mm.")
@click.option("--metric", type=click.Choice(["major", "feret"]), default="major", show_default=True)
@click.option("--bin-mm", type=float, default=0.25, show_default=True, help="PSD bin width, mm.")
@click.option("--jobs", type=int, default=1, show_default=True, help="Processes for photo measurement.")
@click.option("--wear-geometry", type=click.Choice(["dem", "uniform", "tips"]), default=None,
              help="How the DEM's worn volume changes a kernel (docs/verdict.md); default: dem when the DEM run "
                   "gives its wear profile, else uniform. The report shows all three.")
@click.option("--bootstrap", "n_boot", type=int, default=1000, show_default=True, help="Bootstrap resamples.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the bootstrap.")
@click.option("--cache-dir", type=click.Path(path_type=Path), default=None,
              help="Cache of the default DEM run (default $RICEMILL_CACHE or ~/.cache/ricemill).")
@click.option("--fidelity", default="warm-fast", show_default=True,
              help="Preset of the default DEM run (`ricedem simulate --fidelity`), run at --rpm; '' for the "
                   "scene's own default. 'smoke' is a wiring check: its DEM findings are not assessed.")
@click.option("--dem-timeout", type=float, default=1800.0, show_default=True,
              help="Give up on the default DEM run after this many seconds.")
@click.argument("extra_dem", nargs=-1, type=click.Path(path_type=Path), metavar="")
def validate_cmd(extra_dem, **kw):
    """Judge whether abrasion dominates the milling; write report.html, verdict.json and figures."""
    from .validate import Options, run
    kw["dem"] = list(kw["dem"]) + list(extra_dem)
    if extra_dem and not kw["dem"][:-len(extra_dem)]:
        click.echo(f"ricemill validate: unexpected argument {extra_dem[0]}; "
                   "folders go after --before, --after or --dem", err=True)
        sys.exit(2)
    try:
        res = run(Options(**kw))
    except InputError as exc:
        click.echo(f"ricemill validate: {exc}", err=True)
        sys.exit(2)
    v = res["verdict"]
    click.echo(f"{v['dominant_mechanism']}: {res['paths']['report']}")
