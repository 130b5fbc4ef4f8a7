"""Scene files (TOML): loading, overrides and fidelity presets (here), the schema's readers
(schema.py) and the checks of each section (checks.py).

`load_scene(path_or_name, overrides=None, fidelity=None) -> Scene`. Every problem raises
`SceneError` whose message names the file, the key path and the reason.
"""
from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

from ..contact.effects import EFFECTS
from .checks import BUILTIN_DIR, validate
from .schema import Ctx, SceneError

__all__ = ["Scene", "SceneError", "load_scene", "builtin_scenes", "EFFECTS", "driven_walls"]


def driven_walls(scene_data: dict) -> list[dict]:
    """The rotating walls that a speed (--rpm, the mill's shaft) applies to: those whose motion
    says `driven = true`, or every rotating wall when none says so. The one place that decides
    it (the scene's set_rpm, the run summary's rpm, the mill observer's shaft)."""
    rot = [w for w in scene_data.get("walls", []) if (w.get("motion") or {}).get("type") == "rotate"]
    return [w for w in rot if w["motion"].get("driven")] or rot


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
    resolved = validate(data, Ctx(fname), path)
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
