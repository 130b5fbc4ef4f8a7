"""Read the dumps of an exported LIGGGHTS deck into the tables of ``ricedem simulate``.

Inputs (in the run folder written by :func:`ricedem.liggghts.export_scene` and run by LIGGGHTS):
``ricemill_export.json``, ``dump.atoms`` (id type radius mass x y z vx vy vz omegax omegay omegaz),
``dump.pair`` (compute pair/gran/local pos vel id force delta), ``dump.wall`` (compute
wall/gran/local pos vel id force delta) and, if present, ``log.liggghts`` (loop times).

Per dumped step every contact becomes one row of a ricedem-style contact sample:

* pp: n = (x_j - x_i)/|x_j - x_i|, contact point x_i + (R_i - delta/2) n (as ricedem), relative
  velocity at the contact v_i + w_i x (a_i n) - v_j - w_j x (-a_j n) with a = R - delta/2
  (w from the atom dump of the same step), F_n = -F.n with F the force on i;
* particle-mesh: n = (c - x_i)/|c - x_i| (particle into the wall, as ricedem), relative velocity
  v_i + w_i x (c - x_i) - v_wall(c) (LIGGGHTS dumps the wall's surface velocity at c);

and the samples go through the project's own :class:`ricedem.stats.ContactStatistics` (regions,
pp/pr/ps, Archard, porosity, |v_n| PDF, block errors, shaft torque from the wall forces on the
driven meshes, the screen pressure map, residence passes from the atom ids),
:func:`ricedem.mill.results.derived_results` and the ``ricedem.mill.output`` writers, so the
files are computed exactly as ``ricedem simulate`` computes them. Residence times are resolved
to one dump interval, not one sample interval of ricedem; impact speeds (a contact's first step)
are not known from dumps that are many steps apart.
"""
from __future__ import annotations

import itertools
import json
import re
import warnings
from pathlib import Path

import numpy as np

from .export import ATOM_COLUMNS, DECK_FILE, FORMAT_VERSION, META_FILE, PAIR_COLUMNS, WALL_COLUMNS


class AnalyzeError(ValueError):
    """The run folder cannot be analysed; the message names the file and the fix."""


# ------------------------------------------------------------------ dump parsing
def read_dump_frames(path):
    """Yield ``(step, columns, array)`` for every frame of a LAMMPS/LIGGGHTS text dump
    (``dump custom`` or ``dump local``); ``array`` has shape (rows, len(columns))."""
    path = Path(path)
    with open(path) as fh:
        lineno = 0
        while True:
            line = fh.readline()
            lineno += 1
            if not line:
                return
            if not line.startswith("ITEM: TIMESTEP"):
                if line.strip():
                    raise AnalyzeError(f"{path}:{lineno}: expected 'ITEM: TIMESTEP', got {line.strip()[:60]!r}")
                continue
            try:
                step = int(fh.readline())
                head = fh.readline()
                if not head.startswith("ITEM: NUMBER OF"):
                    raise ValueError(head)
                n = int(fh.readline())
                head = fh.readline()
                if head.startswith("ITEM: BOX BOUNDS"):
                    for _ in range(3):
                        fh.readline()
                    head = fh.readline()
                if not (head.startswith("ITEM: ATOMS") or head.startswith("ITEM: ENTRIES")):
                    raise ValueError(head)
            except ValueError:
                raise AnalyzeError(f"{path}: frame after line {lineno}: damaged header (a run cut short? "
                                   "rerun LIGGGHTS or delete the last incomplete frame)") from None
            cols = head.split()[2:]
            rows = list(itertools.islice(fh, n))
            lineno += 5 + n
            if len(rows) < n:
                raise AnalyzeError(f"{path}: step {step}: {len(rows)} of {n} rows (file truncated: "
                                   "the run was cut short; rerun LIGGGHTS)")
            if n:
                try:
                    arr = np.array(" ".join(rows).split(), dtype=np.float64)
                    arr = arr.reshape(n, -1)
                except ValueError:
                    raise AnalyzeError(f"{path}: step {step}: rows are not {len(cols)} numbers each") from None
            else:
                arr = np.zeros((0, len(cols)))
            if arr.shape[1] != len(cols):
                raise AnalyzeError(f"{path}: step {step}: {arr.shape[1]} values per row, header names {len(cols)}")
            yield step, cols, arr


def _col(cols, names):
    return {c: k for k, c in enumerate(names)} if len(cols) == len(names) else None


# ------------------------------------------------------------------ contact rows
def _no_contacts() -> dict:
    z = np.zeros(0)
    return {"body_i": z.astype(np.int64), "body_j": z.astype(np.int64), "wall": z.astype(np.int64),
            "point": np.zeros((0, 3)), "fn": z, "vt": z, "vn": z, "force": np.zeros((0, 3)),
            "normal": np.zeros((0, 3))}


def pair_contacts(arr, omega, radius):
    """Contact rows of dump.pair -> dict of ricedem ContactSample-like arrays.
    `omega` (n_id+1, 3) and `radius` (n_id+1,) are indexed by LIGGGHTS atom id."""
    if len(arr) == 0:
        return _no_contacts()
    xi, xj = arr[:, 0:3], arr[:, 3:6]
    vi, vj = arr[:, 6:9], arr[:, 9:12]
    ii = arr[:, 12].astype(np.int64)
    jj = arr[:, 13].astype(np.int64)
    F = arr[:, 15:18]
    delta = arr[:, 18]
    d = xj - xi
    dist = np.linalg.norm(d, axis=1)
    n = d / np.where(dist > 0, dist, 1.0)[:, None]
    ai = radius[ii] - 0.5 * delta
    aj = radius[jj] - 0.5 * delta
    point = xi + n * ai[:, None]
    vrel = (vi + np.cross(omega[ii], n * ai[:, None])) - (vj + np.cross(omega[jj], -n * aj[:, None]))
    vn_s = np.einsum("ij,ij->i", vrel, n)
    vt = np.linalg.norm(vrel - vn_s[:, None] * n, axis=1)
    fn = -np.einsum("ij,ij->i", F, n)          # F is the force on i; repulsion points from j to i
    return {"body_i": ii - 1, "body_j": jj - 1, "wall": np.full(len(arr), -1, np.int64),
            "point": point, "fn": fn, "vt": vt, "vn": np.abs(vn_s), "force": F, "normal": n}


def wall_contacts(arr, omega, mesh_order, radius=None, contact_point="ricedem"):
    """Contact rows of dump.wall -> ContactSample-like arrays (wall = scene wall index).

    ``contact_point="ricedem"`` (default) places the point as ricedem's kernel does,
    x_i + (R_i - delta/2) n, half the overlap beyond the wall surface; ``"surface"`` keeps
    LIGGGHTS' point on the wall (the two differ by delta/2, a few micrometres, which decides
    whether a screen contact falls inside the screen polygon of the regions)."""
    if len(arr) == 0:
        return _no_contacts()
    c, xi = arr[:, 0:3], arr[:, 3:6]
    vw, vi = arr[:, 6:9], arr[:, 9:12]
    mesh = arr[:, 12].astype(np.int64)
    ii = arr[:, 14].astype(np.int64)
    F = arr[:, 15:18]
    r = c - xi
    dist = np.linalg.norm(r, axis=1)
    n = r / np.where(dist > 0, dist, 1.0)[:, None]
    if contact_point == "ricedem":
        if radius is None:
            raise ValueError("wall_contacts: contact_point='ricedem' needs the radii")
        arm = radius[ii] - 0.5 * arr[:, 18]
        c = xi + n * arm[:, None]
        r = c - xi
    elif contact_point != "surface":
        raise ValueError(f"contact_point must be 'ricedem' or 'surface', got {contact_point!r}")
    vrel = vi + np.cross(omega[ii], r) - vw
    vn_s = np.einsum("ij,ij->i", vrel, n)
    vt = np.linalg.norm(vrel - vn_s[:, None] * n, axis=1)
    fn = -np.einsum("ij,ij->i", F, n)          # the wall pushes the particle away from it
    order = np.asarray(mesh_order, np.int64)
    if len(mesh) and (mesh.min() < 0 or mesh.max() >= len(order)):
        raise AnalyzeError(f"dump.wall: mesh index {mesh.max()} but the deck has {len(order)} meshes "
                           "(dump from another deck?)")
    return {"body_i": ii - 1, "body_j": np.full(len(arr), -1, np.int64), "wall": order[mesh],
            "point": c, "fn": fn, "vt": vt, "vn": np.abs(vn_s), "force": F, "normal": n}


def _cat(a, b):
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def loop_time(run_dir) -> float | None:
    """Sum of LIGGGHTS' 'Loop time of X on P procs' in log.liggghts (None without a log)."""
    p = Path(run_dir) / "log.liggghts"
    if not p.exists():
        return None
    ts = [float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+) on", p.read_text(errors="replace"))]
    return sum(ts) if ts else None


# ------------------------------------------------------------------ analysis
def _load_meta(run_dir: Path) -> dict:
    mp = run_dir / META_FILE
    if not mp.exists():
        raise AnalyzeError(f"{mp}: missing; {run_dir} is not a folder written by "
                           "`ricedem export liggghts SCENE --out DIR` (export first, then run LIGGGHTS there)")
    try:
        meta = json.loads(mp.read_text())
    except json.JSONDecodeError as exc:
        raise AnalyzeError(f"{mp}: not valid JSON ({exc}); export again") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise AnalyzeError(f"{mp}: format_version {meta.get('format_version')!r}, this ricedem reads "
                           f"{FORMAT_VERSION}; export the scene again with this ricedem")
    return meta


def analyze_dir(run_dir, out_dir=None, contact_point: str = "ricedem") -> dict:
    """Analyse a LIGGGHTS run folder; write the ricedem result files into `out_dir`
    (default: the run folder). Returns the summary dict (also written as summary.json)."""
    from ricedem.mill.dimensions import MillDimensions
    from ricedem.mill.output import mill_summary, write_all, write_residence
    from ricedem.mill.results import derived_results, screen_map, torque_walls
    from ricedem.stats import ContactStatistics, Regions, detect_steady_state

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    meta = _load_meta(run_dir)
    st = meta.get("statistics")
    if not st:
        raise AnalyzeError(f"{run_dir / META_FILE}: the scene has no mill observer "
                           "([[observers]] factory = \"ricedem.mill.observe:make_observer\"), so there are "
                           "no regions to bin contacts in; add one to the scene and export again")
    dumps = meta["dumps"]
    for key in ("atoms", "pair") + (("wall",) if dumps.get("wall") else ()):
        p = run_dir / dumps[key]
        if not p.exists():
            raise AnalyzeError(f"{p}: missing; run the deck first: cd {run_dir} && "
                               f"mpirun -np N liggghts -in {DECK_FILE}")
    p = st["params"]
    rg = st["regions"]
    regions = Regions(z0=rg["z0"], dz=rg["dz"], n=rg["n"], apothem=rg["apothem"], sides=rg["sides"],
                      rotation=rg["rotation"], center=tuple(rg["center"]))
    dt = float(meta["dt"])
    n_grains = int(meta["n_particles"])
    parts = [w["part"] for w in meta["walls"]]
    torque_parts, torque_axis = torque_walls({"walls": meta["walls"]},
                                             [(w["name"], w["part"], w["index"]) for w in meta["walls"]])
    stats = ContactStatistics(regions, parts, n_grains, dt, region_volume=st["region_volume_m3"],
                              particle_volume=meta["grain_volume_m3"], k=float(p["archard_k"]),
                              h=float(p["hardness"]), rho=float(meta["grain_density_kg_m3"]),
                              pdf_v_max=float(p["pdf_v_max"]), pdf_bins=int(p["pdf_bins"]),
                              torque_parts=torque_parts, torque_axis=torque_axis,
                              screen_map=screen_map(MillDimensions(**st["mill_dimensions"]), p))
    stats.pdf.threshold = float(p["breakage_speed"])
    # a wall contact is binned half a grain radius (the export's median) back into its grain, as
    # the mill observer bins its own with half the smallest sphere radius (ricedem.mill.observe):
    # a grain touching the screen from the chamber side then counts, one from the annulus not
    stats.wall_shift = 0.5 * float(meta["grain_radius_m"])
    shaft_start = float(st["shaft_start_s"])
    ts_every = float(p["timeseries_every"])

    atoms = read_dump_frames(run_dir / dumps["atoms"])
    pairs = read_dump_frames(run_dir / dumps["pair"])
    wallf = read_dump_frames(run_dir / dumps["wall"]) if dumps.get("wall") else None
    timeseries = []
    next_ts = -np.inf
    last = None
    n_frames = 0
    for astep, acols, a in atoms:
        ac = _col(acols, ATOM_COLUMNS)
        if ac is None or acols != ATOM_COLUMNS:
            raise AnalyzeError(f"{run_dir / dumps['atoms']}: columns {acols}, expected {ATOM_COLUMNS}; "
                               "the deck was edited: export again")
        pstep, pcols, pa = _next(pairs, run_dir / dumps["pair"], astep)
        if len(pcols) != len(PAIR_COLUMNS):
            raise AnalyzeError(f"{run_dir / dumps['pair']}: {len(pcols)} columns, expected {len(PAIR_COLUMNS)} "
                               "(pos vel id force delta); export again")
        if wallf is not None:
            wstep, wcols, wa = _next(wallf, run_dir / dumps["wall"], astep)
            if len(wcols) != len(WALL_COLUMNS):
                raise AnalyzeError(f"{run_dir / dumps['wall']}: {len(wcols)} columns, expected "
                                   f"{len(WALL_COLUMNS)}; export again")
        else:
            wa = np.zeros((0, len(WALL_COLUMNS)))
        ids = a[:, 0].astype(np.int64)
        if len(ids) and ids.max() > n_grains:
            raise AnalyzeError(f"{run_dir / dumps['atoms']}: step {astep}: atom id {ids.max()} > "
                               f"{n_grains} grains of the export (dump from another deck?)")
        omega = np.zeros((n_grains + 1, 3))
        radius = np.zeros(n_grains + 1)
        omega[ids] = a[:, 10:13]
        radius[ids] = a[:, 2]
        pos = a[:, 4:7]
        vel = a[:, 7:10]
        c = _cat(pair_contacts(pa, omega, radius), wall_contacts(wa, omega, meta["mesh_order"], radius, contact_point))
        t = astep * dt
        if t >= next_ts - 1e-12:
            speed = np.linalg.norm(vel, axis=1)
            timeseries.append({"t": t, "mean_speed_m_s": float(speed.mean()) if len(speed) else 0.0,
                               "n_contacts": int(len(c["fn"])), "n_grains": int(len(ids)),
                               "n_in_chamber": int(regions.count_per_region(pos).sum()) if len(pos) else 0})
            next_ts = t + ts_every - 1e-12
        if t >= shaft_start - 1e-12:
            stats.add_sample(t, c["body_i"], c["body_j"], c["wall"], c["point"], c["fn"], c["vt"], c["vn"],
                             normal=c["normal"], force=c["force"], grain_pos=pos, grain_ids=ids - 1)
        last = (astep, a)
        n_frames += 1
    if last is None:
        raise AnalyzeError(f"{run_dir / dumps['atoms']}: no frames; the LIGGGHTS run did not start "
                           f"(see {run_dir / 'log.liggghts'})")
    steady = _steady(timeseries, shaft_start, p, detect_steady_state, meta)
    res = stats.result(n_blocks=int(p["n_blocks"]), t_from=steady["steady_state_s"])
    extra = {"sample_every": int(meta["dump_every"]), "sample_interval_s": int(meta["dump_every"]) * dt,
             "region_volume_m3": st["region_volume_m3"], "grain_volume_m3": meta["grain_volume_m3"],
             "archard": {"K": stats.k, "H_Pa": stats.h, "rho_kg_m3": stats.rho, "pp_counted_twice": True},
             "mill_dimensions": st["mill_dimensions"]}
    derived = derived_results(stats, res, float(st["rpm"]), float(meta["grain_volume_m3"]) * stats.rho)
    extra.update(derived["extra"])
    msum = mill_summary(res, steady, extra)
    write_residence(out, derived["residence_times_s"])
    write_all(out, res, timeseries, msum, convergence=derived["convergence"], screen=derived["screen"])
    _write_particles(out / "particles_final.csv", last[1])
    steps = int(last[0])
    wall_s = loop_time(run_dir)
    n_final = int(len(last[1]))
    summary = {
        "format_version": 1, "ricemill_version": meta["ricemill_version"], "engine": "liggghts",
        "scene": meta["scene"], "fidelity": meta.get("fidelity"), "rpm": st["rpm"], "dt": dt,
        "steps": steps, "simulated_s": steps * dt, "wall_s": wall_s,
        "particle_steps_per_s": (n_final * steps / wall_s) if wall_s else None,
        "n_particles": n_final, "n_spheres": n_final, "n_frames": n_frames,
        "rolling_model": meta.get("rolling_model"), "clumps_as_spheres": meta.get("clumps_as_spheres"),
        "export_notes": meta.get("notes", []), "contact_point": contact_point, "status": "ok",
        **msum,
    }
    if meta.get("steps") and steps < int(meta["steps"]):
        summary["status"] = "incomplete"
        warnings.warn(f"{run_dir}: the dumps end at step {steps} of {meta['steps']} (run cut short?)")
    from ricemill.jsonutil import json_default
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=json_default))
    return summary


def _next(gen, path, step):
    try:
        s, cols, arr = next(gen)
    except StopIteration:
        raise AnalyzeError(f"{path}: ends before step {step} of dump.atoms (run cut short?)") from None
    if s != step:
        raise AnalyzeError(f"{path}: frame at step {s} where dump.atoms has step {step}; the dumps must "
                           "share one interval (-var dump_every applies to all three)")
    return s, cols, arr


def _steady(timeseries, shaft_start, p, detect, meta) -> dict:
    """The mill observer's steady-state rule (ricedem.mill.observe.MillObserver.steady_state)."""
    ts = [r for r in timeseries if r["t"] >= shaft_start]
    if len(ts) < 4:
        raise AnalyzeError(f"the dumps hold {len(ts)} time-series rows after the shaft start ({shaft_start} s); "
                           "run longer (--set simulation.duration=S) or dump more often (-var dump_every N)")
    t = np.array([r["t"] for r in ts])
    v = np.array([r["mean_speed_m_s"] for r in ts])
    tss = detect(t, v, window=float(p["steady_window"]), rel_tol=float(p["steady_rel_tol"]), t_min=shaft_start)
    reached = tss is not None
    if not reached:
        tss = 0.5 * (shaft_start + t[-1])
        warnings.warn(f"liggghts analysis: no steady state by t = {t[-1]:.3f} s; averaging the last half "
                      f"of the run after the shaft start (from {tss:.3f} s)")
    sel = t >= tss
    return {"steady_state_s": float(tss), "steady_state_reached": reached,
            "steady_state_after_start_s": float(tss - shaft_start),
            "mean_speed_steady_m_s": float(v[sel].mean()), "shaft_start_s": shaft_start,
            "rpm": float(meta["statistics"]["rpm"])}


def _write_particles(path, a) -> None:
    a = a[np.argsort(a[:, 0])]
    np.savetxt(path, np.column_stack([a[:, 0] - 1, a[:, 4:13]]), fmt=["%d"] + ["%.10g"] * 9, delimiter=",",
               header="id,x,y,z,vx,vy,vz,wx,wy,wz", comments="")
