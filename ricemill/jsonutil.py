"""``json.dumps(..., default=json_default)`` for the numpy values results carry."""
from __future__ import annotations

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
