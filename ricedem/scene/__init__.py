"""Scene files (TOML): loading, overrides, fidelity presets and validation.

`load_scene(path_or_name, overrides=None, fidelity=None) -> Scene`. Every problem raises
`SceneError` whose message names the file, the key path and the reason.
"""
from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

from ..contact import effects
from ..contact.effects import EFFECTS

__all__ = ["Scene", "SceneError", "load_scene", "builtin_scenes", "EFFECTS"]

BUILTIN_DIR = Path(__file__).with_name("builtin")


def driven_walls(scene_data: dict) -> list[dict]:
    """The rotating walls that a speed (--rpm, the mill's shaft) applies to: those whose motion
    says `driven = true`, or every rotating wall when none says so. The one place that decides
    it (the scene's set_rpm, the run summary's rpm, the mill observer's shaft)."""
    rot = [w for w in scene_data.get("walls", []) if (w.get("motion") or {}).get("type") == "rotate"]
    return [w for w in rot if w["motion"].get("driven")] or rot


class SceneError(ValueError):
    """A scene file or override is invalid; the message names file, key and reason."""


# ------------------------------------------------------------------ helpers
class _Ctx:
    def __init__(self, fname):
        self.fname = fname

    def err(self, key, msg):
        raise SceneError(f"{self.fname}: {key}: {msg}")


def _num(ctx, d, key, path, default=None, lo=None, hi=None, lo_open=False, hi_open=False,
         required=False):
    if key not in d:
        if required:
            ctx.err(f"{path}.{key}" if path else key, "missing (required)")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        ctx.err(f"{path}.{key}", f"must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        ctx.err(f"{path}.{key}", f"must be finite, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        ctx.err(f"{path}.{key}", f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        ctx.err(f"{path}.{key}", f"must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")
    return v


def _vec(ctx, d, key, path, n=3, default=None, required=False, unit=False):
    if key not in d:
        if required:
            ctx.err(f"{path}.{key}", "missing (required)")
        return default
    v = d[key]
    if (not isinstance(v, list) or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        ctx.err(f"{path}.{key}", f"must be a list of {n} numbers, got {v!r}")
    v = [float(x) for x in v]
    if unit:
        nn = math.sqrt(sum(x * x for x in v))
        if nn == 0:
            ctx.err(f"{path}.{key}", "must not be the zero vector")
        v = [x / nn for x in v]
    return v


def _str(ctx, d, key, path, default=None, required=False, choices=None):
    if key not in d:
        if required:
            ctx.err(f"{path}.{key}", "missing (required)")
        return default
    v = d[key]
    if not isinstance(v, str):
        ctx.err(f"{path}.{key}", f"must be a string, got {v!r}")
    if choices and v not in choices:
        ctx.err(f"{path}.{key}", f"must be one of {sorted(choices)}, got {v!r}")
    return v


def _bool(ctx, d, key, path, default=False):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, bool):
        ctx.err(f"{path}.{key}", f"must be true or false, got {v!r}")
    return v


def _keys(ctx, d, allowed, path):
    if not isinstance(d, dict):
        ctx.err(path, f"must be a table, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            ctx.err(f"{path}.{k}" if path else k,
                    f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _list_of_tables(ctx, data, key):
    v = data.get(key, [])
    if isinstance(v, dict):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        ctx.err(key, "must be an array of tables ([[%s]])" % key)
    return v


# ------------------------------------------------------------------ overrides
def _parse_value(text: str):
    try:
        return tomllib.loads("v = " + text)["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict, keypath: str, value, fname="<scene>"):
    """Set `keypath` (dots; list items by index or by their `name`) to `value` in place."""
    parts = [p for p in keypath.split(".") if p != ""]
    if not parts:
        raise SceneError(f"{fname}: --set {keypath!r}: empty key path")
    node = data
    for n, p in enumerate(parts[:-1]):
        nxt_is_new = False
        if isinstance(node, list):
            node = _list_item(node, p, keypath, fname)
            continue
        if not isinstance(node, dict):
            raise SceneError(f"{fname}: --set {keypath}: {'.'.join(parts[:n])} is not a table")
        if p not in node:
            node[p] = {}
            nxt_is_new = True
        node = node[p]
        del nxt_is_new
    last = parts[-1]
    if isinstance(node, list):
        idx = _list_index(node, last, keypath, fname)
        node[idx] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise SceneError(f"{fname}: --set {keypath}: parent is not a table")


def _list_index(lst, p, keypath, fname):
    if p.lstrip("-").isdigit():
        i = int(p)
        if not -len(lst) <= i < len(lst):
            raise SceneError(f"{fname}: --set {keypath}: index {i} out of range (0..{len(lst) - 1})")
        return i
    for i, item in enumerate(lst):
        if isinstance(item, dict) and item.get("name") == p:
            return i
    names = [it.get("name") for it in lst if isinstance(it, dict) and "name" in it]
    raise SceneError(f"{fname}: --set {keypath}: no list item named {p!r} (names: {names})")


def _list_item(lst, p, keypath, fname):
    return lst[_list_index(lst, p, keypath, fname)]


# ------------------------------------------------------------------ scene
class Scene:
    """A validated scene. `data` is the resolved plain dict; `dir` resolves relative files."""

    def __init__(self, data: dict, path: Path | None, name: str):
        self.data = data
        self.path = path
        self.dir = path.parent if path is not None else Path.cwd()
        self.name = name

    @property
    def fname(self) -> str:
        return str(self.path) if self.path else self.name

    def set_rpm(self, rpm: float) -> int:
        """Set motion.rpm on the driven rotating walls (`driven_walls`); returns how many."""
        targets = driven_walls(self.data)
        for w in targets:
            w["motion"]["rpm"] = float(rpm)
        return len(targets)

    def to_json(self) -> str:
        return json.dumps(self.data, indent=2, default=str)

    def fingerprint(self) -> str:
        """Hash of everything a run of this scene depends on: the resolved scene and the
        content of the files it names (initial state, wall meshes)."""
        import hashlib
        h = hashlib.sha256(self.to_json().encode())
        files = [self.data["simulation"].get("initial_state")]
        files += [w.get("file") for w in self.data["walls"]]
        for f in files:
            if f and Path(f).is_file():
                h.update(Path(f).read_bytes())
        return h.hexdigest()[:16]

    def copy(self) -> "Scene":
        return Scene(copy.deepcopy(self.data), self.path, self.name)


# what a fidelity preset's numbers are for (`[fidelity.NAME] purpose = ...`), written to summary.json
# as `fidelity_purpose` so that a consumer can tell a prediction from a pipeline check:
# "reference" (the scene as the source describes it), "numbers" (documented close to the reference),
# "trends" (documented far from it: shows how results move, not their size), "wiring-check"
# (proves that a pipeline runs end to end; its numbers mean nothing)
# (`accuracy = "..."` beside it: how far the preset is from the reference, in words, as measured)
PRESET_PURPOSES = ("reference", "numbers", "trends", "wiring-check")


def builtin_scenes() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def load_scene(path_or_name, overrides: dict | None = None, fidelity: str | None = None) -> Scene:
    p = Path(str(path_or_name))
    if p.suffix.lower() != ".toml" and not p.exists():
        cand = BUILTIN_DIR / f"{path_or_name}.toml"
        if cand.exists():
            p = cand
        else:
            raise SceneError(f"{path_or_name}: no such scene file or built-in scene "
                             f"(built-ins: {', '.join(builtin_scenes()) or 'none'})")
    if not p.exists():
        raise SceneError(f"{p}: file not found")
    try:
        raw = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SceneError(f"{p}: not a text file") from None
    return scene_from_dict(raw, path=p.resolve(), overrides=overrides, fidelity=fidelity)


def scene_from_dict(raw: dict, path: Path | None = None, name: str = "<scene>",
                    overrides: dict | None = None, fidelity: str | None = None) -> Scene:
    fname = str(path) if path else name
    data = copy.deepcopy(raw)
    presets = data.pop("fidelity", {}) or {}
    if not isinstance(presets, dict):
        raise SceneError(f"{fname}: fidelity: must be a table of presets")
    # `[fidelity] default = "NAME"`: the preset used when none is asked for
    default = presets.pop("default", None)
    if default is not None and (not isinstance(default, str) or default not in presets):
        raise SceneError(f"{fname}: fidelity.default: must name one of the presets "
                         f"{sorted(presets) or '(none defined)'}, got {default!r}")
    if fidelity is None:
        fidelity = default
    if fidelity is not None:
        if fidelity not in presets:
            raise SceneError(f"{fname}: --fidelity {fidelity!r}: scene defines "
                             f"{sorted(presets) or 'no presets'}")
        preset = dict(presets[fidelity])
        purpose = preset.pop("purpose", None)
        accuracy = preset.pop("accuracy", None)
        if accuracy is not None and not isinstance(accuracy, str):
            raise SceneError(f"{fname}: fidelity.{fidelity}.accuracy: must be a text, got {accuracy!r}")
        if purpose is not None and purpose not in PRESET_PURPOSES:
            raise SceneError(f"{fname}: fidelity.{fidelity}.purpose: must be one of "
                             f"{', '.join(PRESET_PURPOSES)}, got {purpose!r}")
        for k, v in _flatten(preset).items():
            apply_override(data, k, v, fname)
    else:
        purpose = accuracy = None
    for k, v in (overrides or {}).items():
        apply_override(data, k, _parse_value(v) if isinstance(v, str) else v, fname)
    resolved = _validate(data, _Ctx(fname), path)
    resolved["fidelity_presets"] = sorted(presets)
    resolved["fidelity"] = fidelity
    resolved["fidelity_purpose"] = purpose
    resolved["fidelity_accuracy"] = accuracy
    return Scene(resolved, path, path.stem if path else name)


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and "." not in k:
            out.update(_flatten(v, key))
        else:
            out[key] = v
    return out


_SIM_KEYS = {"dt", "duration", "gravity", "effects", "domain", "skin", "dt_max_fraction",
             "force_dt", "seed", "max_overlap_fraction", "on_leave", "normal_attraction",
             "checkpoint_every", "description", "initial_state", "sort_every"}
_TOP_KEYS = {"simulation", "materials", "interactions", "templates", "particles", "factories",
             "walls", "observers", "output", "description", "name"}


def _check_observer_params(ctx: _Ctx, p: str, factory: str, params: dict, data: dict) -> None:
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


def _validate(data: dict, ctx: _Ctx, path: Path | None) -> dict:
    """The resolved scene: every section checked (one function per section below)."""
    _keys(ctx, data, _TOP_KEYS, "")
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
    _keys(ctx, sim_in, _SIM_KEYS, "simulation")
    sim = {}
    sim["dt"] = _num(ctx, sim_in, "dt", "simulation", required=True, lo=0, lo_open=True)
    sim["duration"] = _num(ctx, sim_in, "duration", "simulation", default=0.0, lo=0)
    sim["gravity"] = _vec(ctx, sim_in, "gravity", "simulation", default=[0.0, 0.0, -9.81])
    eff = sim_in.get("effects", list(effects.DEFAULT))
    why = effects.check(eff)
    if why:
        ctx.err("simulation.effects", why)
    sim["effects"] = list(dict.fromkeys(eff))
    dom = sim_in.get("domain")
    if dom is not None:
        _keys(ctx, dom, {"min", "max"}, "simulation.domain")
        lo = _vec(ctx, dom, "min", "simulation.domain", required=True)
        hi = _vec(ctx, dom, "max", "simulation.domain", required=True)
        if any(a >= b for a, b in zip(lo, hi)):
            ctx.err("simulation.domain", f"min must be below max, got {lo} / {hi}")
        dom = {"min": lo, "max": hi}
    sim["domain"] = dom
    sim["skin"] = _num(ctx, sim_in, "skin", "simulation", default=None, lo=0, lo_open=True)
    sim["dt_max_fraction"] = _num(ctx, sim_in, "dt_max_fraction", "simulation", default=0.35,
                                  lo=0, lo_open=True, hi=1.0)
    sim["force_dt"] = _bool(ctx, sim_in, "force_dt", "simulation")
    sim["seed"] = int(_num(ctx, sim_in, "seed", "simulation", default=1))
    sim["max_overlap_fraction"] = _num(ctx, sim_in, "max_overlap_fraction", "simulation",
                                       default=0.6, lo=0, lo_open=True, hi=1.95)
    sim["on_leave"] = _str(ctx, sim_in, "on_leave", "simulation", default="stop",
                           choices={"stop", "remove"})
    sim["normal_attraction"] = _bool(ctx, sim_in, "normal_attraction", "simulation", True)
    sim["checkpoint_every"] = _num(ctx, sim_in, "checkpoint_every", "simulation", default=0.0, lo=0)
    # reorder bodies in memory by cell every this many steps (0 = never), as LAMMPS' atom sort
    srt = _num(ctx, sim_in, "sort_every", "simulation", default=0, lo=0)
    if srt != int(srt):
        ctx.err("simulation.sort_every", f"must be a whole number of steps, got {srt!r}")
    sim["sort_every"] = int(srt)
    sim["description"] = sim_in.get("description", "")
    # a saved body state (`ricedem save-state`) to start from instead of the factories' fill;
    # relative to the scene file. Checked against the scene when the simulation is built.
    # relative names not found next to the scene are looked up among the built-in scenes' files,
    # so a copy of a built-in scene keeps working in the user's folder.
    ist = _str(ctx, sim_in, "initial_state", "simulation", default=None)
    if ist is not None:
        ip = ((path.parent if path else Path.cwd()) / ist).resolve()
        if not ip.is_file() and not Path(ist).is_absolute() and (BUILTIN_DIR / ist).is_file():
            ip = (BUILTIN_DIR / ist).resolve()
        if not ip.is_file():
            ctx.err("simulation.initial_state", f"{ip}: file not found (write one with "
                    "`ricedem save-state RUN_DIR --out FILE`, or remove the key)")
        ist = str(ip)
    sim["initial_state"] = ist

    return sim


def _materials(ctx, data):
    mats = []
    names = {}
    for i, m in enumerate(_list_of_tables(ctx, data, "materials")):
        p = f"materials[{i}]"
        _keys(ctx, m, {"name", "density", "shear_modulus", "youngs_modulus", "poisson"}, p)
        name = _str(ctx, m, "name", p, required=True)
        if name in names:
            ctx.err(f"{p}.name", f"duplicate material {name!r}")
        nu = _num(ctx, m, "poisson", p, required=True, lo=-0.99, hi=0.5, hi_open=True)
        G = _num(ctx, m, "shear_modulus", p, lo=0, lo_open=True)
        E = _num(ctx, m, "youngs_modulus", p, lo=0, lo_open=True)
        if G is None and E is None:
            ctx.err(p, "needs shear_modulus or youngs_modulus")
        if G is not None and E is not None and abs(E - 2 * G * (1 + nu)) > 1e-6 * E:
            ctx.err(p, f"youngs_modulus {E:g} and shear_modulus {G:g} disagree with poisson {nu:g} "
                       "(E = 2 G (1 + nu)); give one of them")
        if G is None:
            G = E / (2 * (1 + nu))
        if E is None:
            E = 2 * G * (1 + nu)
        rho = _num(ctx, m, "density", p, default=None, lo=0, lo_open=True)
        names[name] = i
        mats.append({"name": name, "density": rho, "G": G, "E": E, "nu": nu})
    if not mats:
        ctx.err("materials", "at least one [[materials]] entry is needed")

    return mats, names


def _interactions(ctx, data, sim, names):
    inters = []
    seen = set()
    for i, it in enumerate(_list_of_tables(ctx, data, "interactions")):
        p = f"interactions[{i}]"
        _keys(ctx, it, {"pair", "restitution", "static_friction", "rolling_friction"}, p)
        pair = it.get("pair")
        if not isinstance(pair, list) or len(pair) != 2:
            ctx.err(f"{p}.pair", f"must be two material names, got {pair!r}")
        a, b = _mat_ref(ctx, names, pair[0], f"{p}.pair"), _mat_ref(ctx, names, pair[1], f"{p}.pair")
        key = tuple(sorted((a, b)))
        if key in seen:
            ctx.err(f"{p}.pair", f"duplicate interaction {list(key)}")
        seen.add(key)
        e = _num(ctx, it, "restitution", p, required=True)
        if not (0.0 < e <= 1.0):
            ctx.err(f"{p}.restitution", f"must be in (0, 1], got {e:g}")
        if not sim["normal_attraction"] and e < 0.14:
            ctx.err(f"{p}.restitution", f"{e:g} is below 0.14, the lowest a Hertz dashpot "
                    "without attraction can return; set simulation.normal_attraction = true")
        inters.append({"pair": [a, b], "restitution": e,
                       "static_friction": _num(ctx, it, "static_friction", p, default=0.0, lo=0),
                       "rolling_friction": _num(ctx, it, "rolling_friction", p, default=0.0, lo=0)})

    return inters, seen


def _templates(ctx, data):
    temps = []
    tnames = set()
    for i, t in enumerate(_list_of_tables(ctx, data, "templates")):
        p = f"templates[{i}]"
        name = _str(ctx, t, "name", p, required=True)
        if name in tnames:
            ctx.err(f"{p}.name", f"duplicate template {name!r}")
        tnames.add(name)
        kind = _str(ctx, t, "type", p, required=True, choices={"sphere", "ellipsoid", "spheres"})
        if kind == "sphere":
            _keys(ctx, t, {"name", "type", "radius"}, p)
            temps.append({"name": name, "type": kind,
                          "radius": _num(ctx, t, "radius", p, required=True, lo=0, lo_open=True)})
        elif kind == "ellipsoid":
            _keys(ctx, t, {"name", "type", "long", "short", "n_spheres"}, p)
            L = _num(ctx, t, "long", p, required=True, lo=0, lo_open=True)
            Sx = _num(ctx, t, "short", p, required=True, lo=0, lo_open=True)
            if Sx > L:
                ctx.err(f"{p}.short", f"must not exceed long ({Sx:g} > {L:g})")
            n = _num(ctx, t, "n_spheres", p, default=5, lo=1, hi=64)
            if n != int(n):
                ctx.err(f"{p}.n_spheres", "must be an integer")
            temps.append({"name": name, "type": kind, "long": L, "short": Sx, "n_spheres": int(n)})
        else:
            _keys(ctx, t, {"name", "type", "spheres"}, p)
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
        _keys(ctx, pin, {"file"}, "particles")
        pfile = str((base / pin["file"]).resolve())
        parts = _read_particle_csv(ctx, pfile, names)
    else:
        for i, pt in enumerate(_list_of_tables(ctx, data, "particles")):
            p = f"particles[{i}]"
            _keys(ctx, pt, {"material", "radius", "template", "position", "velocity",
                            "angular_velocity", "orientation"}, p)
            mat = _mat_ref(ctx, names, pt.get("material"), f"{p}.material")
            if mats[names[mat]]["density"] is None:
                ctx.err(f"materials[{names[mat]}].density", f"needed: particles use material {mat!r}")
            if ("radius" in pt) == ("template" in pt):
                ctx.err(p, "give either radius (a sphere) or template")
            rad = _num(ctx, pt, "radius", p, lo=0, lo_open=True)
            tm = _tmpl_ref(ctx, tnames, pt["template"], f"{p}.template") if "template" in pt else None
            q = _vec(ctx, pt, "orientation", p, n=4, default=[1.0, 0.0, 0.0, 0.0], unit=True)
            parts.append({"material": mat, "radius": rad, "template": tm,
                          "position": _vec(ctx, pt, "position", p, required=True),
                          "velocity": _vec(ctx, pt, "velocity", p, default=[0.0, 0.0, 0.0]),
                          "angular_velocity": _vec(ctx, pt, "angular_velocity", p, default=[0.0, 0.0, 0.0]),
                          "orientation": q})

    return parts, pfile


def _factories(ctx, data, mats, names, tnames):
    facts = []
    for i, f in enumerate(_list_of_tables(ctx, data, "factories")):
        p = f"factories[{i}]"
        _keys(ctx, f, {"name", "template", "material", "count", "region", "rate", "start",
                       "velocity", "seed", "max_tries"}, p)
        mat = _mat_ref(ctx, names, f.get("material"), f"{p}.material")
        if mats[names[mat]]["density"] is None:
            ctx.err(f"materials[{names[mat]}].density", f"needed: factory uses material {mat!r}")
        cnt = _num(ctx, f, "count", p, required=True, lo=0)
        if cnt != int(cnt):
            ctx.err(f"{p}.count", "must be an integer")
        reg = f.get("region")
        if not isinstance(reg, dict):
            ctx.err(f"{p}.region", "missing: a table {type=\"cylinder\"|\"box\", ...}")
        rt = _str(ctx, reg, "type", f"{p}.region", required=True, choices={"cylinder", "box"})
        if rt == "cylinder":
            _keys(ctx, reg, {"type", "center", "radius", "z"}, f"{p}.region")
            region = {"type": rt, "center": _vec(ctx, reg, "center", f"{p}.region", n=2, required=True),
                      "radius": _num(ctx, reg, "radius", f"{p}.region", required=True, lo=0, lo_open=True),
                      "z": _vec(ctx, reg, "z", f"{p}.region", n=2, required=True)}
            if region["z"][0] >= region["z"][1]:
                ctx.err(f"{p}.region.z", "must be [z_low, z_high] with z_low < z_high")
        else:
            _keys(ctx, reg, {"type", "min", "max"}, f"{p}.region")
            region = {"type": rt, "min": _vec(ctx, reg, "min", f"{p}.region", required=True),
                      "max": _vec(ctx, reg, "max", f"{p}.region", required=True)}
            if any(a >= b for a, b in zip(region["min"], region["max"])):
                ctx.err(f"{p}.region", "min must be below max")
        facts.append({"name": f.get("name", f"factory{i}"),
                      "template": _tmpl_ref(ctx, tnames, f.get("template"), f"{p}.template"),
                      "material": mat, "count": int(cnt), "region": region,
                      "rate": _num(ctx, f, "rate", p, default=None, lo=0, lo_open=True),
                      "start": _num(ctx, f, "start", p, default=0.0, lo=0),
                      "velocity": _vec(ctx, f, "velocity", p, default=[0.0, 0.0, 0.0]),
                      "seed": int(_num(ctx, f, "seed", p, default=1000 + i)),
                      "max_tries": int(_num(ctx, f, "max_tries", p, default=200, lo=1))})

    return facts


def _walls(ctx, data, base, names):
    walls = []
    wnames = set()
    for i, w in enumerate(_list_of_tables(ctx, data, "walls")):
        p = f"walls[{i}]"
        typ = _str(ctx, w, "type", p, required=True, choices={"plane", "cylinder", "mesh"})
        common = {"type", "name", "part", "material", "motion"}
        extra = {"plane": {"point", "normal"},
                 "cylinder": {"point", "axis", "radius", "side", "extent"},
                 "mesh": {"file", "builder", "params", "scale"}}[typ]
        _keys(ctx, w, common | extra, p)
        name = _str(ctx, w, "name", p, default=f"{typ}{i}")
        if name in wnames:
            ctx.err(f"{p}.name", f"duplicate wall name {name!r}")
        wnames.add(name)
        ww = {"type": typ, "name": name, "part": _str(ctx, w, "part", p, default=name),
              "material": _mat_ref(ctx, names, w.get("material"), f"{p}.material")}
        if typ == "plane":
            ww["point"] = _vec(ctx, w, "point", p, required=True)
            ww["normal"] = _vec(ctx, w, "normal", p, required=True, unit=True)
        elif typ == "cylinder":
            ww["point"] = _vec(ctx, w, "point", p, default=[0.0, 0.0, 0.0])
            ww["axis"] = _vec(ctx, w, "axis", p, default=[0.0, 0.0, 1.0], unit=True)
            ww["radius"] = _num(ctx, w, "radius", p, required=True, lo=0, lo_open=True)
            ww["side"] = _str(ctx, w, "side", p, default="inside", choices={"inside", "outside"})
            ext = _vec(ctx, w, "extent", p, n=2, default=None)
            if ext is not None and ext[0] >= ext[1]:
                ctx.err(f"{p}.extent", "must be [low, high] with low < high")
            ww["extent"] = ext
        else:
            if ("file" in w) == ("builder" in w):
                ctx.err(p, "a mesh wall needs exactly one of file = \"x.stl\" or builder = \"module:function\"")
            if "file" in w:
                fp = (base / _str(ctx, w, "file", p)).resolve()
                if not fp.exists():
                    ctx.err(f"{p}.file", f"{fp} not found")
                ww["file"] = str(fp)
            else:
                b = _str(ctx, w, "builder", p)
                if ":" not in b:
                    ctx.err(f"{p}.builder", f"must be 'module:function', got {b!r}")
                ww["builder"] = b
                prm = w.get("params", {})
                if not isinstance(prm, dict):
                    ctx.err(f"{p}.params", "must be a table")
                ww["params"] = prm
            ww["scale"] = _num(ctx, w, "scale", p, default=1.0, lo=0, lo_open=True)
        ww["motion"] = _motion_entry(ctx, w.get("motion"), p)
        walls.append(ww)

    return walls


def _motion_entry(ctx, mot, p):
    """A wall's motion table (rotate or translate), or None."""
    if mot is not None:
        pm = f"{p}.motion"
        mt = _str(ctx, mot, "type", pm, required=True, choices={"rotate", "translate"})
        if mt == "rotate":
            _keys(ctx, mot, {"type", "axis", "point", "rpm", "start", "driven"}, pm)
            mot = {"type": mt, "axis": _vec(ctx, mot, "axis", pm, default=[0.0, 0.0, 1.0], unit=True),
                   "point": _vec(ctx, mot, "point", pm, default=[0.0, 0.0, 0.0]),
                   "rpm": _num(ctx, mot, "rpm", pm, required=True),
                   "start": _num(ctx, mot, "start", pm, default=0.0, lo=0),
                   "driven": _bool(ctx, mot, "driven", pm, False)}
        else:
            _keys(ctx, mot, {"type", "velocity", "start"}, pm)
            mot = {"type": mt, "velocity": _vec(ctx, mot, "velocity", pm, required=True),
                   "start": _num(ctx, mot, "start", pm, default=0.0, lo=0)}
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
    for i, o in enumerate(_list_of_tables(ctx, data, "observers")):
        p = f"observers[{i}]"
        _keys(ctx, o, {"factory", "sample_every", "params", "name"}, p)
        fac = _str(ctx, o, "factory", p, required=True)
        if ":" not in fac:
            ctx.err(f"{p}.factory", f"must be 'module:function', got {fac!r}")
        se = _num(ctx, o, "sample_every", p, default=10, lo=1)
        prm = o.get("params", {})
        if not isinstance(prm, dict):
            ctx.err(f"{p}.params", "must be a table")
        obs.append({"factory": fac, "sample_every": int(se), "params": prm,
                    "name": o.get("name", fac)})
        _check_observer_params(ctx, p, fac, prm, data)

    return obs


def _output(ctx, data):
    out_in = data.get("output", {})
    _keys(ctx, out_in, {"vtk_every", "progress_every", "timeseries_every"}, "output")
    return {"vtk_every": _num(ctx, out_in, "vtk_every", "output", default=0.0, lo=0),
            "timeseries_every": _num(ctx, out_in, "timeseries_every", "output", default=0.0, lo=0)}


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
