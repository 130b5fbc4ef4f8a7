"""What observers and outputs read: per-body and per-sphere views, and the contact sample.

`sim.state` and `sim.spheres` are read-only views of the run's arrays (docs/engine_api.md);
`contact_sample` gathers every active contact of the current step into a `ContactSample`.
"""
from __future__ import annotations

import numpy as np


class State:
    """Per-body arrays (views of the simulation's arrays)."""

    def __init__(self, sim):
        self._sim = sim

    pos = property(lambda s: s._sim.bpos)
    id = property(lambda s: s._sim.body_id)      # the scene's id of the body in each slot
    vel = property(lambda s: s._sim.bvel)
    omega = property(lambda s: s._sim.bomega)
    quat = property(lambda s: s._sim.bquat)
    mass = property(lambda s: s._sim.bmass)
    active = property(lambda s: s._sim.active)
    template = property(lambda s: s._sim.btemplate)
    material = property(lambda s: s._sim.bmat)
    angmom = property(lambda s: s._sim.bL)
    force = property(lambda s: s._sim.bF)
    torque = property(lambda s: s._sim.bT)

    @property
    def wear_work_pp(self):
        sim = self._sim
        if not sim.f_wear:
            return np.zeros(sim.B)
        return np.bincount(sim.sbody, weights=sim.wear_pp_s, minlength=sim.B)

    @property
    def wear_work_pw(self):
        sim = self._sim
        out = np.zeros((sim.B, max(sim.W, 1)))
        if sim.f_wear:
            np.add.at(out, sim.sbody, sim.wear_pw_s)
        return out[:, :sim.W]


class Spheres:
    def __init__(self, sim):
        self._sim = sim

    pos = property(lambda s: s._sim.spos)
    radius = property(lambda s: s._sim.srad)
    body = property(lambda s: s._sim.sbody)
    offset = property(lambda s: s._sim.soff)     # centre in its body's principal frame

    @property
    def wear_work_pp(self):
        """Per sphere: sum of Fn |vt| dt over its pair contacts since the start (J; "wear" effect)."""
        sim = self._sim
        return sim.wear_pp_s if sim.f_wear else np.zeros(sim.S)

    @property
    def wear_work_pw(self):
        """Per sphere and wall: sum of Fn |vt| dt over its wall contacts (J; "wear" effect)."""
        sim = self._sim
        return sim.wear_pw_s[:, :sim.W] if sim.f_wear else np.zeros((sim.S, sim.W))


class ContactSample:
    """Every active contact of one step (see docs/engine_api.md)."""

    FIELDS = ("body_i", "body_j", "wall", "element", "sphere_i", "sphere_j", "point", "normal",
              "fn", "vt", "vn", "force")

    def __init__(self, new=None, **kw):
        for f in self.FIELDS:
            setattr(self, f, kw[f])
        # bool per contact: its first step (|vn| is then its impact speed); None when not known
        self.new = new

    def __len__(self):
        return len(self.fn)

    @property
    def pp(self):
        return self.body_j >= 0

    @property
    def pw(self):
        return self.wall >= 0


def contact_sample(st) -> ContactSample | None:
    """The contacts of the last force call (None without the "wear" effect, which is what
    records the per-contact force and velocities)."""
    if not st.f_wear:
        return None
    act = np.nonzero(st.povl > 0)[0]
    i = st.pi[act]
    j = st.pj[act]
    dvec = st.spos[j] - st.spos[i]
    dist = np.linalg.norm(dvec, axis=1)
    n = dvec / np.where(dist > 0, dist, 1.0)[:, None]
    delta = st.srad[i] + st.srad[j] - dist
    pt = st.spos[i] + n * (st.srad[i] - 0.5 * delta)[:, None]
    we = np.nonzero(st.wact == 1)[0]
    owner = np.repeat(np.arange(st.S), np.diff(st.wstart))[we]
    wall = st.wc_wall[we]
    elem = np.where(st.wall_type[wall] == 2, st.wc_elem[we] - st.tri_offset[wall], -1)
    npp = len(act)
    bid = st.body_id
    return ContactSample(
        body_i=bid[np.concatenate([st.sbody[i], st.sbody[owner]])],
        body_j=np.concatenate([bid[st.sbody[j]], np.full(len(we), -1, np.int64)]),
        wall=np.concatenate([np.full(npp, -1, np.int64), wall]),
        element=np.concatenate([np.full(npp, -1, np.int64), elem]),
        sphere_i=np.concatenate([i, owner]),
        sphere_j=np.concatenate([j, np.full(len(we), -1, np.int64)]),
        point=np.concatenate([pt, st.wcp[we]]),
        normal=np.concatenate([n, st.wnrm[we]]),
        fn=np.concatenate([st.pfn[act], st.wfn[we]]),
        vt=np.concatenate([st.pvt[act], st.wvt[we]]),
        vn=np.concatenate([st.pvn[act], st.wvn[we]]),
        new=np.concatenate([st.pnew[act], st.wnew[we]]).astype(bool),
        # force on the sphere as a vector: wall contacts only (pair contacts: NaN)
        force=np.concatenate([np.full((npp, 3), np.nan), st.wfv[we]]))
