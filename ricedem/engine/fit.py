"""Fit a saved state to a changed mill: move the grains that its mesh walls now cut.

A warm start from a state saved with other walls (a longer housing, other ribs, a plate over
the outlet) puts some grains inside a solid part or across a thin wall, and the overlap guard
stops the run at its first steps. With ``simulation.initial_state_fit = "relocate"`` every
grain that has a sphere inside a closed mesh (generalised winding number over its triangles)
or overlapping a mesh by more than ``LIMIT`` of its radius is taken out and placed again, at
rest, at a free place in the region of the factory it came from, as the fill would have put
it. The run's summary records how many (``initial_state.relocated``); the charge keeps its
count, and the run must then reach its own steady state (the mill observer decides where
averaging starts).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .domain import free_places, put_bodies
from .kernels import closest_on_triangle

LIMIT = 0.5      # overlap / radius beyond which a saved grain counts as cut by a wall


@njit(parallel=True, cache=True)
def mesh_conflicts(spos, srad, use, tri_v, tri_wall, closed, ovl, inside):
    """ovl[s]: deepest overlap / radius of sphere s with any triangle; inside[s]: 1 if its
    centre is inside a closed mesh (winding number > 1/2). Only spheres with use[s]."""
    S = spos.shape[0]
    T = tri_v.shape[0]
    W = closed.shape[0]
    for s in prange(S):
        if not use[s]:
            continue
        px = spos[s, 0]
        py = spos[s, 1]
        pz = spos[s, 2]
        r = srad[s]
        wind = np.zeros(W)
        best = 0.0
        for t in range(T):
            qx, qy, qz, _f = closest_on_triangle(px, py, pz, tri_v[t, 0, 0], tri_v[t, 0, 1], tri_v[t, 0, 2],
                                                 tri_v[t, 1, 0], tri_v[t, 1, 1], tri_v[t, 1, 2],
                                                 tri_v[t, 2, 0], tri_v[t, 2, 1], tri_v[t, 2, 2])
            d = math.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
            o = (r - d) / r
            if o > best:
                best = o
            w = tri_wall[t]
            if closed[w]:
                # solid angle of the triangle seen from p (Van Oosterom & Strackee 1983)
                ax = tri_v[t, 0, 0] - px
                ay = tri_v[t, 0, 1] - py
                az = tri_v[t, 0, 2] - pz
                bx = tri_v[t, 1, 0] - px
                by = tri_v[t, 1, 1] - py
                bz = tri_v[t, 1, 2] - pz
                cx = tri_v[t, 2, 0] - px
                cy = tri_v[t, 2, 1] - py
                cz = tri_v[t, 2, 2] - pz
                la = math.sqrt(ax * ax + ay * ay + az * az)
                lb = math.sqrt(bx * bx + by * by + bz * bz)
                lc = math.sqrt(cx * cx + cy * cy + cz * cz)
                det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
                den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
                       + (ax * cx + ay * cy + az * cz) * lb + (bx * cx + by * cy + bz * cz) * la)
                wind[w] += 2.0 * math.atan2(det, den)
        ovl[s] = best
        hit = 0
        for w in range(W):
            if closed[w] and abs(wind[w]) > 2.0 * math.pi:
                hit = 1
        inside[s] = hit
    return 0


def closed_walls(st) -> np.ndarray:
    """Per wall: True for a mesh whose every edge is shared by exactly two of its triangles."""
    W = len(st.wall_type)
    out = np.zeros(W, np.bool_)
    for w in range(W):
        f = st.tri_vid[st.tri_wall == w]
        if not len(f):
            continue
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, n = np.unique(e, axis=0, return_counts=True)
        out[w] = bool(np.all(n == 2))
    return out


def cut_bodies(st) -> np.ndarray:
    """Slots of the active bodies that the mesh walls cut (inside a closed mesh, or a sphere
    overlapping a mesh by more than LIMIT of its radius)."""
    if not len(st.tri_v):
        return np.zeros(0, np.int64)
    use = st.active[st.sbody]
    ovl = np.zeros(st.S)
    inside = np.zeros(st.S, np.int8)
    mesh_conflicts(st.spos, st.srad, use, st.tri_v, st.tri_wall, closed_walls(st), ovl, inside)
    bad = use & ((ovl > LIMIT) | (inside != 0))
    return np.unique(st.sbody[bad])


def relocate(st, slots, d: dict, templates: dict, fname: str, tries: int = 5) -> int:
    """Place the bodies `slots` again at rest in their factories' regions, where no wall cuts
    them either (up to `tries` rounds); returns how many were moved."""
    from ..scene import SceneError
    slots = np.asarray(slots, np.int64)
    todo = slots
    for k in range(tries):
        if not len(todo):
            return int(len(slots))
        _place(st, todo, d, templates, fname, k)
        todo = np.intersect1d(cut_bodies(st), todo)
    raise SceneError(f"{fname}: simulation.initial_state_fit: {len(todo)} grains still cut by the walls "
                     f"after {tries} placements in their factory's region; move the region clear of the walls")


def _place(st, slots, d: dict, templates: dict, fname: str, round_: int) -> None:
    from ..scene import SceneError
    st.active[slots] = False
    for fi in np.unique(st.bfactory[slots]):
        if fi < 0:
            raise SceneError(f"{fname}: simulation.initial_state_fit: {len(slots)} grains are cut by "
                             "the walls but come from no factory, so there is no region to move them to")
        f = d["factories"][fi]
        ids = slots[st.bfactory[slots] == fi]
        t = templates[st.template_keys[st.btemplate[ids[0]]]]
        rng = np.random.default_rng([d["simulation"]["seed"], f["seed"], 7919, round_])
        cen, qs = free_places(st, f, t, len(ids), rng)
        if len(cen) < len(ids):
            raise SceneError(f"{fname}: simulation.initial_state_fit: only {len(cen)} of the {len(ids)} "
                             f"grains cut by the walls fit into factories[{fi}]'s region; enlarge it")
        put_bodies(st, ids, cen, qs, 0.0)
