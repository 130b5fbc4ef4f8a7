"""``ricedem sensitivity``: thin click wrapper around :mod:`ricedem.mill.sensitivity`."""
from __future__ import annotations

import sys

import click


@click.command("sensitivity")
@click.option("--out", default="ricedem-sensitivity", show_default=True, help="Output folder.")
@click.option("--variant", "keys", multiple=True,
              help="Run only these variants (repeatable; default all, see --list).")
@click.option("--rpm", "rpms", type=float, multiple=True, help="Speeds (default 700 and 1400).")
@click.option("--duration", type=float, default=1.2, show_default=True, help="Simulated time per run, s.")
@click.option("--list", "show", is_flag=True, help="List the variants and exit.")
@click.option("--table-only", is_flag=True, help="Do not simulate: tabulate the sweeps already in OUT.")
@click.option("--markdown", is_flag=True, help="Print the table as Markdown (as in docs/mill.md).")
@click.option("--no-progress", is_flag=True, help="No progress display.")
def sensitivity(out, keys, rpms, duration, show, table_only, markdown, no_progress):
    """How much each choice the seed leaves open moves the abrasion rate.

    One two-speed sweep per variant (OUT/<variant>/, finished runs are reused), then
    OUT/sensitivity.csv, OUT/sensitivity.json and OUT/tornado.png. Variants: docs/mill.md.
    """
    import math
    from pathlib import Path

    from . import sensitivity as S

    if show:
        for v in S.VARIANTS:
            click.echo(f"{v.key:16s} {v.choice}: {v.label}")
        return
    bad = [k for k in keys if k not in S.BY_KEY]
    if bad:
        raise click.UsageError(f"unknown variant(s) {', '.join(bad)}; known: {', '.join(S.BY_KEY)}")
    rpms = tuple(sorted(rpms)) if rpms else (700.0, 1400.0)
    out = Path(out)
    if not table_only:
        try:
            S.run_variants(out, keys or None, rpms, duration, log=lambda m: click.echo(m, err=True),
                           progress=not no_progress)
        except (RuntimeError, ValueError, FileNotFoundError) as e:
            click.echo(f"ricedem sensitivity: {e}", err=True)
            sys.exit(2)
    rows = S.collect(out, rpms)
    if not rows:
        click.echo(f"ricedem sensitivity: {out}: no finished variant sweeps", err=True)
        sys.exit(2)
    from .plots import tornado_png
    from .sweep import SEED_EXPERIMENT_1400_G_S, SEED_P1, SEED_P2
    top = max(rpms)
    tornado_png(rows, out / "tornado.png", rpms, SEED_P1 * top + SEED_P2,
                SEED_EXPERIMENT_1400_G_S if top == 1400 else None)
    if markdown:
        click.echo(S.markdown(rows, rpms))
        return
    lo, hi = rpms[0], rpms[-1]
    click.echo(f"{'variant':16s} {'Ar ' + format(lo, 'g'):>10s} {'change':>14s} {'Ar ' + format(hi, 'g'):>10s} "
               f"{'change':>14s} {'p1':>10s}")
    for r in rows:
        def ch(tag):
            c, e = r[f"change_{tag}"], r[f"change_{tag}_err"]
            return "" if not math.isfinite(c) else f"{100 * c:+.1f} +- {100 * e:.1f} %"
        click.echo(f"{r['key']:16s} {r[f'ar_{lo:g}_g_s']:10.4f} {ch(f'{lo:g}'):>14s} "
                   f"{r[f'ar_{hi:g}_g_s']:10.4f} {ch(f'{hi:g}'):>14s} {r['p1']:10.3e}")
    click.echo(f"-> {out / 'sensitivity.csv'}, {out / 'tornado.png'}")
