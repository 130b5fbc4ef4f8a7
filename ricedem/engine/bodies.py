"""Bodies and their spheres: templates, quaternion maths, filling the per-body arrays.

Pure computation on an `EngineState` (ricedem/engine/state.py); no files, no kernels.
"""
from __future__ import annotations

import math

import numpy as np

from ..particles import ellipsoid_template, sphere_template, spheres_template


def scene_template(t: dict):
    """The particle template of a scene's [[templates]] entry."""
    if t["type"] == "sphere":
        return sphere_template(t["name"], t["radius"])
    if t["type"] == "ellipsoid":
        return ellipsoid_template(t["name"], t["long"], t["short"], t["n_spheres"])
    return spheres_template(t["name"], t["spheres"])


def quat_to_mat(q):
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    q0, q1, q2, q3 = q
    return np.array([[1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                     [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
                     [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)]])


def mat_to_quat(R):
    """Unit quaternion (w, x, y, z) of a rotation matrix (the largest-pivot branch is used)."""
    tr = np.trace(R)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def qmul(a, b):
    """Hamilton product a b of two quaternions (w, x, y, z)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


def body_list(d: dict) -> list[tuple]:
    """Every body of a scene in slot order: the explicit particles, then each factory's count.
    Entries: (template name or None, radius, material, pos, vel, omega, quat, factory index)."""
    bodies = []
    for p in d["particles"]:
        bodies.append((p["template"], p["radius"], p["material"], p["position"], p["velocity"],
                       p["angular_velocity"], p["orientation"], -1))
    for fi, f in enumerate(d["factories"]):
        for _ in range(f["count"]):
            bodies.append((f["template"], None, f["material"], None, f["velocity"],
                           [0.0, 0.0, 0.0], [1.0, 0, 0, 0], fi))
    return bodies


def sphere_counts(d: dict) -> np.ndarray:
    """Spheres per body, in slot order, as `build_bodies` lays them out."""
    tn = {t["name"]: scene_template(t).n_spheres for t in d["templates"]}
    return np.asarray([tn[b[0]] if b[0] else 1 for b in body_list(d)], np.int64)


def build_bodies(st, d: dict, templates: dict, midx: dict) -> None:
    """Allocate the body and sphere arrays of `st` for the scene `d` and fill them: masses,
    inertia, template and material of each body, sphere radii and offsets, and the initial
    position, orientation and velocity of the explicit particles (factory bodies stay
    inactive until inserted). Adds a sphere template to `templates` for each bare radius."""
    bodies = body_list(d)
    dens = {m["name"]: m["density"] for m in d["materials"]}
    tlist = []
    for tb in bodies:
        if tb[0] is None:
            key = ("__sphere__", tb[1])
            if key not in templates:
                templates[key] = sphere_template(f"sphere r={tb[1]:g}", tb[1])
            tlist.append(key)
        else:
            tlist.append(tb[0])
    st.template_keys = list(dict.fromkeys(tlist))
    tk_index = {k: i for i, k in enumerate(st.template_keys)}
    ns = np.array([templates[k].n_spheres for k in tlist], np.int64)
    st.alloc_bodies(ns)
    st.clumps = bool(np.any(ns > 1)) or any(templates[k].kind == "spheres" for k in tlist)
    for b, (tb, key) in enumerate(zip(bodies, tlist)):
        t = templates[key]
        rho = dens[tb[2]]
        st.bmass[b] = t.mass(rho)
        inert = t.inertia(rho)
        st.binert[b] = inert
        st.binvI[b] = 1.0 / inert.min()
        st.btemplate[b] = tk_index[key]
        st.bmat[b] = midx[tb[2]]
        st.bfactory[b] = tb[7]
        s0, s1 = st.bs_start[b], st.bs_start[b + 1]
        st.srad[s0:s1] = t.radii
        st.soff[s0:s1] = t.offsets
        st.smat[s0:s1] = midx[tb[2]]
        if tb[3] is not None:
            st.bpos[b] = tb[3]
            st.bvel[b] = tb[4]
            # orientation: the user's quaternion acts on the template's input frame
            st.bquat[b] = qmul(np.asarray(tb[6], float), mat_to_quat(t.frame))
            set_omega(st, b, np.asarray(tb[5], float))
            st.active[b] = True
        else:
            st.bvel[b] = tb[4]
    place_spheres(st)
    st.rmax = float(st.srad.max()) if st.S else 1.0
    st.rmin = float(st.srad.min()) if st.S else 1.0


def set_omega(st, b: int, w) -> None:
    """Give body b the world angular velocity w (sets its angular momentum to match)."""
    R = quat_to_mat(st.bquat[b])
    Iw = R @ np.diag(st.binert[b]) @ R.T
    st.bL[b] = Iw @ w
    st.bomega[b] = w


def place_spheres(st, bodies=None) -> None:
    """Sphere positions and velocities of the given bodies (all by default) from their body's
    position, orientation, velocity and angular velocity."""
    idx = range(st.B) if bodies is None else bodies
    for b in idx:
        s0, s1 = st.bs_start[b], st.bs_start[b + 1]
        R = quat_to_mat(st.bquat[b])
        r = st.soff[s0:s1] @ R.T
        st.spos[s0:s1] = st.bpos[b] + r
        st.svel[s0:s1] = st.bvel[b] + np.cross(st.bomega[b], r)
