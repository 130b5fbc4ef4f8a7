"""Contact types of the seed's section 5: pp, pr, ps.

* ``pp``  particle-particle (the other body is a grain),
* ``pr``  particle-roller shaft: walls whose *part* is ``shaft``, ``ribs`` or
  ``screw``,
* ``ps``  particle-screen: walls whose part is ``screen``,
* anything else (hopper, housings, outlet, lids) is ``other`` and enters no
  statistic of the seed.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

PP, PR, PS, OTHER = 0, 1, 2, 3
TYPE_NAMES = ("pp", "pr", "ps")  # the three the seed reports, in CSV order
N_TYPES = 3

ROLLER_PARTS = frozenset({"shaft", "ribs", "rib", "screw"})
SCREEN_PARTS = frozenset({"screen"})


def wall_types(parts: Sequence[str]) -> np.ndarray:
    """Contact type for each wall, from the wall's part name.

    >>> wall_types(["shaft", "ribs", "screw", "screen", "hopper"]).tolist()
    [1, 1, 1, 2, 3]
    """
    out = np.full(len(parts), OTHER, dtype=np.int64)
    for i, p in enumerate(parts):
        name = (p or "").strip().lower()
        if name in ROLLER_PARTS:
            out[i] = PR
        elif name in SCREEN_PARTS:
            out[i] = PS
    return out


def classify(body_j: np.ndarray, wall: np.ndarray, types_of_walls: np.ndarray) -> np.ndarray:
    """Type of each contact.

    ``body_j >= 0`` marks a grain-grain contact (pp).  Otherwise ``wall`` is
    the wall index and ``types_of_walls[wall]`` (from :func:`wall_types`)
    gives pr / ps / other.  A contact with neither a grain partner nor a
    valid wall index is an error: the contact sample is inconsistent.
    """
    body_j = np.asarray(body_j, dtype=np.int64)
    wall = np.asarray(wall, dtype=np.int64)
    if body_j.shape != wall.shape:
        raise ValueError(f"classify: body_j {body_j.shape} and wall {wall.shape} differ in shape")
    types_of_walls = np.asarray(types_of_walls, dtype=np.int64)
    out = np.full(body_j.shape, PP, dtype=np.int64)
    is_wall = body_j < 0
    w = wall[is_wall]
    if w.size and (w.min() < 0 or w.max() >= len(types_of_walls)):
        raise ValueError(
            f"classify: wall index out of range [0, {len(types_of_walls)}) "
            f"for a contact without a grain partner (got {w.min()}..{w.max()})"
        )
    out[is_wall] = types_of_walls[w]
    return out
