"""The checks of each section of a scene ([simulation], [[materials]], [[interactions]],
[[templates]], [[particles]], [[factories]], [[walls]], [[observers]], [output]): `validate`
turns the raw tables into the resolved scene."""
from __future__ import annotations

import copy
from pathlib import Path

from ..contact import effects
from .schema import (SIM_KEYS, TOP_KEYS, Ctx, SceneError, check_keys, read_bool, read_num, read_str,
                     read_tables, read_vec)

BUILTIN_DIR = Path(__file__).with_name("builtin")


def _check_observer_params(ctx: Ctx, p: str, factory: str, params: dict, data: dict) -> None:
    """A built-in observer's parameters are checked as the scene loads (its module's
    ``check_params``), so that a wrong value fails in a line before any state is loaded.
    Factories from outside ricedem are not imported here."""
    from ..plugins import PluginError, builtin_hook
    try:
        check = builtin_hook(factory, "check_params", f"{p}.factory")
    except PluginError as exc:
        raise SceneError(f"{ctx.fname}: {exc}") from None
    if check is None:
        return
    for key, msg in check(params, data):
        ctx.err(f"{p}.params.{key}", msg)


def validate(data: dict, ctx: Ctx, path: Path | None) -> dict:
    """The resolved scene: every section checked (one function per section below)."""
    check_keys(ctx, data, TOP_KEYS, "")
    sim = _simulation(ctx, data, path)
    mats, names = _materials(ctx, data)
    inters, seen = _interactions(ctx, data, sim, names)
    temps, tnames = _templates(ctx, data)
    base = path.parent if path else Path.cwd()
    parts, pfile = _particles(ctx, data, base, mats, names, tnames)
    facts = _factories(ctx, data, mats, names, tnames)
    walls = _walls(ctx, data, base, names)
    _check_pairs(ctx, parts, facts, walls, seen)
    obs = _observers(ctx, data)
    output = _output(ctx, data)
    if not parts and not facts:
        ctx.err("particles", "the scene has no particles ([[particles]] or [[factories]])")

    res = {"simulation": sim, "materials": mats, "interactions": inters, "templates": temps,
           "particles": parts, "particles_file": pfile, "factories": facts, "walls": walls,
           "observers": obs, "output": output}
    # free text, passed through
    for k in ("description", "name"):
        if k in data:
            res[k] = copy.deepcopy(data[k])
    return res


def _mat_ref(ctx, names, v, p):
    if not isinstance(v, str) or v not in names:
        ctx.err(p, f"unknown material {v!r} (defined: {', '.join(names)})")
    return v


def _tmpl_ref(ctx, tnames, v, p):
    if v not in tnames:
        ctx.err(p, f"unknown template {v!r} (defined: {', '.join(sorted(tnames)) or 'none'})")
    return v


def _simulation(ctx, data, path):
    sim_in = data.get("simulation", {})
    check_keys(ctx, sim_in, SIM_KEYS, "simulation")
    sim = {}
    sim["dt"] = read_num(ctx, sim_in, "dt", "simulation", required=True, lo=0, lo_open=True)
    sim["duration"] = read_num(ctx, sim_in, "duration", "simulation", default=0.0, lo=0)
    sim["gravity"] = read_vec(ctx, sim_in, "gravity", "simulation", default=[0.0, 0.0, -9.81])
    eff = sim_in.get("effects", list(effects.DEFAULT))
    why = effects.check(eff)
    if why:
        ctx.err("simulation.effects", why)
    sim["effects"] = list(dict.fromkeys(eff))
    dom = sim_in.get("domain")
    if dom is not None:
        check_keys(ctx, dom, {"min", "max"}, "simulation.domain")
        lo = read_vec(ctx, dom, "min", "simulation.domain", required=True)
        hi = read_vec(ctx, dom, "max", "simulation.domain", required=True)
        if any(a >= b for a, b in zip(lo, hi)):
            ctx.err("simulation.domain", f"min must be below max, got {lo} / {hi}")
        dom = {"min": lo, "max": hi}
    sim["domain"] = dom
    sim["skin"] = read_num(ctx, sim_in, "skin", "simulation", default=None, lo=0, lo_open=True)
    sim["dt_max_fraction"] = read_num(ctx, sim_in, "dt_max_fraction", "simulation", default=0.35,
                                  lo=0, lo_open=True, hi=1.0)
    sim["force_dt"] = read_bool(ctx, sim_in, "force_dt", "simulation")
    sim["seed"] = int(read_num(ctx, sim_in, "seed", "simulation", default=1))
    sim["max_overlap_fraction"] = read_num(ctx, sim_in, "max_overlap_fraction", "simulation",
                                       default=0.6, lo=0, lo_open=True, hi=1.95)
    sim["on_leave"] = read_str(ctx, sim_in, "on_leave", "simulation", default="stop",
                           choices={"stop", "remove"})
    sim["normal_attraction"] = read_bool(ctx, sim_in, "normal_attraction", "simulation", True)
    sim["checkpoint_every"] = read_num(ctx, sim_in, "checkpoint_every", "simulation", default=0.0, lo=0)
    # reorder bodies in memory by cell every this many steps (0 = never), as LAMMPS' atom sort
    srt = read_num(ctx, sim_in, "sort_every", "simulation", default=0, lo=0)
    if srt != int(srt):
        ctx.err("simulation.sort_every", f"must be a whole number of steps, got {srt!r}")
    sim["sort_every"] = int(srt)
    sim["description"] = sim_in.get("description", "")
    # a saved body state (`ricedem save-state`) to start from instead of the factories' fill;
    # relative to the scene file. Checked against the scene when the simulation is built.
    # relative names not found next to the scene are looked up among the built-in scenes' files,
    # so a copy of a built-in scene keeps working in the user's folder.
    ist = read_str(ctx, sim_in, "initial_state", "simulation", default=None)
    if ist is not None:
        ip = ((path.parent if path else Path.cwd()) / ist).resolve()
        if not ip.is_file() and not Path(ist).is_absolute() and (BUILTIN_DIR / ist).is_file():
            ip = (BUILTIN_DIR / ist).resolve()
        if not ip.is_file():
            ctx.err("simulation.initial_state", f"{ip}: file not found (write one with "
                    "`ricedem save-state RUN_DIR --out FILE`, or remove the key)")
        ist = str(ip)
    sim["initial_state"] = ist
    # what to do with saved grains that the scene's mesh walls cut ("stop": the overlap guard
    # stops the run; "relocate": they start again from their factory's region, ricedem.engine.fit)
    sim["initial_state_fit"] = read_str(ctx, sim_in, "initial_state_fit", "simulation", default="stop",
                                        choices=("stop", "relocate"))

    return sim


def _materials(ctx, data):
    mats = []
    names = {}
    for i, m in enumerate(read_tables(ctx, data, "materials")):
        p = f"materials[{i}]"
        check_keys(ctx, m, {"name", "density", "shear_modulus", "youngs_modulus", "poisson"}, p)
        name = read_str(ctx, m, "name", p, required=True)
        if name in names:
            ctx.err(f"{p}.name", f"duplicate material {name!r}")
        nu = read_num(ctx, m, "poisson", p, required=True, lo=-0.99, hi=0.5, hi_open=True)
        G = read_num(ctx, m, "shear_modulus", p, lo=0, lo_open=True)
        E = read_num(ctx, m, "youngs_modulus", p, lo=0, lo_open=True)
        if G is None and E is None:
            ctx.err(p, "needs shear_modulus or youngs_modulus")
        if G is not None and E is not None and abs(E - 2 * G * (1 + nu)) > 1e-6 * E:
            ctx.err(p, f"youngs_modulus {E:g} and shear_modulus {G:g} disagree with poisson {nu:g} "
                       "(E = 2 G (1 + nu)); give one of them")
        if G is None:
            G = E / (2 * (1 + nu))
        if E is None:
            E = 2 * G * (1 + nu)
        rho = read_num(ctx, m, "density", p, default=None, lo=0, lo_open=True)
        names[name] = i
        mats.append({"name": name, "density": rho, "G": G, "E": E, "nu": nu})
    if not mats:
        ctx.err("materials", "at least one [[materials]] entry is needed")

    return mats, names


def _interactions(ctx, data, sim, names):
    inters = []
    seen = set()
    for i, it in enumerate(read_tables(ctx, data, "interactions")):
        p = f"interactions[{i}]"
        check_keys(ctx, it, {"pair", "restitution", "static_friction", "rolling_friction"}, p)
        pair = it.get("pair")
        if not isinstance(pair, list) or len(pair) != 2:
            ctx.err(f"{p}.pair", f"must be two material names, got {pair!r}")
        a, b = _mat_ref(ctx, names, pair[0], f"{p}.pair"), _mat_ref(ctx, names, pair[1], f"{p}.pair")
        key = tuple(sorted((a, b)))
        if key in seen:
            ctx.err(f"{p}.pair", f"duplicate interaction {list(key)}")
        seen.add(key)
        e = read_num(ctx, it, "restitution", p, required=True)
        if not (0.0 < e <= 1.0):
            ctx.err(f"{p}.restitution", f"must be in (0, 1], got {e:g}")
        if not sim["normal_attraction"] and e < 0.14:
            ctx.err(f"{p}.restitution", f"{e:g} is below 0.14, the lowest a Hertz dashpot "
                    "without attraction can return; set simulation.normal_attraction = true")
        inters.append({"pair": [a, b], "restitution": e,
                       "static_friction": read_num(ctx, it, "static_friction", p, default=0.0, lo=0),
                       "rolling_friction": read_num(ctx, it, "rolling_friction", p, default=0.0, lo=0)})

    return inters, seen


def _templates(ctx, data):
    temps = []
    tnames = set()
    for i, t in enumerate(read_tables(ctx, data, "templates")):
        p = f"templates[{i}]"
        name = read_str(ctx, t, "name", p, required=True)
        if name in tnames:
            ctx.err(f"{p}.name", f"duplicate template {name!r}")
        tnames.add(name)
        kind = read_str(ctx, t, "type", p, required=True, choices={"sphere", "ellipsoid", "spheres"})
        if kind == "sphere":
            check_keys(ctx, t, {"name", "type", "radius"}, p)
            temps.append({"name": name, "type": kind,
                          "radius": read_num(ctx, t, "radius", p, required=True, lo=0, lo_open=True)})
        elif kind == "ellipsoid":
            check_keys(ctx, t, {"name", "type", "long", "short", "n_spheres"}, p)
            L = read_num(ctx, t, "long", p, required=True, lo=0, lo_open=True)
            Sx = read_num(ctx, t, "short", p, required=True, lo=0, lo_open=True)
            if Sx > L:
                ctx.err(f"{p}.short", f"must not exceed long ({Sx:g} > {L:g})")
            n = read_num(ctx, t, "n_spheres", p, default=5, lo=1, hi=64)
            if n != int(n):
                ctx.err(f"{p}.n_spheres", "must be an integer")
            temps.append({"name": name, "type": kind, "long": L, "short": Sx, "n_spheres": int(n)})
        else:
            check_keys(ctx, t, {"name", "type", "spheres"}, p)
            sp = t.get("spheres")
            if (not isinstance(sp, list) or not sp
                    or not all(isinstance(s, list) and len(s) == 4 for s in sp)):
                ctx.err(f"{p}.spheres", "must be a list of [x, y, z, r]")
            for s in sp:
                if not all(isinstance(x, (int, float)) for x in s) or s[3] <= 0:
                    ctx.err(f"{p}.spheres", f"bad sphere {s!r} (radius must be > 0)")
            temps.append({"name": name, "type": kind, "spheres": [[float(x) for x in s] for s in sp]})

    return temps, tnames


def _particles(ctx, data, base, mats, names, tnames):
    # explicit particles
    parts = []
    pin = data.get("particles", [])
    pfile = None
    if isinstance(pin, dict) and "file" in pin:
        check_keys(ctx, pin, {"file"}, "particles")
        pfile = str((base / pin["file"]).resolve())
        parts = _read_particle_csv(ctx, pfile, names)
    else:
        for i, pt in enumerate(read_tables(ctx, data, "particles")):
            p = f"particles[{i}]"
            check_keys(ctx, pt, {"material", "radius", "template", "position", "velocity",
                            "angular_velocity", "orientation"}, p)
            mat = _mat_ref(ctx, names, pt.get("material"), f"{p}.material")
            if mats[names[mat]]["density"] is None:
                ctx.err(f"materials[{names[mat]}].density", f"needed: particles use material {mat!r}")
            if ("radius" in pt) == ("template" in pt):
                ctx.err(p, "give either radius (a sphere) or template")
            rad = read_num(ctx, pt, "radius", p, lo=0, lo_open=True)
            tm = _tmpl_ref(ctx, tnames, pt["template"], f"{p}.template") if "template" in pt else None
            q = read_vec(ctx, pt, "orientation", p, n=4, default=[1.0, 0.0, 0.0, 0.0], unit=True)
            parts.append({"material": mat, "radius": rad, "template": tm,
                          "position": read_vec(ctx, pt, "position", p, required=True),
                          "velocity": read_vec(ctx, pt, "velocity", p, default=[0.0, 0.0, 0.0]),
                          "angular_velocity": read_vec(ctx, pt, "angular_velocity", p, default=[0.0, 0.0, 0.0]),
                          "orientation": q})

    return parts, pfile


def _factories(ctx, data, mats, names, tnames):
    facts = []
    for i, f in enumerate(read_tables(ctx, data, "factories")):
        p = f"factories[{i}]"
        check_keys(ctx, f, {"name", "template", "material", "count", "region", "rate", "start",
                       "velocity", "seed", "max_tries"}, p)
        mat = _mat_ref(ctx, names, f.get("material"), f"{p}.material")
        if mats[names[mat]]["density"] is None:
            ctx.err(f"materials[{names[mat]}].density", f"needed: factory uses material {mat!r}")
        cnt = read_num(ctx, f, "count", p, required=True, lo=0)
        if cnt != int(cnt):
            ctx.err(f"{p}.count", "must be an integer")
        reg = f.get("region")
        if not isinstance(reg, dict):
            ctx.err(f"{p}.region", "missing: a table {type=\"cylinder\"|\"box\", ...}")
        rt = read_str(ctx, reg, "type", f"{p}.region", required=True, choices={"cylinder", "box"})
        if rt == "cylinder":
            check_keys(ctx, reg, {"type", "center", "radius", "z"}, f"{p}.region")
            region = {"type": rt, "center": read_vec(ctx, reg, "center", f"{p}.region", n=2, required=True),
                      "radius": read_num(ctx, reg, "radius", f"{p}.region", required=True, lo=0, lo_open=True),
                      "z": read_vec(ctx, reg, "z", f"{p}.region", n=2, required=True)}
            if region["z"][0] >= region["z"][1]:
                ctx.err(f"{p}.region.z", "must be [z_low, z_high] with z_low < z_high")
        else:
            check_keys(ctx, reg, {"type", "min", "max"}, f"{p}.region")
            region = {"type": rt, "min": read_vec(ctx, reg, "min", f"{p}.region", required=True),
                      "max": read_vec(ctx, reg, "max", f"{p}.region", required=True)}
            if any(a >= b for a, b in zip(region["min"], region["max"])):
                ctx.err(f"{p}.region", "min must be below max")
        facts.append({"name": f.get("name", f"factory{i}"),
                      "template": _tmpl_ref(ctx, tnames, f.get("template"), f"{p}.template"),
                      "material": mat, "count": int(cnt), "region": region,
                      "rate": read_num(ctx, f, "rate", p, default=None, lo=0, lo_open=True),
                      "start": read_num(ctx, f, "start", p, default=0.0, lo=0),
                      "velocity": read_vec(ctx, f, "velocity", p, default=[0.0, 0.0, 0.0]),
                      "seed": int(read_num(ctx, f, "seed", p, default=1000 + i)),
                      "max_tries": int(read_num(ctx, f, "max_tries", p, default=200, lo=1))})

    return facts


def _walls(ctx, data, base, names):
    walls = []
    wnames = set()
    for i, w in enumerate(read_tables(ctx, data, "walls")):
        p = f"walls[{i}]"
        typ = read_str(ctx, w, "type", p, required=True, choices={"plane", "cylinder", "mesh"})
        common = {"type", "name", "part", "material", "motion"}
        extra = {"plane": {"point", "normal"},
                 "cylinder": {"point", "axis", "radius", "side", "extent"},
                 "mesh": {"file", "builder", "params", "scale"}}[typ]
        check_keys(ctx, w, common | extra, p)
        name = read_str(ctx, w, "name", p, default=f"{typ}{i}")
        if name in wnames:
            ctx.err(f"{p}.name", f"duplicate wall name {name!r}")
        wnames.add(name)
        ww = {"type": typ, "name": name, "part": read_str(ctx, w, "part", p, default=name),
              "material": _mat_ref(ctx, names, w.get("material"), f"{p}.material")}
        if typ == "plane":
            ww["point"] = read_vec(ctx, w, "point", p, required=True)
            ww["normal"] = read_vec(ctx, w, "normal", p, required=True, unit=True)
        elif typ == "cylinder":
            ww["point"] = read_vec(ctx, w, "point", p, default=[0.0, 0.0, 0.0])
            ww["axis"] = read_vec(ctx, w, "axis", p, default=[0.0, 0.0, 1.0], unit=True)
            ww["radius"] = read_num(ctx, w, "radius", p, required=True, lo=0, lo_open=True)
            ww["side"] = read_str(ctx, w, "side", p, default="inside", choices={"inside", "outside"})
            ext = read_vec(ctx, w, "extent", p, n=2, default=None)
            if ext is not None and ext[0] >= ext[1]:
                ctx.err(f"{p}.extent", "must be [low, high] with low < high")
            ww["extent"] = ext
        else:
            if ("file" in w) == ("builder" in w):
                ctx.err(p, "a mesh wall needs exactly one of file = \"x.stl\" or builder = \"module:function\"")
            if "file" in w:
                fp = (base / read_str(ctx, w, "file", p)).resolve()
                if not fp.exists():
                    ctx.err(f"{p}.file", f"{fp} not found")
                ww["file"] = str(fp)
            else:
                b = read_str(ctx, w, "builder", p)
                if ":" not in b:
                    ctx.err(f"{p}.builder", f"must be 'module:function', got {b!r}")
                ww["builder"] = b
                prm = w.get("params", {})
                if not isinstance(prm, dict):
                    ctx.err(f"{p}.params", "must be a table")
                ww["params"] = prm
            ww["scale"] = read_num(ctx, w, "scale", p, default=1.0, lo=0, lo_open=True)
        ww["motion"] = _motion_entry(ctx, w.get("motion"), p)
        walls.append(ww)

    return walls


def _motion_entry(ctx, mot, p):
    """A wall's motion table (rotate or translate), or None."""
    if mot is not None:
        pm = f"{p}.motion"
        mt = read_str(ctx, mot, "type", pm, required=True, choices={"rotate", "translate"})
        if mt == "rotate":
            check_keys(ctx, mot, {"type", "axis", "point", "rpm", "start", "driven"}, pm)
            mot = {"type": mt, "axis": read_vec(ctx, mot, "axis", pm, default=[0.0, 0.0, 1.0], unit=True),
                   "point": read_vec(ctx, mot, "point", pm, default=[0.0, 0.0, 0.0]),
                   "rpm": read_num(ctx, mot, "rpm", pm, required=True),
                   "start": read_num(ctx, mot, "start", pm, default=0.0, lo=0),
                   "driven": read_bool(ctx, mot, "driven", pm, False)}
        else:
            check_keys(ctx, mot, {"type", "velocity", "start"}, pm)
            mot = {"type": mt, "velocity": read_vec(ctx, mot, "velocity", pm, required=True),
                   "start": read_num(ctx, mot, "start", pm, default=0.0, lo=0)}
    return mot


def _check_pairs(ctx, parts, facts, walls, seen):
    """Every particle material must have an interaction with everything it can touch."""
    pmats = {pp["material"] for pp in parts} | {f["material"] for f in facts}
    others = pmats | {w["material"] for w in walls}
    for a in sorted(pmats):
        for b in sorted(others):
            if tuple(sorted((a, b))) not in seen:
                what = "particles" if b in pmats else "walls"
                ctx.err("interactions", f"no entry for pair [{a!r}, {b!r}] ({a} particles can touch "
                        f"{b} {what}); add [[interactions]] pair = [\"{a}\", \"{b}\"]")


def _observers(ctx, data):
    obs = []
    for i, o in enumerate(read_tables(ctx, data, "observers")):
        p = f"observers[{i}]"
        check_keys(ctx, o, {"factory", "sample_every", "params", "name"}, p)
        fac = read_str(ctx, o, "factory", p, required=True)
        if ":" not in fac:
            ctx.err(f"{p}.factory", f"must be 'module:function', got {fac!r}")
        se = read_num(ctx, o, "sample_every", p, default=10, lo=1)
        prm = o.get("params", {})
        if not isinstance(prm, dict):
            ctx.err(f"{p}.params", "must be a table")
        obs.append({"factory": fac, "sample_every": int(se), "params": prm,
                    "name": o.get("name", fac)})
        _check_observer_params(ctx, p, fac, prm, data)

    return obs


def _output(ctx, data):
    out_in = data.get("output", {})
    check_keys(ctx, out_in, {"vtk_every", "progress_every", "timeseries_every"}, "output")
    return {"vtk_every": read_num(ctx, out_in, "vtk_every", "output", default=0.0, lo=0),
            "timeseries_every": read_num(ctx, out_in, "timeseries_every", "output", default=0.0, lo=0)}


def _read_particle_csv(ctx, fname, names):
    import csv
    need = ["id", "material", "radius", "x", "y", "z", "vx", "vy", "vz"]
    out = []
    try:
        with open(fname, newline="") as fh:
            rd = csv.DictReader(fh)
            if rd.fieldnames is None or any(c not in rd.fieldnames for c in need):
                ctx.err("particles.file", f"{fname}: needs columns {','.join(need)}")
            for n, row in enumerate(rd, start=2):
                try:
                    mat = row["material"]
                    if mat not in names:
                        ctx.err("particles.file", f"{fname} line {n}: unknown material {mat!r}")
                    r = float(row["radius"])
                    if not r > 0:
                        ctx.err("particles.file", f"{fname} line {n}: radius must be > 0")
                    out.append({"material": mat, "radius": r, "template": None,
                                "position": [float(row["x"]), float(row["y"]), float(row["z"])],
                                "velocity": [float(row["vx"]), float(row["vy"]), float(row["vz"])],
                                "angular_velocity": [0.0, 0.0, 0.0],
                                "orientation": [1.0, 0.0, 0.0, 0.0]})
                except ValueError as exc:
                    if isinstance(exc, SceneError):
                        raise
                    ctx.err("particles.file", f"{fname} line {n}: {exc}")
    except OSError as exc:
        ctx.err("particles.file", f"cannot read {fname}: {exc.strerror}")
    return out
