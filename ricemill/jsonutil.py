"""``json.dumps(..., default=json_default)`` for the numpy values results carry."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def json_default(o):
    """numpy scalars as Python numbers, arrays as lists, paths as text; anything else is an error."""
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_jsonable(o, hook=None):
    """A copy of `o` that plain `json.dumps` writes: dict keys as text, tuples and arrays as
    lists, numpy numbers as Python numbers, non-finite floats as None (JSON has no NaN).
    `hook(o)` may convert an object first (it returns `o` itself when it does not apply)."""
    if hook is not None:
        o = hook(o)
    if isinstance(o, dict):
        return {str(k): to_jsonable(v, hook) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v, hook) for v in o]
    if isinstance(o, np.ndarray):
        return [to_jsonable(v, hook) for v in o.tolist()]
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        v = float(o)
        return v if math.isfinite(v) else None
    return o
