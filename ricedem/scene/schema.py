"""The scene schema's readers: each takes a key of a table, checks its type and range and
raises `SceneError` naming the file, the key path and the reason (`Ctx.err`)."""
from __future__ import annotations

import math


class SceneError(ValueError):
    """A scene file or override is invalid; the message names file, key and reason."""


class Ctx:
    def __init__(self, fname):
        self.fname = fname

    def err(self, key, msg):
        raise SceneError(f"{self.fname}: {key}: {msg}")


def read_num(ctx, d, key, path, default=None, lo=None, hi=None, lo_open=False, hi_open=False,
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


def read_vec(ctx, d, key, path, n=3, default=None, required=False, unit=False):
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


def read_str(ctx, d, key, path, default=None, required=False, choices=None):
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


def read_bool(ctx, d, key, path, default=False):
    if key not in d:
        return default
    v = d[key]
    if not isinstance(v, bool):
        ctx.err(f"{path}.{key}", f"must be true or false, got {v!r}")
    return v


def check_keys(ctx, d, allowed, path):
    if not isinstance(d, dict):
        ctx.err(path, f"must be a table, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            ctx.err(f"{path}.{k}" if path else k,
                    f"unknown key (allowed: {', '.join(sorted(allowed))})")


def read_tables(ctx, data, key):
    v = data.get(key, [])
    if isinstance(v, dict):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        ctx.err(key, "must be an array of tables ([[%s]])" % key)
    return v


# ------------------------------------------------------------------ overrides


SIM_KEYS = {"dt", "duration", "gravity", "effects", "domain", "skin", "dt_max_fraction",
             "force_dt", "seed", "max_overlap_fraction", "on_leave", "normal_attraction",
             "checkpoint_every", "description", "initial_state", "initial_state_fit", "sort_every"}
TOP_KEYS = {"simulation", "materials", "interactions", "templates", "particles", "factories",
             "walls", "observers", "output", "description", "name"}
