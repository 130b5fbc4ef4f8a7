"""What the seed leaves open, and how much it moves the abrasion rate (``ricedem sensitivity``).

Each variant changes one choice that Table 2 and Fig. 1b leave open (docs/mill.md, section 1)
and is run as a speed sweep of its own (:func:`ricedem.mill.sweep.run_sweep`) at two speeds,
each run from the shipped steady state and averaged after its own detected steady state. The
table compares every variant with the baseline (the scene as shipped) at both speeds and in
the Eq. (7) slope p1, with the block-average errors of both combined.

Every variant starts from the shipped state with ``simulation.initial_state_fit = "relocate"``:
grains that a changed wall cuts start again from the fill region (``ricedem.engine.fit``; the
count is in each run's summary.json). Variants that need more than ``--set`` overrides are
prepared here: the restricted outlet is
the scene with one more wall (``ricedem.mill.geometry`` part ``gate``), and the 120 g charge
starts from the shipped state with grains removed at random (seeded), so it keeps the
state's distribution of grains between chamber and hopper.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ricedem.scene import BUILTIN_DIR

STATE = "vertical-mill-steady-1400.npz"
GRAIN_MG = 22.468      # mass of the shipped 5-sphere grain, mg (ricedem.particles.templates)
EFFECTS = ["hertz_mindlin", "coulomb_friction", "rolling_friction", "gravity", "wear"]
GATE_WALL = """
[[walls]]
name = "gate"
part = "housing"              # a fixed plate: its contacts enter no Archard statistic
material = "steel"
type = "mesh"
builder = "ricedem.mill.geometry:build_part"
[walls.params]
kind = "gate"
gate_gap = {gap!r}
gate_radius = 0.024
rib_z0 = 0.050
rib_length = 0.080
"""


@dataclass(frozen=True)
class Variant:
    key: str                  # folder name under the output folder
    choice: str               # what the seed leaves open
    label: str                # this variant of it
    sets: tuple = ()          # scene overrides (``--set`` syntax)
    fidelity: str = "warm-fast"
    gate_gap: float | None = None      # add the restricted outlet (plate this far above the screen)
    keep_grains: int | None = None     # start from the shipped state with this many grains
    note: str = ""

    def describe(self) -> dict:
        return {"key": self.key, "choice": self.choice, "variant": self.label,
                "sets": list(self.sets), "fidelity": self.fidelity, "gate_gap": self.gate_gap,
                "keep_grains": self.keep_grains, "note": self.note}


VARIANTS = (
    Variant("baseline", "baseline", "the scene as shipped (docs/mill.md, section 1)"),
    Variant("inlet-10mm", "inlet", "screw open to the hopper over z < 10 mm (shipped: 20 mm)",
            ("walls.housing.params.housing_z0=0.010",)),
    Variant("inlet-30mm", "inlet", "screw open to the hopper over z < 30 mm",
            ("walls.housing.params.housing_z0=0.030",)),
    Variant("ribs-swapped", "ribs", "4.2 mm radial, 3.5 mm tangential (shipped: 3.5 radial, 4.2 tangential)",
            ("walls.ribs.params.rib_radial=0.0042", "walls.ribs.params.rib_thickness=0.0035")),
    Variant("rib-angle-axis", "ribs", "60 deg measured from the axis, i.e. 30 deg from the horizontal",
            ("walls.ribs.params.rib_angle_deg=30",)),
    Variant("outlet-gate", "outlet", "a fixed plate 3 mm above the screen top (a gate held open at 3 mm)",
            gate_gap=0.003,
            note="a weighted gate that opens with the flow is not modelled"),
    Variant("charge-120g", "charge", "5341 grains = 120 g, the experiment's sample (shipped: 6000 = 135 g)",
            ("factories.0.count=5341",), keep_grains=5341),
    Variant("grain-volume", "charge", "grain 6.6 x 2.323 mm: the clump's volume = the 6.6 x 2.2 mm "
            "ellipsoid's (shipped: 0.867 of it)", ("templates.0.short=0.002323",)),
    Variant("dt-half", "time step", "dt = 1.5e-5 s, 0.17 of the smallest sphere's Rayleigh time "
            "(the `warm` preset; shipped warm-fast: 3e-5 s, 0.34)", fidelity="warm"),
    Variant("sample-40", "sampling", "contacts sampled every 40 steps (shipped: 10)",
            ("observers.0.sample_every=40",)),
    Variant("damping-shared", "multi-sphere damping", "contacts of a body pair share its mass "
            "(effect shared_damping; shipped: each contact damps for the whole mass)",
            ("simulation.effects=" + json.dumps(EFFECTS + ["shared_damping"]),)),
)
BY_KEY = {v.key: v for v in VARIANTS}


def subsample_state(src: Path, dst: Path, keep: int, seed: int = 1) -> Path:
    """A state file with `keep` of the grains of `src`, chosen at random (seeded)."""
    from ricedem.engine.state_file import read_state, save_state
    d = read_state(src)
    n = len(d["n_spheres"])
    if not 0 < keep <= n:
        raise ValueError(f"{src}: holds {n} grains, cannot keep {keep}")
    idx = np.sort(np.random.default_rng(seed).choice(n, keep, replace=False))
    meta = dict(d["meta"], n_bodies=keep, source=f"{d['meta'].get('source', src)}; {keep} of {n} "
                f"grains kept at random (seed {seed})", geometry=None)
    return save_state(dst, bpos=d["bpos"][idx], bquat=d["bquat"][idx], bvel=d["bvel"][idx],
                      bomega=d["bomega"][idx], active=d["active"][idx], n_spheres=d["n_spheres"][idx],
                      angles={str(k): float(a) for k, a in zip(d["wall_names"], d["wall_angles"])},
                      meta=meta)


def prepare(v: Variant, folder: Path) -> tuple[str | None, list[str]]:
    """(scene, sets) for the variant's sweep; writes the files it needs into `folder`."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    # every variant (the baseline too, where it moves nothing) starts from the shipped state with
    # the grains its walls cut moved to the fill region (ricedem.engine.fit)
    scene, sets = None, ["simulation.initial_state_fit=relocate"] + list(v.sets)
    if v.gate_gap is not None:
        text = (BUILTIN_DIR / "vertical-mill.toml").read_text()
        head, sep, tail = text.partition("# ---------------------------------------------------------------- ParaView frames")
        p = folder / "vertical-mill-gate.toml"
        p.write_text(head + GATE_WALL.format(gap=float(v.gate_gap)) + "\n" + sep + tail)
        scene = str(p)
    if v.keep_grains is not None:
        st = subsample_state(BUILTIN_DIR / STATE, folder / f"state-{v.keep_grains}.npz", v.keep_grains)
        sets.append(f"simulation.initial_state={json.dumps(str(st.resolve()))}")
    return scene, sets


def run_variants(out: Path, keys=None, rpms=(700.0, 1400.0), duration=1.2, log=print,
                 progress=False) -> list[dict]:
    """Run the variants' sweeps one after another (finished runs are reused)."""
    from .sweep import run_sweep
    out = Path(out)
    done = []
    for v in [BY_KEY[k] for k in keys] if keys else VARIANTS:
        scene, sets = prepare(v, out / v.key)
        if log:
            log(f"{v.key}: {v.label}")
        res = run_sweep(list(rpms), out / v.key, scene=scene, fidelity=v.fidelity, sets=sets,
                        duration=duration, log=log, progress=progress)
        done.append(res)
    return done


# ---------------------------------------------------------------- the table
@dataclass
class Rates:
    """One variant's sweep: Ar and its error per speed, p1, pp/pr/ps and the cost."""
    rpm: list
    ar: list
    err: list
    by_type: list
    p1: float = math.nan
    p1_err: float = math.nan
    wall_s: float = math.nan
    steady: list = field(default_factory=list)


def read_rates(folder: Path) -> Rates | None:
    """The sweep in `folder` (sweep.json and its runs' summaries); None if it has not run."""
    sj = Path(folder) / "sweep.json"
    if not sj.is_file():
        return None
    d = json.loads(sj.read_text())
    if "abrasion_rate_g_s" not in d:
        return None
    wall = 0.0
    for r in d["rpm"]:
        s = Path(folder) / f"rpm{float(r):g}" / "summary.json"
        wall += json.loads(s.read_text()).get("wall_s", math.nan) if s.is_file() else math.nan
    return Rates(d["rpm"], d["abrasion_rate_g_s"], [e if e is not None else math.nan
                                                   for e in d["abrasion_rate_err_g_s"]],
                 d["by_type_g_s"], d.get("p1", math.nan), d.get("p1_err", math.nan), wall,
                 d.get("steady_state_reached") or [])


def _change(x, ex, b, eb):
    """Relative change of x against b and its one-sigma error (errors combined)."""
    if not (b and math.isfinite(b)):
        return math.nan, math.nan
    rel = x / b - 1.0
    return rel, math.hypot(ex / b, x * eb / b ** 2)


def table(rates: dict[str, Rates], rpms=(700.0, 1400.0)) -> list[dict]:
    """One row per variant that has run: Ar at each speed, p1, pp/pr/ps at the top speed, the
    change against the baseline with its error, and the cost of its runs."""
    base = rates.get("baseline")
    rows = []
    for v in VARIANTS:
        r = rates.get(v.key)
        if r is None:
            continue
        row = {"key": v.key, "choice": v.choice, "variant": v.label, "fidelity": v.fidelity}

        def against_base(x, ex, bx, bex):
            if v.key == "baseline":
                return 0.0, 0.0
            return _change(x, ex, bx, bex) if base is not None else (math.nan, math.nan)

        for rpm in rpms:
            tag = f"{rpm:g}"
            i = _index(r.rpm, rpm)
            ar, er = (r.ar[i], r.err[i]) if i is not None else (math.nan, math.nan)
            row[f"ar_{tag}_g_s"], row[f"ar_{tag}_err_g_s"] = ar, er
            j = _index(base.rpm, rpm) if base else None
            bx, bex = (base.ar[j], base.err[j]) if j is not None else (math.nan, math.nan)
            row[f"change_{tag}"], row[f"change_{tag}_err"] = against_base(ar, er, bx, bex)
        top = _index(r.rpm, max(rpms))
        for t in ("pp", "pr", "ps"):
            row[f"{t}_{max(rpms):g}_g_s"] = r.by_type[top][t] if top is not None else math.nan
        row["p1"], row["p1_err"] = r.p1, r.p1_err
        row["change_p1"], row["change_p1_err"] = against_base(r.p1, r.p1_err, base.p1 if base else math.nan,
                                                              base.p1_err if base else math.nan)
        row["cpu_s"] = r.wall_s            # the runs' wall time summed (one thread each in a sweep)
        row["steady_state_reached"] = all(x is not False for x in r.steady)
        rows.append(row)
    return rows


def _index(rpms, rpm):
    for i, r in enumerate(rpms):
        if abs(float(r) - float(rpm)) < 1e-9:
            return i
    return None


NUMERICS = ("dt-half", "sample-40")     # variants of the numerics, not of the mill


def span(rows: list[dict], rpm: float, with_err: bool = False):
    """Lowest and highest Ar at `rpm` over the baseline and the variants of the mill (the
    numerics, NUMERICS, excluded); with `with_err` also the one-sigma errors of those two."""
    vals = [(r[f"ar_{rpm:g}_g_s"], r[f"ar_{rpm:g}_err_g_s"]) for r in rows if r["key"] not in NUMERICS]
    vals = [v for v in vals if math.isfinite(v[0])]
    if not vals:
        return (math.nan, math.nan, math.nan, math.nan) if with_err else (math.nan, math.nan)
    lo, hi = min(vals), max(vals)
    return (lo[0], hi[0], lo[1], hi[1]) if with_err else (lo[0], hi[0])


def collect(out: Path, rpms=(700.0, 1400.0)) -> list[dict]:
    """Read every variant's sweep under `out` and write sensitivity.csv and sensitivity.json."""
    import pandas as pd
    out = Path(out)
    rates = {v.key: r for v in VARIANTS if (r := read_rates(out / v.key)) is not None}
    rows = table(rates, rpms)
    pd.DataFrame(rows).to_csv(out / "sensitivity.csv", index=False)
    lo, hi, elo, ehi = span(rows, max(rpms), with_err=True)
    from .sweep import SEED_EXPERIMENT_1400_G_S, SEED_P1, SEED_P2
    seed_top = SEED_P1 * max(rpms) + SEED_P2

    def inside(x):          # within the range, its ends widened by their one-sigma errors
        return bool(lo - (elo if math.isfinite(elo) else 0.0) <= x <= hi + (ehi if math.isfinite(ehi) else 0.0))

    summary = {"format_version": 1, "rpm": list(rpms), "rows": rows,
               "variants": [v.describe() for v in VARIANTS if v.key in rates],
               "range_top_rpm_g_s": [lo, hi], "range_top_rpm_err_g_s": [elo, ehi],
               "seed_eq7_top_rpm_g_s": seed_top,
               "seed_experiment_1400_g_s": SEED_EXPERIMENT_1400_G_S,
               "seed_eq7_inside_range": inside(seed_top),
               "seed_experiment_inside_range": inside(SEED_EXPERIMENT_1400_G_S)}
    (out / "sensitivity.json").write_text(json.dumps(summary, indent=2, default=float))
    return rows


def markdown(rows: list[dict], rpms=(700.0, 1400.0)) -> str:
    """The table as Markdown: choice, variant, Ar at each speed with its change against the
    baseline (one sigma), p1 and its change, pp/pr/ps at the top speed, the runs' CPU time."""
    lo, hi = f"{min(rpms):g}", f"{max(rpms):g}"

    def ch(r, tag):
        c, e = r[f"change_{tag}"], r[f"change_{tag}_err"]
        if r["key"] == "baseline":
            return "reference"
        return "-" if not math.isfinite(c) else f"{100 * c:+.1f} +- {100 * e:.1f} %"

    out = [f"| choice | variant | Ar {lo} rpm (g/s) | change | Ar {hi} rpm (g/s) | change | p1 (g/s per rpm) | "
           f"change | pp / pr / ps at {hi} rpm (g/s) | cost: the two runs' wall time, summed |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['choice']} | {r['variant']} | {r[f'ar_{lo}_g_s']:.4f} +- {r[f'ar_{lo}_err_g_s']:.4f} | "
                   f"{ch(r, lo)} | {r[f'ar_{hi}_g_s']:.4f} +- {r[f'ar_{hi}_err_g_s']:.4f} | {ch(r, hi)} | "
                   f"{r['p1']:.3e} +- {r['p1_err']:.1e} | {ch(r, 'p1')} | "
                   f"{r[f'pp_{hi}_g_s']:.4f} / {r[f'pr_{hi}_g_s']:.4f} / {r[f'ps_{hi}_g_s']:.4f} | "
                   f"{r['cpu_s'] / 60:.0f} min |")
    return "\n".join(out)
