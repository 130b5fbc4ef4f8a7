"""What observers and outputs read: per-body and per-sphere views, and the contact sample.

`sim.state` and `sim.spheres` are read-only views of the run's arrays (docs/engine_api.md);
`contact_sample` gathers every active contact of the current step into a `ContactSample`.
"""
from __future__ import annotations

import numpy as np

from . import gather as G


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
    records the per-contact force and velocities): the touching pairs, then the active wall
    contacts, gathered by engine/gather.py."""
    if not st.f_wear:
        return None
    act = np.flatnonzero(st.povl > 0)
    we = np.flatnonzero(st.wact == 1)
    owner = np.searchsorted(st.wstart, we, side="right") - 1     # the row holding each entry
    npp, n = len(act), len(act) + len(we)
    out = {f: np.empty(n, np.int64) for f in ("body_i", "body_j", "wall", "element", "sphere_i", "sphere_j")}
    out.update({f: np.empty(n) for f in ("fn", "vt", "vn")})
    out.update({f: np.empty((n, 3)) for f in ("point", "normal", "force")})
    new = np.empty(n, np.bool_)
    G.pair_rows(act, st.pi, st.pj, st.spos, st.srad, st.sbody, st.body_id, st.pfn, st.pvt, st.pvn,
                st.pnew, out["body_i"], out["body_j"], out["sphere_i"], out["sphere_j"], out["point"],
                out["normal"], out["fn"], out["vt"], out["vn"], new)
    out["wall"][:npp] = -1
    out["element"][:npp] = -1
    out["force"][:npp] = np.nan          # force on the sphere as a vector: wall contacts only
    G.wall_rows(we, owner, npp, st.wc_wall, st.wc_elem, st.wall_type, st.tri_offset, st.sbody,
                st.body_id, st.wcp, st.wnrm, st.wfn, st.wvt, st.wvn, st.wnew, st.wfv, out["body_i"],
                out["body_j"], out["wall"], out["element"], out["sphere_i"], out["sphere_j"],
                out["point"], out["normal"], out["fn"], out["vt"], out["vn"], new, out["force"])
    return ContactSample(new=new, **out)
