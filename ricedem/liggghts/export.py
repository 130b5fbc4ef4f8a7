"""Write a LIGGGHTS-PUBLIC 3.8 input deck for a ricedem scene.

``export_scene(scene, out_dir)`` writes into ``out_dir``:

* ``in.ricemill``      the deck (materials, Hertz + tangential history + rolling friction, meshes,
                       motions, insertion, dt, contact and atom dumps);
* ``particles.data``   the box, the atom types and the scene's explicit particles (may be none);
* ``meshes/*.stl``     every mesh wall, plus planes / cylinders that must be meshes (moving,
                       tilted, bounded, or needed by the contact statistics);
* ``ricemill_export.json``  what ``ricedem analyze liggghts`` needs (walls, regions, Archard
                       constants, dump layout);
* ``README.md``        how to run it.

Model mapping (docs/liggghts.md has the reasons):

* normal: ``model hertz`` (EDEM/LIGGGHTS dashpot, ``limitForce off`` = our
  ``normal_attraction = true``; ``limitForce on`` otherwise);
* tangential: ``tangential history`` (Mindlin spring, Coulomb cap on the spring);
* rolling: our ``rolling_friction`` is EDEM type A (torque mu_r |F_n| a_i); LIGGGHTS' ``cdt``
  applies mu_r (k_n delta) R*, so between equal spheres (R* = R/2) the exported particle-particle
  coefficient is mu_r R_i / R* = 2 mu_r and against walls (R* = R) mu_r itself.  Our
  ``rolling_friction_cdt`` is exported as ``cdt`` unchanged.  ``--rolling epsd2`` exports the
  elastic-plastic spring-dashpot model instead (no counterpart in ricedem; mu_r unchanged);
* multi-sphere grains: LIGGGHTS-PUBLIC has no clumps; each grain is exported as ONE sphere of the
  grain's volume (same mass), so a comparison with ricedem is then sphere vs clump unless the
  ricedem run also uses spheres.
"""
from __future__ import annotations

import json
import math
import shutil
import types
from pathlib import Path

import numpy as np

from ricemill.jsonutil import json_default
from ricemill.version import package_version

from ricedem.geometry import TriMesh
from ricedem.contact.effects import ROLL_EDEM_A, ROLL_NONE, KernelFlags
from ricedem.engine.bodies import scene_template
from ricedem.engine.walls import load_wall_mesh as engine_mesh
from ricedem.stats import OTHER, wall_types

FORMAT_VERSION = 1
META_FILE = "ricemill_export.json"
DECK_FILE = "in.ricemill"
DATA_FILE = "particles.data"
MILL_OBSERVER = "ricedem.mill.observe:make_observer"

# dump layout of `compute pair/gran/local pos vel id force delta` (LIGGGHTS 3.8 writes the values in
# this fixed order whatever the order of the keywords)
PAIR_COLUMNS = ["xi", "yi", "zi", "xj", "yj", "zj", "vxi", "vyi", "vzi", "vxj", "vyj", "vzj",
                "id_i", "id_j", "periodic", "fx", "fy", "fz", "delta"]
# `compute wall/gran/local pos vel id force delta`: contact point, particle position, wall surface
# velocity at the contact, particle velocity, (mesh index in the wall fix, triangle, particle id),
# force on the particle, overlap
WALL_COLUMNS = ["cx", "cy", "cz", "xi", "yi", "zi", "vwx", "vwy", "vwz", "vxi", "vyi", "vzi",
                "mesh", "tri", "id_i", "fx", "fy", "fz", "delta"]
ATOM_COLUMNS = ["id", "type", "radius", "mass", "x", "y", "z", "vx", "vy", "vz",
                "omegax", "omegay", "omegaz"]
LIGGGHTS_BINARIES = ("liggghts", "lmp_auto", "lmp_mpi", "lmp_serial", "lmp")


class ExportError(ValueError):
    """The scene cannot be exported; the message names the scene, the key and the fix."""


def find_liggghts() -> str | None:
    """Path of a LIGGGHTS binary on PATH (Debian: /usr/bin/liggghts), or None."""
    for b in LIGGGHTS_BINARIES:
        p = shutil.which(b)
        if p:
            return p
    return None


def _ricemill_version() -> str:
    return package_version()


def _is_prime(n: int) -> bool:
    if n < 2:
        return False
    for p in range(2, int(math.isqrt(n)) + 1):
        if n % p == 0:
            return False
    return True


def liggghts_seed(base: int) -> int:
    """LIGGGHTS wants seeds that are primes > 10000: the first prime >= 10007 + |base|."""
    n = 10007 + abs(int(base))
    while not _is_prime(n):
        n += 1
    return n


def _g(x: float) -> str:
    return repr(float(x))


# ------------------------------------------------------------------ geometry helpers
def load_wall_mesh(w: dict, fname: str, index: int) -> TriMesh:
    """The mesh of a scene wall exactly as the engine builds it (one shared loader)."""
    from ricedem.scene import SceneError

    try:
        return engine_mesh(w, fname, index)
    except SceneError as exc:
        raise ExportError(str(exc)) from None


def _axis_name(v, tol=1e-12):
    """'x'|'y'|'z' when the unit vector is a (signed) coordinate axis, else None."""
    a = np.abs(np.asarray(v, float))
    k = int(np.argmax(a))
    if abs(a[k] - 1.0) < tol and np.all(np.delete(a, k) < tol):
        return "xyz"[k]
    return None


def plane_mesh(point, normal, lo, hi, name="plane") -> TriMesh:
    """The part of a plane inside the box [lo, hi] (shrunk by 1e-6 of its size) as triangles."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    eps = 1e-6 * float(np.max(hi - lo))
    lo, hi = lo + eps, hi - eps
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    p0 = np.asarray(point, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pts = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) != 1:
                continue                       # not a box edge
            da, db = (corners[a] - p0) @ n, (corners[b] - p0) @ n
            if da == db:
                if abs(da) < 1e-15:
                    pts += [corners[a], corners[b]]
                continue
            s = da / (da - db)
            if 0.0 <= s <= 1.0:
                pts.append(corners[a] + s * (corners[b] - corners[a]))
    if len(pts) < 3:
        raise ExportError(f"wall {name!r}: the plane does not cut the simulation box")
    pts = np.unique(np.round(np.array(pts), 15), axis=0)
    c = pts.mean(axis=0)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    pts = pts[np.argsort(ang)]
    verts = np.vstack([c[None], pts])
    k = len(pts)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)], np.int64)
    m = TriMesh(verts, faces, name)
    if np.mean(m.normals @ n) < 0:           # normals along the scene's normal (+ side = particles)
        m = TriMesh(verts, faces[:, ::-1], name)
    return m


def cylinder_mesh(point, axis, radius, z0, z1, segments=96, inside=True, name="cylinder",
                  max_height=None) -> TriMesh:
    """A tube of `segments` flat strips about `axis` through `point`, from z0 to z1 along the axis
    (split into rings no taller than `max_height` so LIGGGHTS' mesh neighbour lists stay local)."""
    a = np.asarray(axis, float)
    a /= np.linalg.norm(a)
    p = np.asarray(point, float)
    u = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    nz = 1 if not max_height else max(1, int(math.ceil((z1 - z0) / max_height)))
    th = 2 * np.pi * np.arange(segments) / segments
    ring = radius * (np.outer(np.cos(th), u) + np.outer(np.sin(th), v))
    verts = np.vstack([p + ring + a * z for z in np.linspace(z0, z1, nz + 1)])
    faces = []
    for k in range(nz):
        for i in range(segments):
            i0, i1 = k * segments + i, k * segments + (i + 1) % segments
            j0, j1 = i0 + segments, i1 + segments
            faces += [[i0, j0, i1], [i1, j0, j1]] if inside else [[i0, i1, j0], [i1, j1, j0]]
    return TriMesh(verts, np.array(faces, np.int64), name)


# ------------------------------------------------------------------ the export
def _templates(d):
    return {t["name"]: scene_template(t) for t in d["templates"]}


def _equal_volume_radius(volume: float) -> float:
    return (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)


def _mesh_envelope(d, meshes):
    """Points bounding every mesh, swept about its rotation axis where it rotates."""
    pts = []
    for i, m in meshes.items():
        pts.append(m.vertices)
        mot = d["walls"][i]["motion"]
        if mot and mot["type"] == "rotate":
            c = np.asarray(mot["point"], float)
            ax = np.asarray(mot["axis"], float)
            rel = m.vertices - c
            h = rel @ ax
            rmax = float(np.sqrt(((rel - np.outer(h, ax)) ** 2).sum(1)).max())
            u = np.cross(ax, [1.0, 0, 0] if abs(ax[0]) < 0.9 else [0, 1.0, 0])
            u /= np.linalg.norm(u)
            v = np.cross(ax, u)
            for hh in (h.min(), h.max()):
                for s in (u, -u, v, -v, (u + v) / np.sqrt(2), (u - v) / np.sqrt(2),
                          (-u + v) / np.sqrt(2), (-u - v) / np.sqrt(2)):
                    pts.append((c + hh * ax + rmax / np.cos(np.pi / 8) * s)[None])
    return pts


def _domain(d, meshes, grains_r):
    """The LIGGGHTS box: the scene's domain (or a box around everything, as the engine makes it),
    grown to hold every mesh: LIGGGHTS stops when a mesh element leaves the box."""
    dom = d["simulation"]["domain"]
    env = _mesh_envelope(d, meshes)
    if dom is not None:
        lo, hi = np.asarray(dom["min"], float), np.asarray(dom["max"], float)
        if env:
            allp = np.vstack(env)
            pad = 1e-3 * float(np.max(hi - lo))
            lo = np.minimum(lo, allp.min(0) - pad)
            hi = np.maximum(hi, allp.max(0) + pad)
        return lo, hi
    pts = list(env)
    for p in d["particles"]:
        pts.append(np.asarray(p["position"], float)[None])
    for f in d["factories"]:
        r = f["region"]
        if r["type"] == "cylinder":
            cx, cy = r["center"]
            pts.append(np.array([[cx - r["radius"], cy - r["radius"], r["z"][0]],
                                 [cx + r["radius"], cy + r["radius"], r["z"][1]]]))
        else:
            pts.append(np.array([r["min"], r["max"]], float))
    for w in d["walls"]:
        if w["type"] in ("plane", "cylinder"):
            pts.append(np.asarray(w["point"], float)[None])
        if w["type"] == "cylinder":           # room for the whole cross-section
            a = np.asarray(w["axis"], float)
            ends = [0.0] if w["extent"] is None else list(w["extent"])
            for z in ends:
                c = np.asarray(w["point"], float) + a * z
                pts.append(np.array([c - w["radius"], c + w["radius"]]))
    if not pts:
        raise ExportError("scene: nothing to bound the simulation box; set simulation.domain")
    allp = np.vstack(pts)
    lo, hi = allp.min(0), allp.max(0)
    pad = 0.1 * float(np.max(hi - lo)) + 4 * grains_r
    return lo - pad, hi + pad


def mill_statistics(d: dict) -> dict | None:
    """Regions and constants of the mill observer when the scene has one (else None): the same
    objects ``ricedem simulate`` uses, so both engines bin alike."""
    obs = [o for o in d.get("observers", []) if o.get("factory") == MILL_OBSERVER]
    if not obs:
        return None
    from ricedem.mill.observe import DEFAULTS, MillObserver, mill_dimensions, shaft_motion
    from ricedem.stats import Regions
    o = obs[0]
    p = dict(DEFAULTS)
    unknown = sorted(set(o["params"]) - set(DEFAULTS))
    if unknown:
        raise ExportError(f"scene: observers[0].params: unknown {unknown}; known: {sorted(DEFAULTS)}")
    p.update(o["params"])
    try:
        dims = mill_dimensions(d)
        start, rpm = shaft_motion(d)
    except ValueError as exc:
        raise ExportError(str(exc)) from None
    regions = Regions(z0=dims.rib_z0, dz=float(p["region_height"]), n=int(p["n_regions"]),
                      apothem=dims.screen_apothem, sides=dims.screen_sides, rotation=dims.screen_rotation)
    # the observer's own region-volume rule (free area of the chamber integrated over each slab)
    vols = MillObserver._region_volumes(types.SimpleNamespace(dims=dims, regions=regions))
    return {"regions": {"z0": regions.z0, "dz": regions.dz, "n": regions.n, "apothem": regions.apothem,
                        "sides": regions.sides, "rotation": regions.rotation,
                        "center": list(regions.center)},
            "region_volume_m3": [float(v) for v in vols], "params": p,
            "sample_every": int(o["sample_every"]), "shaft_start_s": float(start), "rpm": float(rpm),
            "mill_dimensions": dims.to_dict()}


def export_scene(scene, out_dir, rolling: str = "cdt", rpm: float | None = None,
                 mesh_segments: int = 96) -> dict:
    """Write the LIGGGHTS deck for `scene` (a loaded :class:`ricedem.scene.Scene`) into `out_dir`.

    Returns the metadata dict also written as ricemill_export.json."""
    if rolling not in ("cdt", "epsd2"):
        raise ExportError(f"--rolling {rolling!r}: choose cdt (matches ricedem) or epsd2")
    if rpm is not None and scene.set_rpm(rpm) == 0:
        raise ExportError(f"{scene.fname}: --rpm {rpm:g}: the scene has no rotating wall")
    d = scene.data
    fname = scene.fname
    sim = d["simulation"]
    eff = set(sim["effects"])
    flags = KernelFlags.of(eff)
    if not flags.tang:
        raise ExportError(f"{fname}: simulation.effects: LIGGGHTS' 'tangential history' is the "
                          "Mindlin spring; add \"hertz_mindlin\" to export this scene")
    if flags.share:
        raise ExportError(f"{fname}: simulation.effects: \"shared_damping\" has no LIGGGHTS "
                          "counterpart (its multisphere contacts each damp for the whole mass); "
                          "remove it to export this scene")
    dt = float(sim["dt"])
    duration = float(sim["duration"])
    if duration <= 0:
        raise ExportError(f"{fname}: simulation.duration: must be > 0 to export (use --set simulation.duration=S)")
    n_steps = int(round(duration / dt))
    out = Path(out_dir)
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    notes: list[str] = []

    # ---------------- grains: one sphere per body
    temps = _templates(d)
    grains = []          # (material, radius, position or None, velocity, omega, factory index)
    clumps = {}
    for p in d["particles"]:
        if p["template"] is None:
            r = p["radius"]
        else:
            t = temps[p["template"]]
            r = t.radii[0] if t.n_spheres == 1 else _equal_volume_radius(t.volume)
            if t.n_spheres > 1:
                clumps[t.name] = (t.n_spheres, r, t.volume)
        grains.append((p["material"], r, p["position"], p["velocity"], p["angular_velocity"], -1))
    for fi, f in enumerate(d["factories"]):
        t = temps[f["template"]]
        r = t.radii[0] if t.n_spheres == 1 else _equal_volume_radius(t.volume)
        if t.n_spheres > 1:
            clumps[t.name] = (t.n_spheres, r, t.volume)
        for _ in range(f["count"]):
            grains.append((f["material"], r, None, f["velocity"], [0.0, 0.0, 0.0], fi))
    if not grains:
        raise ExportError(f"{fname}: the scene has no particles")
    for name, (k, r, v) in clumps.items():
        notes.append(f"template {name!r} ({k}-sphere clump, volume {v:.6g} m3) exported as one "
                     f"sphere of equal volume, radius {r:.6g} m: LIGGGHTS-PUBLIC has no multi-sphere "
                     "clumps, so the comparison with ricedem is sphere vs clump")
    radii = np.array([g[1] for g in grains])

    # ---------------- atom types: particle materials first, then wall materials (separate types so
    # that a material used by both gets particle-particle and particle-wall coefficients of its own)
    mats = {m["name"]: m for m in d["materials"]}
    pmats = list(dict.fromkeys(g[0] for g in grains))
    wmats = list(dict.fromkeys(w["material"] for w in d["walls"]))
    types_ = [("p", m) for m in pmats] + [("w", m) for m in wmats]
    ptype = {m: i + 1 for i, m in enumerate(pmats)}
    wtype = {m: len(pmats) + i + 1 for i, m in enumerate(wmats)}
    nt = len(types_)
    inter = {tuple(sorted(it["pair"])): it for it in d["interactions"]}
    mean_r = {m: float(np.mean([g[1] for g in grains if g[0] == m])) for m in pmats}
    E = [mats[m]["E"] for _, m in types_]
    nu = [mats[m]["nu"] for _, m in types_]
    e_tab = np.full((nt, nt), 0.5)
    mu_tab = np.zeros((nt, nt))
    mur_tab = np.zeros((nt, nt))
    edem_a = flags.roll == ROLL_EDEM_A
    use_roll = flags.roll != ROLL_NONE
    coulomb = flags.cap
    for a, (ka, ma) in enumerate(types_):
        for b, (kb, mb) in enumerate(types_):
            if ka == "w" and kb == "w":
                continue                       # wall-wall: never evaluated
            it = inter.get(tuple(sorted((ma, mb))))
            if it is None:
                continue
            e_tab[a, b] = it["restitution"]
            mu_tab[a, b] = it["static_friction"] if coulomb else 1.0e4
            mr = it["rolling_friction"]
            if edem_a and rolling == "cdt":
                if ka == "p" and kb == "p":
                    ri, rj = mean_r[ma], mean_r[mb]
                    mr = mr * ri / (ri * rj / (ri + rj))    # = 2 mu_r for equal spheres
                # particle-wall: cdt's R* = R, the same torque as type A
            mur_tab[a, b] = mr if use_roll else 0.0
    if not coulomb:
        notes.append("coulomb_friction is off: exported as coefficientFriction 1e4 (no Coulomb cap)")
    if edem_a and rolling == "cdt":
        notes.append("rolling_friction (EDEM type A, mu_r |F_n| a_i) exported as LIGGGHTS cdt "
                     "(mu_r k_n delta R*): particle-particle coefficient x R_i/R* (= 2 for equal "
                     "spheres), particle-wall unchanged")
    if use_roll and rolling == "epsd2":
        notes.append("rolling friction exported as epsd2 (spring-dashpot, capped at mu_r |F_n| R*): "
                     "no ricedem counterpart; coefficients unchanged")

    # ---------------- walls
    meshes = {i: load_wall_mesh(w, fname, i) for i, w in enumerate(d["walls"]) if w["type"] == "mesh"}
    lo, hi = _domain(d, meshes, float(radii.max()))
    wtypes = wall_types([w["part"] for w in d["walls"]])
    walls_meta = []
    mesh_order = []       # scene wall index of each mesh in the one mesh wall/gran fix
    primitives = []
    for i, w in enumerate(d["walls"]):
        mot = w["motion"]
        moving = bool(mot) and ((mot["type"] == "rotate" and mot["rpm"] != 0.0)
                                or (mot["type"] == "translate" and any(v != 0 for v in mot["velocity"])))
        stats_part = wtypes[i] != OTHER
        if w["type"] == "mesh":
            m = meshes[i]
        elif w["type"] == "plane":
            ax = _axis_name(w["normal"])
            if ax and not moving and not stats_part:
                primitives.append((i, f"{ax}plane {_g(w['point']['xyz'.index(ax)])}"))
                m = None
            else:
                m = plane_mesh(w["point"], w["normal"], lo, hi, w["name"])
        else:
            ax = _axis_name(w["axis"])
            if ax and not moving and not stats_part and w["extent"] is None:
                o = [c for k, c in enumerate(w["point"]) if k != "xyz".index(ax)]
                primitives.append((i, f"{ax}cylinder {_g(w['radius'])} {_g(o[0])} {_g(o[1])}"))
                m = None
            else:
                a = np.asarray(w["axis"], float)
                if w["extent"] is not None:
                    z0, z1 = w["extent"]
                else:
                    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                        for z in (lo[2], hi[2])])
                    proj = (corners - np.asarray(w["point"])) @ a
                    span = proj.max() - proj.min()
                    z0, z1 = proj.min() + 1e-6 * span, proj.max() - 1e-6 * span
                m = cylinder_mesh(w["point"], a, w["radius"], z0, z1, mesh_segments,
                                  inside=w["side"] == "inside", name=w["name"],
                                  max_height=4 * float(radii.max()) * 4)
        entry = {"index": i, "name": w["name"], "part": w["part"], "type": w["type"],
                 "material": w["material"], "liggghts_type": wtype[w["material"]],
                 "motion": mot, "contact_type": ["pp", "pr", "ps", "other"][int(wtypes[i])]}
        if m is not None:
            stl = f"meshes/{_safe(w['name'])}.stl"
            m.to_stl(out / stl)
            entry.update({"liggghts": "mesh", "stl": stl, "mesh_index": len(mesh_order),
                          "fix": f"mesh_{_safe(w['name'])}", "n_triangles": m.n_faces})
            mesh_order.append(i)
        else:
            entry.update({"liggghts": "primitive", "fix": f"wall_{_safe(w['name'])}"})
        walls_meta.append(entry)
    prim_by_index = dict(primitives)

    stats = mill_statistics(d)
    obs_every = stats["sample_every"] if stats else 10
    ts_every = float(stats["params"]["timeseries_every"]) if stats else 0.005
    dump_every = max(1, int(obs_every))

    # ---------------- particles.data
    explicit = [(k, g) for k, g in enumerate(grains) if g[2] is not None]
    rho = {m: mats[m]["density"] for m in pmats}
    lines = [f"LIGGGHTS data file written by ricedem {_ricemill_version()} for scene {scene.name}", "",
             f"{len(explicit)} atoms", f"{nt} atom types", "",
             f"{_g(lo[0])} {_g(hi[0])} xlo xhi", f"{_g(lo[1])} {_g(hi[1])} ylo yhi",
             f"{_g(lo[2])} {_g(hi[2])} zlo zhi", ""]
    if explicit:
        lines += ["Atoms", ""]
        for n, (k, g) in enumerate(explicit, start=1):
            x, y, z = g[2]
            lines.append(f"{n} {ptype[g[0]]} {_g(2 * g[1])} {_g(rho[g[0]])} {_g(x)} {_g(y)} {_g(z)}")
        lines += ["", "Velocities", ""]
        for n, (k, g) in enumerate(explicit, start=1):
            lines.append(f"{n} " + " ".join(_g(v) for v in list(g[3]) + list(g[4])))
    (out / DATA_FILE).write_text("\n".join(lines) + "\n")

    # ---------------- the deck
    rf = f" rolling_friction {rolling}" if use_roll else ""
    attract = bool(sim["normal_attraction"])
    model = "model hertz tangential history" + rf
    model_kw = "" if attract else " limitForce on"      # model keywords: after the wall-style args
    if not attract:
        notes.append("normal_attraction = false exported as limitForce on: LIGGGHTS clips F_n >= 0 with "
                     "the usual damping, so its restitution falls below e (ricedem recalibrates the "
                     "damping to return e)")
    L = []
    add = L.append
    add(f"# in.ricemill -- LIGGGHTS(R)-PUBLIC 3.8 deck written by `ricedem export liggghts` "
        f"(ricemill {_ricemill_version()})")
    add(f"# scene: {fname}" + (f"  (fidelity {d.get('fidelity')})" if d.get("fidelity") else ""))
    add("# run:   mpirun -np N liggghts -in in.ricemill      (Debian binary; elsewhere lmp_auto / lmp_mpi)")
    add("# then:  ricedem analyze liggghts .")
    for nline in notes:
        add(f"# note:  {nline}")
    add("")
    add(f"variable dump_every index {dump_every}       # steps between contact + atom dumps (-var dump_every N)")
    add(f"variable thermo_every index {max(1, int(round(ts_every / dt)))}")
    add("")
    add("atom_style      granular")
    add("atom_modify     map array")
    add("boundary        f f f")
    add("newton          off")
    add("communicate     single vel yes")
    add("units           si")
    if min(E) < 5e6:
        add("soft_particles  yes               # a Young's modulus below 5e6 Pa")
    if max(E) > 1e9:
        add("hard_particles  yes               # a Young's modulus above 1e9 Pa")
    add(f"read_data       {DATA_FILE}")
    skin = sim["skin"] or 0.4 * float(radii.min())
    add(f"neighbor        {_g(skin)} bin")
    add("neigh_modify    delay 0")
    add("")
    add("# atom types: " + ", ".join(f"{k + 1} = {m} ({'grains' if t == 'p' else 'walls'})"
                                    for k, (t, m) in enumerate(types_)))
    add("fix m1 all property/global youngsModulus peratomtype " + " ".join(_g(x) for x in E))
    add("fix m2 all property/global poissonsRatio peratomtype " + " ".join(_g(x) for x in nu))
    add(f"fix m3 all property/global coefficientRestitution peratomtypepair {nt} "
        + " ".join(_g(x) for x in e_tab.ravel()))
    add(f"fix m4 all property/global coefficientFriction peratomtypepair {nt} "
        + " ".join(_g(x) for x in mu_tab.ravel()))
    if use_roll:
        add(f"fix m5 all property/global coefficientRollingFriction peratomtypepair {nt} "
            + " ".join(_g(x) for x in mur_tab.ravel()))
    add("")
    add(f"pair_style gran {model}{model_kw}")
    add("pair_coeff * *")
    add(f"timestep {_g(dt)}")
    g = np.asarray(sim["gravity"], float)
    gn = float(np.linalg.norm(g))
    if flags.grav and gn > 0:
        gv = g / gn
        add(f"fix gravi all gravity {_g(gn)} vector {_g(gv[0])} {_g(gv[1])} {_g(gv[2])}")
    add("")
    for wm in walls_meta:
        if wm["liggghts"] == "mesh":
            add(f"fix {wm['fix']} all mesh/surface file {wm['stl']} type {wm['liggghts_type']} "
                f"curvature_tolerant yes   # {wm['name']} (part {wm['part']})")
    if mesh_order:
        add(f"fix meshwalls all wall/gran {model} mesh n_meshes {len(mesh_order)} meshes "
            + " ".join(walls_meta[i]["fix"] for i in mesh_order) + model_kw)
    for wm in walls_meta:
        if wm["liggghts"] == "primitive":
            add(f"fix {wm['fix']} all wall/gran {model} primitive type {wm['liggghts_type']} "
                f"{prim_by_index[wm['index']]}{model_kw}   # {wm['name']} (part {wm['part']})")
    add("")
    # insertion
    fac_meta = []
    for fi, f in enumerate(d["factories"]):
        r = temps[f["template"]]
        rr = r.radii[0] if r.n_spheres == 1 else _equal_volume_radius(r.volume)
        reg = f["region"]
        if reg["type"] == "cylinder":
            (cx, cy), R = reg["center"], reg["radius"]
            add(f"region fac{fi} cylinder z {_g(cx)} {_g(cy)} {_g(R)} {_g(reg['z'][0])} {_g(reg['z'][1])} units box")
        else:
            a, b = reg["min"], reg["max"]
            add(f"region fac{fi} block {_g(a[0])} {_g(b[0])} {_g(a[1])} {_g(b[1])} {_g(a[2])} {_g(b[2])} units box")
        s0 = liggghts_seed(f["seed"] * 7)
        s1 = liggghts_seed(f["seed"] * 7 + 2000)
        s2 = liggghts_seed(f["seed"] * 7 + 4000)
        add(f"fix pts{fi} all particletemplate/sphere {s0} atom_type {ptype[f['material']]} "
            f"density constant {_g(rho[f['material']])} radius constant {_g(rr)}")
        add(f"fix pdd{fi} all particledistribution/discrete {s1} 1 pts{fi} 1.0")
        v = " ".join(_g(x) for x in f["velocity"])
        start_step = int(round(f["start"] / dt))
        already = _inside_region(reg, [g_[2] for _, g_ in explicit])
        if f["rate"] is None:
            # general fix-insert keywords (start, ntry_mc) before the insert/pack ones
            add(f"fix ins{fi} all insert/pack seed {s2} distributiontemplate pdd{fi} vel constant {v} "
                f"insert_every once overlapcheck yes all_in yes"
                + (f" start {start_step}" if start_step else "")
                + f" ntry_mc 100000 particles_in_region {f['count'] + already} region fac{fi}")
        else:
            every = max(1, int(round(0.005 / dt)))
            add(f"fix ins{fi} all insert/rate/region seed {s2} distributiontemplate pdd{fi} "
                f"nparticles {f['count']} particlerate {_g(f['rate'])} insert_every {every} "
                f"overlapcheck yes all_in yes vel constant {v}"
                + (f" start {start_step}" if start_step else "") + f" ntry_mc 100000 region fac{fi}")
        fac_meta.append({"index": fi, "count": f["count"], "radius": rr, "start_step": start_step})
    add("")
    add("fix integr all nve/sphere")
    add("")
    add("# contact data for the statistics (ricedem analyze liggghts): positions, velocities, ids,")
    add("# forces, overlaps of every particle-particle and particle-mesh contact")
    add("compute cpp all pair/gran/local pos vel id force delta")
    fmt19 = " ".join(["%.10g"] * 19)
    add('dump dpp all local ${dump_every} dump.pair c_cpp[' + "] c_cpp[".join(str(k) for k in range(1, 20)) + "]")
    add(f'dump_modify dpp format "{fmt19}"')
    if mesh_order:
        add("compute cpw all wall/gran/local pos vel id force delta")
        add('dump dpw all local ${dump_every} dump.wall c_cpw[' + "] c_cpw[".join(str(k) for k in range(1, 20)) + "]")
        add(f'dump_modify dpw format "{fmt19}"')
    add("dump datoms all custom ${dump_every} dump.atoms " + " ".join(ATOM_COLUMNS))
    add('dump_modify datoms format "%d %d ' + " ".join(["%.10g"] * (len(ATOM_COLUMNS) - 2)) + '"')
    add("")
    add("variable vmag atom sqrt(vx*vx+vy*vy+vz*vz)")
    add("compute vavg all reduce ave v_vmag")
    add("thermo_style    custom step atoms ke c_vavg cpu")
    add("thermo          ${thermo_every}")
    add("thermo_modify   lost ignore norm no")
    add("")
    # motions start at their own times: run in segments
    events = {}
    for wm in walls_meta:
        mot = wm["motion"]
        if not mot:
            continue
        if wm["liggghts"] != "mesh":
            raise ExportError(f"{fname}: walls[{wm['index']}]: a moving wall must be a mesh")  # never: moving -> mesh
        if mot["type"] == "rotate":
            if mot["rpm"] == 0:
                continue
            ax = np.asarray(mot["axis"], float) * (1.0 if mot["rpm"] > 0 else -1.0)
            period = 60.0 / abs(mot["rpm"])
            o = mot["point"]
            cmd = (f"fix move_{_safe(wm['name'])} all move/mesh mesh {wm['fix']} rotate origin "
                   f"{_g(o[0])} {_g(o[1])} {_g(o[2])} axis {_g(ax[0])} {_g(ax[1])} {_g(ax[2])} "
                   f"period {_g(period)}   # {mot['rpm']:g} rpm")
        else:
            v = mot["velocity"]
            if not any(v):
                continue
            cmd = (f"fix move_{_safe(wm['name'])} all move/mesh mesh {wm['fix']} linear "
                   f"{_g(v[0])} {_g(v[1])} {_g(v[2])}")
        step = min(n_steps, int(round(mot["start"] / dt)))
        events.setdefault(step, []).append(cmd)
    done = 0
    for step in sorted(events):
        if step > done:
            add(f"run {step - done}")
            done = step
        L.extend(events[step])
    if n_steps > done:
        add(f"run {n_steps - done}")
    (out / DECK_FILE).write_text("\n".join(L) + "\n")

    meta = {
        "format_version": FORMAT_VERSION, "ricemill_version": _ricemill_version(),
        "scene": scene.name, "scene_file": fname, "fidelity": d.get("fidelity"),
        "dt": dt, "steps": n_steps, "duration_s": n_steps * dt, "dump_every": dump_every,
        "timeseries_every_s": ts_every, "rolling_model": rolling if use_roll else None,
        "n_particles": len(grains), "n_explicit": len(explicit), "factories": fac_meta,
        "grain_radius_m": float(np.median(radii)),
        "grain_volume_m3": float(np.median(4.0 / 3.0 * np.pi * radii ** 3)),
        "grain_density_kg_m3": float(rho[pmats[0]]),
        "clumps_as_spheres": {k: {"n_spheres": v[0], "radius_m": v[1], "volume_m3": v[2]}
                              for k, v in clumps.items()},
        "atom_types": [{"type": k + 1, "role": "grains" if t == "p" else "walls", "material": m}
                       for k, (t, m) in enumerate(types_)],
        "walls": walls_meta, "mesh_order": mesh_order, "box": {"min": lo.tolist(), "max": hi.tolist()},
        "pair_columns": PAIR_COLUMNS, "wall_columns": WALL_COLUMNS, "atom_columns": ATOM_COLUMNS,
        "dumps": {"pair": "dump.pair", "wall": "dump.wall" if mesh_order else None, "atoms": "dump.atoms"},
        "statistics": stats, "notes": notes,
    }
    (out / META_FILE).write_text(json.dumps(meta, indent=2, default=json_default))
    (out / "README.md").write_text(_readme(scene, meta))
    return meta


def _inside_region(reg, positions) -> int:
    n = 0
    for p in positions:
        x, y, z = p
        if reg["type"] == "cylinder":
            cx, cy = reg["center"]
            if (x - cx) ** 2 + (y - cy) ** 2 <= reg["radius"] ** 2 and reg["z"][0] <= z <= reg["z"][1]:
                n += 1
        elif all(a <= c <= b for a, c, b in zip(reg["min"], p, reg["max"])):
            n += 1
    return n


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def _readme(scene, meta) -> str:
    lines = [f"# LIGGGHTS deck for scene `{scene.name}`", "",
             "Written by `ricedem export liggghts`. Run it (Debian's LIGGGHTS-PUBLIC 3.8: binary "
             "`liggghts`; a source build calls it `lmp_auto` or `lmp_mpi`):", "",
             "    mpirun -np N liggghts -in in.ricemill          # N MPI ranks; -var dump_every K to thin the dumps",
             "    ricedem analyze liggghts .                     # regions.csv, porosity.csv, ... summary.json", "",
             f"{meta['n_particles']} grains, dt = {meta['dt']:g} s, {meta['steps']} steps, dumps every "
             f"{meta['dump_every']} steps.", ""]
    lines += [f"* {n}" for n in meta["notes"]]
    return "\n".join(lines) + "\n"


__all__ = ["export_scene", "ExportError", "find_liggghts", "plane_mesh", "cylinder_mesh",
           "load_wall_mesh", "mill_statistics", "liggghts_seed"]
