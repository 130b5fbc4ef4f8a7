"""Throughput of the ricedem engine on the LIGGGHTS peer's drum scene (and a clump variant).

Scene (rebuilt from ../shared/peers/liggghts/drum.in): N rice spheres (R = 1.1 mm, rho 1550,
G = 1 MPa, nu 0.25, e 0.68, mu 0.15 p-p / 0.10 p-w, rolling mu_r 0.01 cdt) around the ribbed STL
rotor written by the peer's gen_rotor.py (600 rpm) in a 40 mm cylindrical screen with the four
stationary STL bars, floor and lid, dt = 1.5e-5 s, skin 0.44 mm. Start: fcc lattice (nn 2.35 mm)
around the rotor, jiggled, settled (fewer steps than the peer's 20000: see --settle), then
--spinup untimed and --steps timed steps with the rotor turning. particle-steps/s = N x steps /
wall time of the timed steps (the peer's definition).

    python benchmarks/bench_dem_throughput.py --n 10000 --threads 1 2 [--clumps 6000] [--json out.json]
    python benchmarks/bench_dem_throughput.py --n --memory      # memory only (spheres and grains)
    python benchmarks/bench_dem_throughput.py --liggghts     # also run the peer (if installed)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ricemill.progress import track

PEER = Path(__file__).resolve().parents[1].parent / "shared" / "peers" / "liggghts"
if not PEER.exists():
    PEER = Path("/work/shared/peers/liggghts")

RP, RHO, DT = 0.0011, 1550.0, 1.5e-5
R_SCREEN = 0.020
LIGGGHTS_REF = {(10000, 1): 2.03e6, (10000, 2): 2.99e6, (30000, 1): 1.74e6, (30000, 2): 2.57e6}


def fits_around_rotor(x, y, rp, gap=0.0001):
    """Whether a sphere (or a vertical grain) of radius rp centred at (x, y) lies clear of the
    rotor (hub 8 mm, ribs to 13 mm, 4 mm wide), the four bars (from 17 mm, 3 mm wide) and the
    screen, with `gap` to spare: the exclusions of drum.in."""
    r = math.hypot(x, y)
    if r > R_SCREEN - rp - gap or r < 0.008 + rp + gap:
        return False
    rib1, wx = 0.013 + rp + gap, 0.002 + rp + gap
    if (abs(y) < wx and abs(x) < rib1) or (abs(x) < wx and abs(y) < rib1):
        return False
    bar0, wb = 0.017 - rp - gap, 0.0015 + rp + gap
    if (abs(y) < wb and abs(x) > bar0) or (abs(x) < wb and abs(y) > bar0):
        return False
    return True


def fcc_sites(n):
    """fcc lattice sites (nn distance 2.35 mm) in the annulus around the rotor, as drum.in."""
    s = 0.00235
    a = s * math.sqrt(2)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    pts = []
    k = 0
    while len(pts) < n:
        z0 = RP + k * a
        for i in range(-12, 13):
            for j in range(-12, 13):
                for b in basis:
                    p = np.array([i * a + 0.25 * a, j * a + 0.25 * a, z0]) + b
                    if fits_around_rotor(p[0], p[1], RP):
                        pts.append(p)
        k += 1
    pts = np.array(pts)
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0], pts[:, 2]))][:n]
    return pts


def load_liggghts_data(path):
    """Positions, velocities, angular velocities and box top from a LIGGGHTS granular data file."""
    lines = Path(path).read_text().splitlines()
    zhi = None
    sec = None
    atoms, vels = {}, {}
    for ln in lines:
        t = ln.split("#")[0].strip()
        if not t:
            continue
        if t.endswith("zlo zhi"):
            zhi = float(t.split()[1])
            continue
        if t in ("Atoms", "Velocities") or t.startswith("Atoms"):
            sec = "Atoms" if t.startswith("Atoms") else t
            continue
        if t[0].isalpha():
            sec = None
            continue
        f = t.split()
        if sec == "Atoms":            # id type diameter density x y z ...
            atoms[int(f[0])] = [float(x) for x in f[4:7]]
        elif sec == "Velocities":     # id vx vy vz wx wy wz
            vels[int(f[0])] = [float(x) for x in f[1:7]]
    ids = sorted(atoms)
    P = np.array([atoms[i] for i in ids])
    V = np.array([vels.get(i, [0.0] * 6) for i in ids])
    return P, V[:, :3], V[:, 3:6], zhi


def build_scene(n, workdir: Path, rolling="rolling_friction_cdt", effects=None, wear=False, data=None):
    from ricedem.scene import scene_from_dict
    if data is not None:
        pts, vel, omg, zhi = load_liggghts_data(data)
        n = len(pts)
        H = zhi - 0.0005                  # as drum.in: rotor height ztop - 0.5 mm, lid at zhi - 0.1 mm
        lid = zhi - 0.0001
    else:
        pts = fcc_sites(n)
        H = float(pts[:, 2].max() + RP + 0.002)
        lid = H
        rng = np.random.default_rng(15485863)
        pts = pts + rng.uniform(-4e-5, 4e-5, pts.shape)
        vel = rng.normal(0.0, 0.04, pts.shape)
    rotor, bars = workdir / "rotor.stl", workdir / "bars.stl"
    subprocess.run([sys.executable, str(PEER / "gen_rotor.py"), repr(H), str(rotor), str(bars)],
                   check=True, stdout=subprocess.DEVNULL)
    eff = effects or ["hertz_mindlin", "coulomb_friction", rolling, "gravity"] + (["wear"] if wear else [])
    mats = [{"name": "rice", "density": RHO, "shear_modulus": 1.0e6, "poisson": 0.25},
            {"name": "wall", "density": 7800.0, "youngs_modulus": 1.82e9, "poisson": 0.30}]
    inter = [{"pair": ["rice", "rice"], "restitution": 0.68, "static_friction": 0.15, "rolling_friction": 0.01},
             {"pair": ["rice", "wall"], "restitution": 0.68, "static_friction": 0.10, "rolling_friction": 0.01}]
    parts = [{"material": "rice", "radius": RP, "position": p.tolist(), "velocity": v.tolist()}
             for p, v in zip(pts, vel)]
    period = 60.0 / 600.0
    walls = [{"type": "cylinder", "name": "screen", "part": "screen", "material": "wall", "radius": R_SCREEN,
              "point": [0, 0, 0], "axis": [0, 0, 1], "side": "inside"},
             {"type": "plane", "name": "floor", "material": "wall", "point": [0, 0, 0], "normal": [0, 0, 1]},
             {"type": "plane", "name": "lid", "material": "wall", "point": [0, 0, lid], "normal": [0, 0, -1]},
             {"type": "mesh", "name": "rotor", "part": "rotor", "material": "wall", "file": str(rotor),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 60.0 / period,
                         "start": 1e9, "driven": True}},
             {"type": "mesh", "name": "bars", "part": "bars", "material": "wall", "file": str(bars)}]
    # sort_every 1000: as LIGGGHTS' default atom sort (atom_modify sort 1000)
    raw = {"simulation": {"dt": DT, "effects": eff, "gravity": [0, 0, -9.81], "skin": 0.00044, "sort_every": 1000,
                          "domain": {"min": [-0.0205, -0.0205, -0.0005], "max": [0.0205, 0.0205, lid + 0.0005]}},
           "materials": mats, "interactions": inter, "particles": parts, "walls": walls}
    return scene_from_dict(raw, name=f"drum-N{n}")


GRAIN_L, GRAIN_D = 6.6e-3, 2.2e-3


def grain_sites(n):
    """Centres of n standing 6.6 x 2.2 mm grains (long axis vertical): a hexagonal lattice of
    columns 2.35 mm apart in the annulus around the rotor (the sphere drum's exclusions, for
    the grain's 1.1 mm radius), layers 6.9 mm apart. The bed starts packed, so it needs no
    long fall and settling: random insertion of elongated grains jams at about 20 % of the
    volume (1232 grains in the 10 cm drum), far below a bed."""
    s = 0.00235
    gap = 0.0001
    cols = []
    for j in range(-12, 13):
        for i in range(-12, 13):
            x = (i + 0.5 * (j % 2)) * s
            y = j * s * math.sqrt(3) / 2
            if fits_around_rotor(x, y, GRAIN_D / 2, gap):
                cols.append((x, y))
    cols = np.array(cols)
    layers = -(-n // len(cols))
    z = GRAIN_L / 2 + gap + np.arange(layers) * (GRAIN_L + 0.0003)
    pts = np.array([(x, y, zz) for zz in z for x, y in cols])[:n]
    return pts, float(z[-1] + GRAIN_L / 2)


def build_clump_scene(n_grains, workdir: Path):
    """The same drum holding n_grains 6.6 x 2.2 mm 5-sphere grains, started standing on a
    lattice (`grain_sites`; the drum is made taller when they need it), each tipping over at
    30 rad/s in a random direction, and settled under gravity into a random bed
    (--settle-clumps steps) before the rotor starts."""
    from ricedem.scene import scene_from_dict
    pts, top = grain_sites(n_grains)
    H = max(0.10, top + 0.005)
    rotor, bars = workdir / "rotor.stl", workdir / "bars.stl"
    subprocess.run([sys.executable, str(PEER / "gen_rotor.py"), repr(H), str(rotor), str(bars)],
                   check=True, stdout=subprocess.DEVNULL)
    mats = [{"name": "rice", "density": RHO, "shear_modulus": 1.0e6, "poisson": 0.25},
            {"name": "wall", "density": 7800.0, "youngs_modulus": 1.82e9, "poisson": 0.30}]
    inter = [{"pair": ["rice", "rice"], "restitution": 0.68, "static_friction": 0.15, "rolling_friction": 0.01},
             {"pair": ["rice", "wall"], "restitution": 0.68, "static_friction": 0.10, "rolling_friction": 0.01}]
    tm = [{"name": "rice", "type": "ellipsoid", "long": GRAIN_L, "short": GRAIN_D, "n_spheres": 5}]
    # the template's long axis is x: a quarter turn about y stands it up
    q = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
    # each grain starts tipping in a random direction, so the columns fall into a random bed
    rng = np.random.default_rng(7)
    phi = rng.uniform(0, 2 * math.pi, len(pts))
    w = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], 1) * 30.0
    parts = [{"template": "rice", "material": "rice", "position": p.tolist(), "orientation": q,
              "angular_velocity": wi.tolist()} for p, wi in zip(pts, w)]
    walls = [{"type": "cylinder", "name": "screen", "material": "wall", "radius": R_SCREEN, "side": "inside"},
             {"type": "plane", "name": "floor", "material": "wall", "point": [0, 0, 0], "normal": [0, 0, 1]},
             {"type": "plane", "name": "lid", "material": "wall", "point": [0, 0, H], "normal": [0, 0, -1]},
             {"type": "mesh", "name": "rotor", "material": "wall", "file": str(rotor),
              "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 600.0,
                         "start": 1e9, "driven": True}},
             {"type": "mesh", "name": "bars", "material": "wall", "file": str(bars)}]
    raw = {"simulation": {"dt": DT, "effects": ["hertz_mindlin", "coulomb_friction", "rolling_friction_cdt", "gravity"],
                          "gravity": [0, 0, -9.81], "skin": 0.00044, "on_leave": "remove", "sort_every": 1000,
                          # as the mill scene: a rib sinks soft rice's 0.66 mm end spheres deep
                          "max_overlap_fraction": 1.0,
                          "domain": {"min": [-0.0205, -0.0205, -0.0005], "max": [0.0205, 0.0205, H + 0.0005]}},
           "materials": mats, "interactions": inter, "templates": tm, "particles": parts, "walls": walls}
    return scene_from_dict(raw, name=f"drum-clumps-{n_grains}")


def time_run(sim, steps, spinup, rpm=600.0):
    """Start the rotor, spin up, then time `steps` steps; returns (psps, wall, contacts/particle)."""
    for w in sim.scene.data["walls"]:
        if w.get("motion"):
            w["motion"]["start"] = sim.t
            w["motion"]["rpm"] = rpm
    sim.update_walls(sim.t)
    sim.step(spinup)
    t0 = time.perf_counter()
    sim.step(steps)
    wall = time.perf_counter() - t0
    n = sim.n_active
    return n * steps / wall, wall, sim.n_contacts() / max(n, 1)


def bench_spheres(n, threads, steps, spinup, settle, workdir, data=None):
    from ricedem import Simulation
    sc = build_scene(n, workdir, data=data)
    out = []
    sim0 = Simulation(sc, threads=1)
    t0 = time.perf_counter()
    sim0.step(0 if data else settle)                     # settle once, rotor at rest
    settle_wall = time.perf_counter() - t0
    state = sim0.snapshot()
    for th in track(threads, desc=f"drum of {n} spheres", unit="thread counts"):
        sim = Simulation(sc, threads=th)
        sim.restore(state)
        psps, wall, z = time_run(sim, steps, spinup)
        out.append({"scene": "drum spheres", "N": n, "threads": th, "steps": steps, "wall_s": wall,
                    "particle_steps_per_s": psps, "contacts_per_particle": z,
                    "liggghts_ref_psps": LIGGGHTS_REF.get((n, th)),
                    "ratio_vs_liggghts_ref": psps / LIGGGHTS_REF[(n, th)] if (n, th) in LIGGGHTS_REF else None,
                    "settle_steps": 0 if data else settle, "settle_wall_s": settle_wall,
                    "start": f"LIGGGHTS settled bed {data}" if data else "own fcc + settle",
                    "rss_MB": _rss_mb()})
    return out


def bench_clumps(n_grains, threads, steps, spinup, settle, workdir):
    from ricedem import Simulation
    sc = build_clump_scene(n_grains, workdir)
    sim0 = Simulation(sc)                                # settling on all cores
    sim0.step(settle)
    state = sim0.snapshot()
    out = []
    for th in track(threads, desc=f"drum of {n_grains} grains", unit="thread counts"):
        sim = Simulation(sc, threads=th)
        sim.restore(state)
        sim.active[:] = state["active"]
        psps, wall, z = time_run(sim, steps, spinup)
        ng = sim.n_active
        out.append({"scene": "drum clumps (5 spheres)", "N": ng, "threads": th, "steps": steps, "wall_s": wall,
                    "grain_steps_per_s": psps, "sphere_steps_per_s": psps * 5,
                    "contacts_per_grain": z, "rss_MB": _rss_mb()})
    return out


def _rss_mb():
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def engine_bytes(sim) -> int:
    """Bytes of every numpy array the simulation holds, its buffer pools included (the
    double-buffered neighbour lists, rebuild scratch rows, per-contact outputs)."""
    seen, total = set(), 0
    arrays = [v for v in vars(sim).values() if isinstance(v, np.ndarray)]
    arrays += [v for v in getattr(sim, "_pool", {}).values() if isinstance(v, np.ndarray)]
    for v in arrays:
        base = v
        while isinstance(base.base, np.ndarray):
            base = base.base
        if id(base) in seen:
            continue
        seen.add(id(base))
        total += base.nbytes
    return total


def memory_per_million(n=200000, clumps=False):
    """Bytes of engine arrays per sphere (and per grain) measured on a loose lattice: n spheres,
    or with `clumps` n/5 five-sphere 6.6 x 2.2 mm grains (lying along x, 6.9 x 2.3 x 2.3 mm
    cells: side neighbours within the skin, as in a packed bed)."""
    from ricedem import Simulation
    from ricedem.scene import scene_from_dict
    rng = np.random.default_rng(1)
    mats = [{"name": "rice", "density": RHO, "shear_modulus": 1.0e6, "poisson": 0.25}]
    inter = [{"pair": ["rice", "rice"], "restitution": 0.68, "static_friction": 0.15, "rolling_friction": 0.01}]
    raw = {"simulation": {"dt": DT, "effects": ["hertz_mindlin", "coulomb_friction", "rolling_friction_cdt"],
                          "gravity": [0, 0, 0], "skin": 0.00044}, "materials": mats, "interactions": inter}
    if clumps:
        ng = n // 5
        cell = np.array([6.9e-3, 2.3e-3, 2.3e-3])
        g = int(round((ng / 4) ** (1 / 3)))
        idx = np.stack(np.meshgrid(np.arange(4 * g), np.arange(g + 2), np.arange(g + 2), indexing="ij"), -1)
        P = ((idx.reshape(-1, 3)[:ng] + 0.5) * cell) + rng.uniform(-1e-4, 1e-4, (ng, 3))
        raw["templates"] = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]
        raw["particles"] = [{"material": "rice", "template": "rice", "position": q.tolist()} for q in P]
    else:
        g = int(round(n ** (1 / 3))) + 1
        xs = (np.arange(g) + 0.5) * 2.4e-3
        P = np.stack(np.meshgrid(xs, xs, xs, indexing="ij"), -1).reshape(-1, 3)[:n]
        P = P + rng.uniform(-1e-4, 1e-4, P.shape) - [0, 0, 2.3e-3 * 0.03]
        raw["particles"] = [{"material": "rice", "radius": RP, "position": q.tolist()} for q in P]
    sim = Simulation(scene_from_dict(raw, name="mem"))
    sim.step(2)
    sim.force_rebuild = True
    sim.step(1)                      # a second rebuild fills the other half of the list pools
    total = engine_bytes(sim)
    S = sim.S
    out = {"N_spheres": S, "N_bodies": sim.B, "engine_bytes_per_sphere": total / S,
           "pairs_per_sphere": len(sim.pi) / S, "GB_per_million_spheres": total / S * 1e6 / 1e9,
           "note": "all engine arrays incl. pools, neighbour lists and contact history (skin 0.44 mm)"}
    if clumps:
        out["GB_per_million_grains"] = total / sim.B * 1e6 / 1e9
    return out


def run_liggghts(n, nproc, steps, spinup):
    if shutil.which("liggghts") is None:
        return None
    env = dict(os.environ, QUIET_WAIT="0")
    r = subprocess.run(["bash", str(PEER / "run.sh"), str(n), str(nproc), str(steps), str(spinup)],
                       capture_output=True, text=True, env=env, cwd=PEER)
    m = re.search(r"psps=([0-9.eE+-]+)", r.stdout)
    return float(m.group(1)) if m else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="*", default=[10000], help="sphere counts (none: skip)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--spinup", type=int, default=1000)
    ap.add_argument("--settle", type=int, default=4000)
    ap.add_argument("--clumps", type=int, default=0, help="also run a drum of this many 5-sphere grains")
    ap.add_argument("--settle-clumps", type=int, default=20000, help="settling steps of the clump drum")
    ap.add_argument("--memory", action="store_true", help="measure engine bytes per sphere: 200k spheres and 40k five-sphere grains")
    ap.add_argument("--liggghts", action="store_true", help="run the LIGGGHTS peer too (run.sh)")
    ap.add_argument("--liggghts-data", default=None, help="start from the peer's settled bed "
                    "(e.g. /tmp/liggghts_drum/drum_N10000.data, written by run.sh)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as td:
        for n in [n for n in a.n if n > 0]:
            data = a.liggghts_data
            if data is None and a.liggghts and Path(f"/tmp/liggghts_drum/drum_N{n}.data").exists():
                data = f"/tmp/liggghts_drum/drum_N{n}.data"
            rows += bench_spheres(n, a.threads, a.steps, a.spinup, a.settle, Path(td), data=data)
            if a.liggghts:
                for th in a.threads:
                    p = run_liggghts(n, th, a.steps, a.spinup)
                    for r in rows:
                        if r["N"] == n and r["threads"] == th and r["scene"] == "drum spheres":
                            r["liggghts_measured_psps"] = p
                            r["ratio_vs_liggghts_measured"] = (r["particle_steps_per_s"] / p) if p else None
        if a.clumps:
            rows += bench_clumps(a.clumps, a.threads, a.steps, a.spinup, a.settle_clumps, Path(td))
    mem = {"spheres": memory_per_million(), "clumps": memory_per_million(clumps=True)} if a.memory else None
    print(f"{'scene':26s} {'N':>7s} {'thr':>3s} {'psps':>10s} {'vs LIGGGHTS ref':>15s} {'Z/2':>5s} {'wall s':>7s}")
    for r in rows:
        ps = r.get("particle_steps_per_s") or r.get("grain_steps_per_s")
        ratio = r.get("ratio_vs_liggghts_ref")
        z = r.get("contacts_per_particle") or r.get("contacts_per_grain")
        print(f"{r['scene']:26s} {r['N']:7d} {r['threads']:3d} {ps:10.3g} "
              f"{(f'{ratio:.2f}x' if ratio else '-'):>15s} {z:5.2f} {r['wall_s']:7.2f}")
        if "sphere_steps_per_s" in r:
            print(f"{'':26s} {'':7s} {'':3s} {r['sphere_steps_per_s']:10.3g} sphere-steps/s")
        if r.get("liggghts_measured_psps"):
            print(f"{'  LIGGGHTS measured here':26s} {r['N']:7d} {r['threads']:3d} {r['liggghts_measured_psps']:10.3g} "
                  f"{r['ratio_vs_liggghts_measured']:.2f}x")
    by = {(r["N"], r["threads"]): r["particle_steps_per_s"] for r in rows if r["scene"] == "drum spheres"}
    for n in a.n:
        if (n, 1) in by and (n, 2) in by:
            print(f"N={n}: 2 threads / 1 thread = {by[(n, 2)] / by[(n, 1)]:.2f}")
    if mem:
        m = mem["spheres"]
        print(f"memory, {m['N_spheres']} spheres: {m['engine_bytes_per_sphere']:.0f} B/sphere -> "
              f"{m['GB_per_million_spheres']:.2f} GB per million spheres ({m['pairs_per_sphere']:.1f} listed pairs/sphere)")
        m = mem["clumps"]
        print(f"memory, {m['N_bodies']} five-sphere grains: {m['engine_bytes_per_sphere']:.0f} B/sphere -> "
              f"{m['GB_per_million_grains']:.2f} GB per million grains ({m['pairs_per_sphere']:.1f} listed pairs/sphere)")
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "memory": mem}, indent=2))


if __name__ == "__main__":
    main()
