"""Walls: building them from the scene, moving them each step, and how far they moved.

Planes and cylinders are 10 geometry numbers each (`wall_geo`); meshes are triangles
(`tri_v`, `tri_n`) with their wall index. Moving walls are re-placed from their rest
geometry (`wall_geo0`, `tri_v0`) at every step by their motion (rotate about an axis at rpm,
or translate), so round-off never accumulates. Works on an `EngineState`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import TriMesh, rotation_matrix
from ..plugins import PluginError, load_callable
from ..scene import SceneError
from . import neighbors as NB
from .kernels.common import W_CYL, W_MESH, W_PLANE
from .skin import FRAME_WIDTH

W_TYPES = {"plane": W_PLANE, "cylinder": W_CYL, "mesh": W_MESH}
_ZERO3 = np.zeros(3)      # shared constants of update_walls: never written to
_EYE3 = np.eye(3)


@dataclass
class WallInfo:
    index: int
    name: str
    part: str
    type: str
    material: str


def build_walls(st, walls: list[dict], fname: str, midx: dict) -> None:
    """Fill the wall and triangle arrays of `st` from the scene's [[walls]] and place them at t = 0."""
    st.W = len(walls)
    W = max(st.W, 1)
    st.walls = []
    st.wall_type = np.zeros(W, np.int64)
    st.wall_mat = np.zeros(W, np.int64)
    st.wall_geo0 = np.zeros((W, 10))
    st.wall_geo = np.zeros((W, 10))
    st.wall_vel = np.zeros((W, 3))
    st.wall_om = np.zeros((W, 3))
    st.wall_pt = np.zeros((W, 3))
    st.meshes = {}
    tri_v, tri_vid, tri_wall = [], [], []
    st.tri_offset = np.zeros(W + 1, np.int64)
    voff = 0
    ntri = 0
    st.wall_rmax = np.zeros(W)   # max distance of the wall's vertices from its rotation axis
    for i, w in enumerate(walls):
        st.walls.append(WallInfo(i, w["name"], w["part"], w["type"], w["material"]))
        st.wall_type[i] = W_TYPES[w["type"]]
        st.wall_mat[i] = midx[w["material"]]
        g = st.wall_geo0[i]
        if w["type"] == "plane":
            g[0:3] = w["point"]
            g[3:6] = w["normal"]
        elif w["type"] == "cylinder":
            g[0:3] = w["point"]
            g[3:6] = w["axis"]
            g[6] = w["radius"]
            g[7] = 1.0 if w["side"] == "inside" else -1.0
            ext = w["extent"] or [-1e300, 1e300]
            g[8], g[9] = ext
        st.tri_offset[i] = ntri
        if w["type"] == "mesh":
            mesh = load_wall_mesh(w, fname, i)
            st.meshes[i] = mesh
            tri_v.append(mesh.vertices[mesh.faces])
            tri_vid.append(mesh.faces + voff)
            tri_wall.append(np.full(mesh.n_faces, i, np.int64))
            voff += len(mesh.vertices)
            ntri += mesh.n_faces
        mot = w["motion"]
        if mot and mot["type"] == "rotate" and w["type"] == "mesh":
            a = np.asarray(mot["axis"])
            rel = st.meshes[i].vertices - np.asarray(mot["point"])
            rel -= np.outer(rel @ a, a)
            st.wall_rmax[i] = float(np.sqrt((rel ** 2).sum(1)).max())
    st.tri_offset[st.W:] = ntri
    st.T = ntri
    if ntri:
        st.tri_v0 = np.ascontiguousarray(np.concatenate(tri_v))
        st.tri_vid = np.ascontiguousarray(np.concatenate(tri_vid))
        st.tri_wall = np.concatenate(tri_wall)
    else:
        st.tri_v0 = np.zeros((0, 3, 3))
        st.tri_vid = np.zeros((0, 3), np.int64)
        st.tri_wall = np.zeros(0, np.int64)
    st.tri_v = st.tri_v0.copy()
    n0 = np.cross(st.tri_v0[:, 1] - st.tri_v0[:, 0], st.tri_v0[:, 2] - st.tri_v0[:, 0])
    ln = np.linalg.norm(n0, axis=1)
    ln[ln == 0] = 1.0
    st.tri_n0 = np.ascontiguousarray(n0 / ln[:, None])
    st.tri_n = st.tri_n0.copy()
    st.mesh_placed = False
    moving = np.array([bool(w["motion"]) for w in walls] + [False], bool)
    st.tri_moving = np.nonzero(moving[st.tri_wall])[0].astype(np.int64)
    st.tri_static = np.nonzero(~moving[st.tri_wall])[0].astype(np.int64)
    st.static_bins = None
    st.reference_bins = None
    st.moving_idx = [i for i, w in enumerate(walls) if w["motion"]]
    st.tri_wear = np.zeros(ntri)
    st.has_mesh = ntri > 0
    st.analytic_walls = np.array([i for i in range(st.W) if st.wall_type[i] != W_MESH], np.int64)
    st.moving_walls = any(w["motion"] for w in walls)
    # angle of each rotating wall at its motion start (rad); a warm start sets it so that the
    # rotor stays where the saved state had it relative to the grains
    st.wall_phase = np.zeros(W)
    st.wall_state = np.zeros((W, 4))
    st.wall_state_ref = np.zeros((W, 4))
    st.motion_cache = {}
    update_walls(st, walls, 0.0)
    st.wall_state_ref[:] = st.wall_state


def _motion(st, i: int, mot: dict):
    """Constants of wall i's motion, cached per wall and rebuilt whenever the scene's motion
    entry changes (a caller may change rpm or start between steps)."""
    if mot["type"] == "rotate":
        key = ("rotate", mot["rpm"], mot["start"], tuple(mot["axis"]), tuple(mot["point"]))
    else:
        key = ("translate", tuple(mot["velocity"]), mot["start"])
    c = st.motion_cache.get(i)
    if c is not None and c[0] == key:
        return c[1]
    if key[0] == "rotate":
        ax = np.asarray(mot["axis"], float)
        om = mot["rpm"] * 2 * math.pi / 60.0
        u = ax / np.linalg.norm(ax)
        val = (True, float(mot["start"]), om, om * ax, (float(u[0]), float(u[1]), float(u[2])),
               np.asarray(mot["point"], float), None)
    else:
        val = (False, float(mot["start"]), 0.0, None, None, np.zeros(3),
               np.asarray(mot["velocity"], float))
    st.motion_cache[i] = (key, val)
    return val


def update_walls(st, walls: list[dict], t: float, only_moving: bool = False) -> None:
    """Place every wall at time t and set its surface velocity (`only_moving`: the walls with a
    motion only; the others stay where the last full update put them). Runs every step, so the
    per-wall Python work is kept small (`_motion` caches the constants)."""
    if not only_moving:
        st.wall_state[:] = 0.0
    for i in (st.moving_idx if only_moving else range(len(walls))):
        w = walls[i]
        mot = w["motion"]
        R = None
        off = _ZERO3
        c = _ZERO3
        if mot:
            rot, start, om, omvec, u, c, vel = _motion(st, i, mot)
            tau = t - start if t > start else 0.0
            if rot:
                ang = om * tau + st.wall_phase[i]
                st.wall_state[i, 0] = ang
                st.wall_om[i] = omvec if t >= start else 0.0
                st.wall_pt[i] = c
                if ang != 0.0:
                    R = rotation_matrix(u, ang)
                st.wall_vel[i] = 0.0
            else:
                off = vel * tau
                st.wall_state[i, 1:] = off
                st.wall_vel[i] = vel if t >= start else 0.0
                st.wall_om[i] = 0.0
        else:
            st.wall_vel[i] = 0.0
            st.wall_om[i] = 0.0
        typ = w["type"]
        if typ == "plane" or typ == "cylinder":
            g0 = st.wall_geo0[i]
            g = st.wall_geo[i]
            g[:] = g0
            if R is not None:
                g[0:3] = R @ (g0[0:3] - c) + c
                g[3:6] = R @ g0[3:6]
            g[0:3] += off
        elif typ == "mesh" and (mot or not st.mesh_placed):
            NB.move_mesh(st.tri_v0, st.tri_n0, int(st.tri_offset[i]), int(st.tri_offset[i + 1]),
                         _EYE3 if R is None else R, c, off, st.tri_v, st.tri_n)
    st.mesh_placed = True


def _disp(st, i: int, diag: float) -> float:
    if st.wall_type[i] == W_MESH:
        s, ref = st.wall_state[i].tolist(), st.wall_state_ref[i].tolist()
        da = abs(s[0] - ref[0])
        dm = 2.0 * st.wall_rmax[i] * math.sin(min(da, math.pi) / 2.0)
        return dm + math.dist(s[1:], ref[1:])
    g, r = st.wall_geo[i].tolist(), st.wall_geo_ref[i].tolist()
    return math.dist(g[0:3], r[0:3]) + math.dist(g[3:6], r[3:6]) * diag


def wall_disp(st, meshes: bool = True) -> float:
    """Largest displacement of any wall point since the last list build (`meshes=False`: of
    the moving planes and cylinders only)."""
    m = 0.0
    diag = math.dist(st.hi, st.lo)
    for i in st.moving_idx:          # static walls do not move between updates
        if meshes or st.wall_type[i] != W_MESH:
            m = max(m, _disp(st, i, diag))
    return m


def mesh_frames(st, skin: float) -> np.ndarray:
    """The frames of the moving meshes for `skin.bounds`, one row per distinct placement
    (meshes that turn together share one): c, u, R_now^T, off_now, R_ref^T, off_ref, reach and
    the threshold, for a mesh placed as x = R (x0 - c) + c + off now and at the last list build.
    reach: how far from the axis a sphere centre can touch the mesh (inf for a translating one).
    threshold: the sphere displacement |d| below which its displacement in the mesh's frame
    stays within `skin`; from |d'| <= |d| + |(I - R_now R_ref^T)(x_ref - c)| + |off_now - off_ref|,
    with the build position x_ref at most reach + |d| from the axis:
    |d'| <= |d| (1 + 2 sin(da / 2)) + 2 reach sin(da / 2) + |off_now - off_ref|."""
    frames: dict = {}
    for i in st.moving_idx:
        if st.wall_type[i] != W_MESH:
            continue
        rot, _, _, _, u, c, _ = st.motion_cache[i][1]     # set by update_walls
        s, ref = st.wall_state[i], st.wall_state_ref[i]
        key = (rot, tuple(s.tolist()), tuple(ref.tolist()), tuple(np.asarray(c).tolist()), u)
        reach = float(st.wall_rmax[i]) + st.rmax if rot else math.inf
        if key in frames:
            frames[key][30] = max(frames[key][30], reach)
            continue
        row = np.zeros(FRAME_WIDTH)
        if rot:
            row[0:3] = c
            row[3:6] = u
            row[6:15] = rotation_matrix(u, -float(s[0])).ravel()
            row[18:27] = rotation_matrix(u, -float(ref[0])).ravel()
        else:
            row[5] = 1.0
            row[6:15] = _EYE3.ravel()
            row[15:18] = s[1:]
            row[18:27] = _EYE3.ravel()
            row[27:30] = ref[1:]
        row[30] = reach
        frames[key] = row
    out = np.array(list(frames.values())).reshape(-1, FRAME_WIDTH)
    for k, (rot, s, ref, _, _) in enumerate(frames):
        sn = 2.0 * math.sin(min(abs(s[0] - ref[0]), math.pi) / 2.0) if rot else 0.0
        grow = (sn * out[k, 30] if rot else 0.0) + math.dist(s[1:], ref[1:])
        out[k, 31] = (skin - grow) / (1.0 + sn)
    return out


def load_wall_mesh(w: dict, fname: str, index: int) -> TriMesh:
    """The mesh of a scene wall (``file`` or ``builder``), welded and scaled as the engine uses it.

    Shared by the engine and ``ricedem export liggghts`` so both see the same
    triangles; problems raise :class:`SceneError` naming the file and key.
    """
    what = f"{fname}: walls[{index}]"
    if "file" in w:
        try:
            m = TriMesh.from_stl(w["file"], name=w["name"])
        except (OSError, ValueError) as exc:
            raise SceneError(f"{what}.file: {exc}") from None
    else:
        try:
            fn = load_callable(w["builder"], f"{what}.builder")
        except PluginError as exc:
            raise SceneError(str(exc)) from None
        try:
            m = fn(**w["params"])
        except (TypeError, ValueError) as exc:
            raise SceneError(f"{what}.params: {exc}") from None
        if not isinstance(m, TriMesh):
            raise SceneError(f"{what}.builder: {w['builder']} returned {type(m).__name__}, not TriMesh")
        m = m.welded()
    if w.get("scale", 1.0) != 1.0:
        m = m.scaled(w["scale"])
    if m.n_faces == 0:
        raise SceneError(f"{what}: mesh has no triangles")
    m.name = w["name"]
    return m
