"""`ricepsd` command line: a thin wrapper around :func:`ricepsd.measure_images`."""
from __future__ import annotations

import sys

import click


def _positive(ctx, param, value):
    if value is not None and not value > 0:
        raise click.BadParameter(f"must be a positive number, got {value}")
    return value


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ricemill")
def main():
    """ricepsd: rice kernel sizes from photos and their size distribution."""


@main.command("measure")
@click.argument("paths", nargs=-1, required=True, type=click.Path())
@click.option("--out", "out_dir", default="ricepsd-out", show_default=True, help="Output folder.")
@click.option("--ref-mm", default=15.0, show_default=True, callback=_positive, type=float,
              help="Size of the reference: square side, strip length or disc diameter (mm).")
@click.option("--ref-shape", type=click.Choice(["square", "strip", "disc"]), default="square", show_default=True)
@click.option("--ref-pick", type=click.Choice(["largest", "smallest", "left", "right", "top", "bottom"]), default=None,
              help="With several references of the shape in a photo: use this one (by size or position) "
                   "instead of their mean; without it, references that disagree make the photo an error.")
@click.option("--mm-per-px", type=float, default=None, callback=_positive, help="Known scale; skips the reference.")
@click.option("--dpi", type=float, default=None, callback=_positive, help="Scanner resolution; skips the reference.")
@click.option("--metric", type=click.Choice(["major", "feret"]), default="major", show_default=True)
@click.option("--bin-mm", default=0.25, show_default=True, type=float, callback=_positive)
@click.option("--jobs", "-j", default=1, show_default=True, type=click.IntRange(1, None))
@click.option("--no-overlays", is_flag=True, help="Do not draw overlay pictures.")
@click.option("--imagej-rois", is_flag=True,
              help="Also write each photo's kernel outlines as an ImageJ ROI set, rois/<overlay name>.zip "
                   "(Fiji: ROI Manager > More > Open), one ROI per kernel named by its kernel_id.")
@click.option("--min-area-mm2", default=1.0, show_default=True, type=float,
              help="Bright objects smaller than this are debris.")
@click.option("--no-split", is_flag=True, help="Do not split touching kernels.")
@click.option("--pixel", is_flag=True, help="Pixel (ImageJ-like) measurement instead of sub-pixel outlines.")
@click.option("--downscale", default=1.0, show_default=True, type=click.FloatRange(1.0, None),
              help="Reduce the photo by this factor first (faster, less accurate).")
@click.option("--backend", type=click.Choice(["auto", "serial", "process", "dask"]), default="auto",
              show_default=True, help="How photos are spread over --jobs workers (dask: pip install 'ricemill[dask]').")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786.")
@click.option("--fresh", is_flag=True, help="Measure every photo again, ignoring results stored in DIR/parts.")
@click.option("--quiet", "-q", is_flag=True)
def measure_cmd(paths, out_dir, ref_mm, ref_shape, ref_pick, mm_per_px, dpi, metric, bin_mm, jobs, no_overlays,
                imagej_rois, min_area_mm2, no_split, pixel, downscale, backend, scheduler, fresh, quiet):
    """Measure the kernels in photos or folders of photos (PATHS).

    Writes kernels.csv, images.csv, psd.csv, summary.json, psd.png and
    overlays/ (with --imagej-rois also rois/) into --out.  Each photo's
    result is kept in --out/parts as soon as it is measured; re-running the
    same command measures only the photos still missing.  Exit status: 0 all
    photos measured, 3 some failed (a photo without kernels, or whose
    references disagree, fails), 2 bad usage or no kernel in any photo.
    """
    from .api import measure_images

    if mm_per_px is not None and dpi is not None:
        raise click.UsageError("give either --mm-per-px or --dpi, not both")
    err = (lambda m: None) if quiet else (lambda m: click.echo(f"ricepsd: {m}", err=True))
    try:
        res = measure_images(list(paths), out_dir=out_dir, ref_mm=ref_mm, ref_shape=ref_shape, ref_pick=ref_pick,
                             mm_per_px=mm_per_px, dpi=dpi, metric=metric, bin_mm=bin_mm, jobs=jobs,
                             overlays=not no_overlays, progress=not quiet, subpixel=not pixel,
                             split=not no_split, downscale=downscale, min_area_mm2=min_area_mm2, log=err,
                             backend=backend, scheduler=scheduler, resume=not fresh, imagej_rois=imagej_rois)
    except ValueError as exc:
        raise click.UsageError(str(exc))
    if len(res.images) == 0:
        click.echo("ricepsd: no photos found in the given paths (png, jpg, jpeg, tif, tiff, bmp)", err=True)
        sys.exit(2)
    if res.exit_code == 2:
        click.echo(f"ricepsd: {nothing_measurable(res.images)}", err=True)
    s = res.summary
    if not quiet:
        d = lambda k: "n/a" if s[k] is None else f"{s[k]:.3f}"  # noqa: E731
        click.echo(f"{s['images_ok']} photo(s) measured, {s['images_failed']} failed; {s['n_kernels']} kernels "
                   f"({s['n_split']} split from clusters, {s['n_edge']} on the border and {s['n_debris']} debris excluded)")
        click.echo(f"D10 {d('D10')}  D30 {d('D30')}  D60 {d('D60')} mm   CU {d('CU')}  CC {d('CC')}   -> {out_dir}/")
    sys.exit(res.exit_code)


def nothing_measurable(images) -> str:
    """The one line for a run in which no photo gave a kernel: the photos and the likely fix."""
    from pathlib import Path

    names = [Path(str(i)).name for i in images["image"]]
    shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
    errors = images["error"].fillna("").astype(str)
    if errors.str.startswith("no kernels found").all():
        fix = ("spread the kernels apart on a darker background, inside the frame, and check the scale "
               "(--ref-mm, --mm-per-px, --dpi) and --min-area-mm2")
    elif errors.str.startswith("no reference").all():
        fix = "put the reference in the photos or give --mm-per-px / --dpi"
    else:
        fix = "see the error column of images.csv for each photo's reason"
    return f"nothing measurable: no kernel found in {shown}; {fix}"


if __name__ == "__main__":  # pragma: no cover
    main()
