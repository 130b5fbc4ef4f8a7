"""The ricedem-vs-LIGGGHTS cross-check scene and its runner (docs/liggghts.md).

A small mill chamber built from the mill's own parts (``ricedem.mill.geometry``): the shaft and
the two ribs turning at `rpm`, the octagonal screen, a floor at the start of the ribs and a lid,
with `n` spheres (the seed's rice material, radius 1.1 mm) placed at random without overlap in the
chamber (same start positions in both engines: an explicit particles CSV).  Eight regions of
2.5 mm from the floor up; the mill observer's statistics in both engines.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import time
from pathlib import Path

import numpy as np

SCENE_TEMPLATE = """# cross-check scene written by ricedem.liggghts.crosscheck (docs/liggghts.md)
[simulation]
dt = {dt}
duration = {duration}
gravity = [0.0, 0.0, -9.81]
effects = ["hertz_mindlin", "coulomb_friction", "{rolling}", "gravity", "wear"]
domain = {{ min = [-0.022, -0.022, 0.045], max = [0.022, 0.022, 0.080] }}
seed = 1

[[materials]]
name = "rice"
density = 1550.0
shear_modulus = 1.0e6
poisson = 0.25

[[materials]]
name = "steel"
density = 7800.0
shear_modulus = 7.0e8
poisson = 0.3

[[interactions]]
pair = ["rice", "rice"]
restitution = 0.68
static_friction = 0.15
rolling_friction = 0.01

[[interactions]]
pair = ["rice", "steel"]
restitution = 0.68
static_friction = 0.1
rolling_friction = 0.01

[particles]
file = "start.csv"

[[walls]]
name = "shaft"
part = "shaft"
material = "steel"
type = "mesh"
builder = "ricedem.mill.geometry:build_part"
motion = {{ type = "rotate", axis = [0.0, 0.0, 1.0], point = [0.0, 0.0, 0.0], rpm = {rpm}, start = 0.0, driven = true }}
params = {{ kind = "shaft", rib_length = 0.024, shaft_height = 0.076 }}

[[walls]]
name = "ribs"
part = "ribs"
material = "steel"
type = "mesh"
builder = "ricedem.mill.geometry:build_part"
motion = {{ type = "rotate", axis = [0.0, 0.0, 1.0], point = [0.0, 0.0, 0.0], rpm = {rpm}, start = 0.0, driven = true }}
params = {{ kind = "ribs", rib_length = 0.024, shaft_height = 0.076 }}

[[walls]]
name = "screen"
part = "screen"
material = "steel"
type = "mesh"
builder = "ricedem.mill.geometry:build_part"
params = {{ kind = "screen", rib_length = 0.024, shaft_height = 0.076 }}

[[walls]]
name = "floor"
part = "floor"
material = "steel"
type = "plane"
point = [0.0, 0.0, 0.05]
normal = [0.0, 0.0, 1.0]

[[walls]]
name = "lid"
part = "lid"
material = "steel"
type = "plane"
point = [0.0, 0.0, 0.074]
normal = [0.0, 0.0, -1.0]

[[observers]]
factory = "ricedem.mill.observe:make_observer"
sample_every = {sample_every}
[observers.params]
region_height = 0.0025
n_regions = 8
steady_window = {steady_window}
timeseries_every = {ts_every}
n_blocks = 10
"""


def chamber_positions(n: int, radius: float = 1.1e-3, z0: float = 0.05, z1: float = 0.072,
                      seed: int = 3, gap: float = 1e-4) -> np.ndarray:
    """`n` non-overlapping sphere centres in the chamber between shaft+ribs (at rest) and the
    octagonal screen, from z0 to z1 (random sequential addition)."""
    from ricedem.mill.dimensions import MillDimensions
    from ricedem.mill.geometry import rib_phi
    d = MillDimensions(rib_length=0.024, shaft_height=0.076)
    rng = np.random.default_rng(seed)
    r_in = d.shaft_radius + radius + gap
    r_out = d.screen_apothem - radius - gap
    out = np.zeros((0, 3))
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 400:
            raise RuntimeError(f"chamber_positions: could place only {len(out)} of {n} spheres")
        m = 4000
        r = np.sqrt(rng.uniform(r_in ** 2, r_out ** 2, m))
        th = rng.uniform(0, 2 * np.pi, m)
        z = rng.uniform(z0 + radius + gap, z1 - radius - gap, m)
        ok = np.ones(m, bool)
        # keep clear of the ribs (angular half-width w/2 at radius r, plus the sphere)
        for k in range(d.n_ribs):
            phi = rib_phi(d, z, 2 * np.pi * k / d.n_ribs)
            w = np.where(z < d.rib_z0 + d.rib_straight, d.rib_thickness,
                         d.rib_thickness / math.sin(math.radians(d.rib_angle_deg)))
            dth = np.angle(np.exp(1j * (th - phi)))
            near = r < d.rib_outer_radius + radius + gap
            ok &= ~(near & (np.abs(dth) * r < w / 2 + radius + gap))
        # inside the octagon
        ang = d.screen_rotation + 2 * np.pi * np.arange(d.screen_sides) / d.screen_sides
        proj = np.outer(r * np.cos(th), np.cos(ang)) + np.outer(r * np.sin(th), np.sin(ang))
        ok &= np.all(proj <= d.screen_apothem - radius - gap, axis=1)
        cand = np.column_stack([r * np.cos(th), r * np.sin(th), z])[ok]
        for p in cand:
            if len(out) and np.min(np.sum((out - p) ** 2, axis=1)) < (2 * radius + gap) ** 2:
                continue
            out = np.vstack([out, p])
            if len(out) == n:
                break
    return out


def write_scene(work, n=400, steps=4000, dt=1.5e-5, rpm=1400.0, sample_every=20,
                rolling="rolling_friction", radius=1.1e-3) -> Path:
    """Write crosscheck.toml + start.csv into `work`; returns the scene path."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    pos = chamber_positions(n, radius)
    with open(work / "start.csv", "w") as fh:
        fh.write("id,material,radius,x,y,z,vx,vy,vz\n")
        for k, p in enumerate(pos):
            fh.write(f"{k},rice,{float(radius)!r},{float(p[0])!r},{float(p[1])!r},{float(p[2])!r},0.0,0.0,0.0\n")
    dur = steps * dt
    text = SCENE_TEMPLATE.format(dt=repr(dt), duration=repr(dur), rolling=rolling, rpm=repr(float(rpm)),
                                 sample_every=int(sample_every), steady_window=repr(dur / 8),
                                 ts_every=repr(dt * sample_every))
    path = work / "crosscheck.toml"
    path.write_text(text)
    return path


def run_ricedem(scene_path, out, threads=None) -> dict:
    from ricedem.run import simulate_scene
    from ricedem.scene import load_scene
    sc = load_scene(scene_path)
    t0 = time.perf_counter()
    summ = simulate_scene(sc, out, progress=False, threads=threads)
    summ["_elapsed_s"] = time.perf_counter() - t0
    return summ


def _binary(binary=None) -> str:
    """The LIGGGHTS executable: `binary`, else the one on PATH; FileNotFoundError when none."""
    from .export import find_liggghts
    binary = binary or find_liggghts()
    if binary is None:
        raise FileNotFoundError("LIGGGHTS not found on PATH: apt-get install -y liggghts")
    return binary


def run_liggghts(scene_path, out, nproc=1, binary=None, timeout=1800) -> dict:
    """Export the scene into `out`, run LIGGGHTS there, analyse; returns the summary."""
    from ricedem.scene import load_scene

    from .analyze import analyze_dir
    from .export import export_scene
    binary = _binary(binary)          # before the export: no deck written for nothing
    out = Path(out)
    export_scene(load_scene(scene_path), out)
    t0 = time.perf_counter()
    run_deck(out, nproc, binary, timeout)
    summ = analyze_dir(out)
    summ["_elapsed_s"] = time.perf_counter() - t0
    return summ


def run_deck(work, nproc=1, binary=None, timeout=None) -> float:
    """Run the exported deck in `work` (in.ricemill) with LIGGGHTS, under mpirun for nproc > 1;
    its output goes to work/out.liggghts. Returns the wall time (s); a failed run raises
    RuntimeError with the output's last lines."""
    binary = _binary(binary)
    work = Path(work)
    cmd = [binary, "-in", "in.ricemill", "-log", "log.liggghts", "-echo", "none"]
    if nproc > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(nproc)] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1")
    t0 = time.perf_counter()
    with open(work / "out.liggghts", "w") as fh:
        r = subprocess.run(cmd, cwd=work, stdout=fh, stderr=subprocess.STDOUT, env=env, timeout=timeout)
    if r.returncode != 0:
        tail = (work / "out.liggghts").read_text(errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"LIGGGHTS failed (exit {r.returncode}) in {work}: " + " | ".join(tail))
    return time.perf_counter() - t0


def compare(dir_a, dir_b) -> dict:
    """Side-by-side contact statistics of two result folders (ricedem, liggghts)."""
    import pandas as pd
    out = {}
    sa = json.loads((Path(dir_a) / "summary.json").read_text())
    sb = json.loads((Path(dir_b) / "summary.json").read_text())
    for k in ("total", "pp", "pr", "ps"):
        a, b = sa["abrasion_rate_g_s"][k], sb["abrasion_rate_g_s"][k]
        out[f"abrasion_{k}_g_s"] = (a, b)
    ra = pd.read_csv(Path(dir_a) / "regions.csv")
    rb = pd.read_csv(Path(dir_b) / "regions.csv")
    for ct in ("pp", "pr", "ps"):
        xa, xb = ra[ra.contact_type == ct], rb[rb.contact_type == ct]
        out[f"contacts_{ct}"] = (float(xa.contact_number.sum()), float(xb.contact_number.sum()))
        wa = (xa.contact_number * xa.mean_normal_force_N).sum() / max(xa.contact_number.sum(), 1e-300)
        wb = (xb.contact_number * xb.mean_normal_force_N).sum() / max(xb.contact_number.sum(), 1e-300)
        out[f"mean_fn_{ct}_N"] = (float(wa), float(wb))
        da = (xa.contact_number * xa.mean_sliding_distance_m).sum() / max(xa.contact_number.sum(), 1e-300)
        db = (xb.contact_number * xb.mean_sliding_distance_m).sum() / max(xb.contact_number.sum(), 1e-300)
        out[f"mean_slide_{ct}_m"] = (float(da), float(db))
    pa = pd.read_csv(Path(dir_a) / "porosity.csv")
    pb = pd.read_csv(Path(dir_b) / "porosity.csv")
    out["porosity_mean"] = (float(pa.porosity.mean()), float(pb.porosity.mean()))
    out["mean_speed_steady_m_s"] = (sa.get("mean_speed_steady_m_s"), sb.get("mean_speed_steady_m_s"))
    out["vn_mean_m_s"] = (sa.get("vn_mean_m_s"), sb.get("vn_mean_m_s"))
    return out


def _z(a, ea, b, eb):
    """(b - a) in units of the combined one-sigma error (nan when neither has an error)."""
    s = math.hypot(ea or 0.0, eb or 0.0)
    return (b - a) / s if s > 0 else float("nan")


def compare_with_errors(dir_a, dir_b) -> dict:
    """Two mill result folders side by side with their block-average errors.

    Returns {"totals": [rows], "regions": [rows]}; a row holds the quantity, both values, both
    one-sigma errors, the relative difference (b - a)/a and z = (b - a)/sqrt(ea^2 + eb^2).
    Totals: abrasion (total, pp, pr, ps), shaft torque and power, porosity (mean of the regions),
    mean residence and mass flow (no errors), steady-state speed. Regions: contact number, mean
    normal force, sliding distance per step and abrasion per region and contact type.
    """
    import pandas as pd
    a_dir, b_dir = Path(dir_a), Path(dir_b)
    sa = json.loads((a_dir / "summary.json").read_text())
    sb = json.loads((b_dir / "summary.json").read_text())

    def row(name, a, ea, b, eb, unit=""):
        rel = (b - a) / a if a else float("nan")
        return {"quantity": name, "unit": unit, "a": a, "a_err": ea, "b": b, "b_err": eb,
                "rel_diff": rel, "z": _z(a, ea, b, eb)}

    def get(s, *keys):
        for k in keys:
            s = (s or {}).get(k) if isinstance(s, dict) else None
        return s

    totals = []
    for k in ("total", "pp", "pr", "ps"):
        totals.append(row(f"abrasion {k}", sa["abrasion_rate_g_s"][k], sa["abrasion_rate_err_g_s"][k],
                          sb["abrasion_rate_g_s"][k], sb["abrasion_rate_err_g_s"][k], "g/s"))
    if "shaft_torque_N_m" in sa and "shaft_torque_N_m" in sb:
        totals.append(row("shaft torque", sa["shaft_torque_N_m"]["total"], sa["shaft_torque_err_N_m"]["total"],
                          sb["shaft_torque_N_m"]["total"], sb["shaft_torque_err_N_m"]["total"], "N m"))
        totals.append(row("shaft power", sa["shaft_power_W"]["total"], sa["shaft_power_err_W"]["total"],
                          sb["shaft_power_W"]["total"], sb["shaft_power_err_W"]["total"], "W"))
    pa, pb = np.asarray(sa.get("porosity", []), float), np.asarray(sb.get("porosity", []), float)
    if len(pa) and len(pa) == len(pb):
        ea = np.asarray(sa.get("porosity_err", np.zeros_like(pa)), float)
        eb = np.asarray(sb.get("porosity_err", np.zeros_like(pb)), float)
        totals.append(row("porosity (mean of regions)", float(pa.mean()), float(np.sqrt((ea ** 2).sum())) / len(ea),
                          float(pb.mean()), float(np.sqrt((eb ** 2).sum())) / len(eb)))
    for name, keys, unit in (("mean residence per pass", ("residence", "mean_s"), "s"),
                             ("mass flow through the chamber", ("grain_wear_circulation", "mass_flow_g_s"), "g/s"),
                             ("mean speed (steady)", ("mean_speed_steady_m_s",), "m/s"),
                             ("steady state from", ("steady_state_s",), "s")):
        x, y = get(sa, *keys), get(sb, *keys)
        if x is not None and y is not None:
            totals.append(row(name, float(x), None, float(y), None, unit))
    ra, rb = pd.read_csv(a_dir / "regions.csv"), pd.read_csv(b_dir / "regions.csv")
    ea, eb = pd.read_csv(a_dir / "regions_err.csv"), pd.read_csv(b_dir / "regions_err.csv")
    regions = []
    for col, unit in (("contact_number", ""), ("mean_normal_force_N", "N"),
                      ("mean_sliding_distance_m", "m"), ("abrasion_rate_g_s", "g/s")):
        for i in range(len(ra)):
            r = row(col, float(ra[col].iloc[i]), float(ea[col + "_err"].iloc[i]),
                    float(rb[col].iloc[i]), float(eb[col + "_err"].iloc[i]), unit)
            r.update(region=int(ra.region.iloc[i]), contact_type=str(ra.contact_type.iloc[i]))
            regions.append(r)
    return {"totals": totals, "regions": regions}
