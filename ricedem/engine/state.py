"""The run's state: every array of bodies, spheres, walls and neighbour lists, in one object.

`EngineState` declares all of them (empty until the scene is built) so that no attribute
appears at run time; `Simulation` is an `EngineState` with the stepping loop on top.
Snapshots (`snapshot`, `light_snapshot`) and `restore_arrays` live here, beside the arrays they
copy, as does `permute_bodies` (the memory reorder of `sort_every`).

Slot names: b* per body, s* per sphere, wall_*/tri_* per wall and triangle, p* per pair-list
entry, w* per wall-candidate entry, e_* per wall-candidate scratch (see docs/engine_api.md).
"""
from __future__ import annotations

import numpy as np

from . import neighbors as NB

# per-body arrays, in slot order (permuted together by `permute_bodies`)
BODY_ARRAYS = ("bpos", "bvel", "bL", "bomega", "bquat", "bF", "bT", "bmass", "binert", "binvI",
               "active", "btemplate", "bmat", "bfactory", "flag", "body_id")
# per-sphere arrays that follow their body
SPHERE_ARRAYS = ("srad", "soff", "smat", "spos", "svel", "sref", "disp2", "sF", "sT", "sovl", "reset")
# lists.need_rebuild's rules (docs/engine_api.md, "When the neighbour lists are rebuilt")
SKIN_TESTS = ("touch", "relative", "largest")
# what a checkpoint holds besides the scalars of `snapshot`
CHECKPOINT_ARRAYS = ("bpos", "bvel", "bL", "bomega", "bquat", "bF", "bT", "active", "spos", "svel",
                     "sref", "disp2", "pstart", "pi", "pj", "phist", "wstart",
                     "wc_wall", "wc_elem", "whist", "wside", "wear_pp_s", "wear_pw_s", "tri_wear",
                     "povl", "wact", "sovl", "ptouch", "wtouch")
LIGHT_ARRAYS = ("bpos", "bvel", "bomega", "bquat", "bL", "active", "body_id")

_I0 = np.zeros(0, np.int64)


def _f(*shape):
    return np.zeros(shape)


class EngineState:
    """All arrays and counters of a run (sizes set by `alloc_bodies`, walls.build_walls and
    `alloc_lists`)."""

    def __init__(self, f_wear: bool):
        self.f_wear = bool(f_wear)
        # time and counters
        self.t = 0.0
        self.step_count = 0
        self.n_rebuilds = 0
        self.n_sorts = 0
        self.last_sort_step = -(1 << 62)   # never sorted: the first rebuild sorts (sort_every)
        self.force_rebuild = True
        self.fac_inserted: list[int] = []
        self.last_good: dict | None = None
        # bodies and spheres (alloc_bodies)
        self.B = self.S = 0
        self.clumps = False
        self.template_keys: list = []
        self.bs_start = np.zeros(1, np.int64)
        for k in BODY_ARRAYS + SPHERE_ARRAYS:
            setattr(self, k, _f(0))
        self.sbody = _I0
        self.wear_pp_s = _f(0)
        self.dmax2 = 0.0               # max of disp2, returned by first_half each step
        self.skin_test = "touch"       # lists.need_rebuild's rule, one of SKIN_TESTS
        self.skin_cubes = None         # lists.SkinCubes of the current lists, made when first needed
        self.rmax = self.rmin = 1.0
        # domain and cells (Simulation.setup_domain)
        self.lo = self.hi = _f(3)
        self.skin = self.h = self.inv_h = 0.0
        self.nc = (1, 1, 1)
        # walls (walls.build_walls)
        self.W = self.T = 0
        self.walls: list = []
        self.meshes: dict = {}
        self.wall_type = self.wall_mat = _I0
        self.wall_geo0 = self.wall_geo = self.wall_geo_ref = _f(0, 10)
        self.wall_vel = self.wall_om = self.wall_pt = _f(0, 3)
        self.wall_rmax = self.wall_phase = _f(0)
        self.wall_state = self.wall_state_ref = _f(0, 4)    # angle, offset xyz (now / at list build)
        self.tri_v0 = self.tri_v = _f(0, 3, 3)
        self.tri_n0 = self.tri_n = _f(0, 3)
        self.tri_vid = np.zeros((0, 3), np.int64)
        self.tri_wall = self.tri_offset = self.tri_moving = self.tri_static = _I0
        self.tri_wear = _f(0)
        self.has_mesh = False
        self.mesh_placed = False
        self.static_bins = None
        self.reference_bins = None     # lists._reference_bins: moving meshes at tri_v0, for "touch"
        self.touch_result = 0          # the last skin.touch_test result (for benchmarks)
        self.moving_idx: list[int] = []
        self.moving_walls = False
        self.analytic_walls = _I0
        self.motion_cache: dict = {}
        # neighbour lists and per-contact outputs (alloc_lists, lists.rebuild)
        self.pstart = self.wstart = _I0
        self.pi = self.pj = self.wc_wall = self.wc_elem = self.wside = _I0
        self.phist = self.whist = _f(0, 3)
        self.wear_pw_s = _f(0, 1)
        self.cbound = self.tgt = self.hbase = self.hstart = self.hlist = _I0
        self.acc = _f(0, 8)
        self.povl = self.pfn = self.pvt = self.pvn = _f(0)
        self.e_d = self.e_del = self.wfn = self.wvt = self.wvn = _f(0)
        self.e_cp = self.wcp = self.wnrm = self.wfv = _f(0, 3)
        self.e_feat = _I0
        self.wact = self.pnew = self.wnew = np.zeros(0, np.int8)   # wnew/pnew: a contact's first step
        self.ptouch = self.wtouch = np.zeros(0, np.int8)   # per list entry: touching at the last step
        self.no_share = _f(0)          # the kernels' share arrays when "shared_damping" is off
        self.pair_width = 16           # one-pass neighbour scan: scratch row widths (grow on overflow)
        self.wall_width = 8

    # ------------------------------------------------------------------ allocation
    def alloc_bodies(self, ns: np.ndarray) -> None:
        """Body and sphere arrays for bodies with ns[b] spheres each (all inactive, at rest)."""
        B = len(ns)
        S = int(ns.sum())
        self.B, self.S = B, S
        self.bs_start = np.zeros(B + 1, np.int64)
        self.bs_start[1:] = np.cumsum(ns)
        for k in ("bpos", "bvel", "bL", "bomega", "bF", "bT"):
            setattr(self, k, np.zeros((B, 3)))
        self.bquat = np.zeros((B, 4))
        self.bquat[:, 0] = 1.0
        self.bmass = np.ones(B)
        self.binert = np.ones((B, 3))
        self.binvI = np.zeros(B)
        self.active = np.zeros(B, np.bool_)
        self.btemplate = np.zeros(B, np.int64)
        self.bmat = np.zeros(B, np.int64)
        self.bfactory = np.full(B, -1, np.int64)
        self.flag = np.zeros(B, np.int64)
        # body_id[b]: the scene's id of the body stored in slot b (slots are reordered in memory
        # by `sort_every`; outputs and contact samples use the ids)
        self.body_id = np.arange(B, dtype=np.int64)
        self.sbody = np.repeat(np.arange(B, dtype=np.int64), ns)
        for k in ("srad", "disp2", "sovl"):
            setattr(self, k, np.zeros(S))
        for k in ("soff", "spos", "svel", "sref", "sF", "sT"):
            setattr(self, k, np.zeros((S, 3)))
        self.smat = np.zeros(S, np.int64)
        self.reset = np.zeros(S, np.bool_)
        self.wear_pp_s = np.zeros(S if self.f_wear else 0)

    def alloc_lists(self) -> None:
        """Empty neighbour lists (the first step rebuilds them)."""
        S = self.S
        self.pstart = np.zeros(S + 1, np.int64)
        self.wstart = np.zeros(S + 1, np.int64)
        self.pi = self.pj = self.wc_wall = self.wc_elem = self.wside = _I0
        self.phist = self.whist = _f(0, 3)
        self.ptouch = self.wtouch = np.zeros(0, np.int8)
        # per-sphere wear sums exist only when "wear" is an effect
        self.wear_pw_s = np.zeros((S if self.f_wear else 0, max(self.W, 1)))
        self.reset = np.zeros(S, np.bool_)
        self.wall_geo_ref = self.wall_geo.copy()

    # ------------------------------------------------------------------ snapshots
    def light_snapshot(self) -> dict:
        """Body state only (what the stability guard keeps as the last good state)."""
        d = {k: getattr(self, k).copy() for k in LIGHT_ARRAYS}
        d["t"] = self.t
        d["step_count"] = self.step_count
        return d

    def snapshot(self) -> dict:
        """Everything a run needs to continue bit for bit (a checkpoint's content)."""
        d = {k: getattr(self, k).copy() for k in CHECKPOINT_ARRAYS}
        d["t"] = self.t
        d["step_count"] = self.step_count
        d["fac_inserted"] = np.array(self.fac_inserted, np.int64)
        d["wall_state_ref"] = self.wall_state_ref.copy()
        d["wall_geo_ref"] = self.wall_geo_ref.copy()
        d["force_rebuild"] = self.force_rebuild
        d["wall_phase"] = self.wall_phase.copy()
        d["body_id"] = self.body_id.copy()
        d["last_sort_step"] = self.last_sort_step
        d["skin_test"] = self.skin_test
        d["cbound"] = self.cbound.copy()
        return d

    def restore_arrays(self, d: dict) -> None:
        """Take the arrays and counters of a `snapshot` (shapes checked against this scene: the
        kernels do not bounds-check, a mismatched state must not reach them). The caller
        re-plans the pair kernel's chunks and re-places the walls (Simulation.restore)."""
        for k in ("bpos", "bvel", "bL", "bomega", "bquat", "bF", "bT", "active"):
            if np.shape(d[k])[0] != self.B:
                raise ValueError(f"state has {np.shape(d[k])[0]} bodies, the scene {self.B}")
        for k in ("spos", "svel", "sref", "disp2", "sovl"):
            if np.shape(d[k])[0] != self.S:
                raise ValueError(f"state has {np.shape(d[k])[0]} spheres, the scene {self.S}")
        if len(d["pstart"]) != self.S + 1 or len(d["wstart"]) != self.S + 1:
            raise ValueError("neighbour lists do not match the scene")
        if len(d["tri_wear"]) != self.T:
            raise ValueError(f"state has {len(d['tri_wear'])} wall triangles, the scene {self.T}")
        rule = str(d.get("skin_test", self.skin_test))
        if rule not in SKIN_TESTS:
            raise ValueError(f"state's rebuild test {rule!r} is not one of {', '.join(SKIN_TESTS)}")
        if "body_id" in d:
            bid = np.asarray(d["body_id"], np.int64)
            if len(bid) != self.B or not np.array_equal(np.sort(bid), np.arange(self.B)):
                raise ValueError("state's body ids do not match the scene")
            if not np.array_equal(bid, self.body_id):
                # the saved slots hold bodies body_id[b]: lay the scene's bodies out the same way
                inv = np.empty(self.B, np.int64)
                inv[self.body_id] = np.arange(self.B, dtype=np.int64)
                self.permute_bodies(inv[bid])
            self.last_sort_step = int(d.get("last_sort_step", 0))
        self.skin_test = rule                 # the rebuild rule decides when lists are rebuilt
        for k in CHECKPOINT_ARRAYS:
            if k not in ("ptouch", "wtouch"):
                setattr(self, k, np.array(d[k]))
        # the touch flags (a contact's first step) are written only under "wear": a state saved
        # before they existed or by a run without wear gets them from the saved overlaps, which
        # after a force call say the same (touching = overlap > 0, wall contact active)
        saved_wear = np.shape(d["wear_pp_s"])[0] > 0
        for k, touching, n in (("ptouch", np.asarray(d["povl"]) > 0, len(self.pj)),
                               ("wtouch", np.asarray(d["wact"]) == 1, len(self.wc_wall))):
            v = np.array(d[k], np.int8) if k in d and saved_wear else touching[:n].astype(np.int8)
            if len(v) != n:
                raise ValueError(f"state's {k} has {len(v)} entries, its lists {n}")
            setattr(self, k, v)
        # wear sums exist only with the "wear" effect: re-create them if the state came from a
        # run with other effects
        ws = (self.S if self.f_wear else 0, max(self.W, 1))
        if self.wear_pw_s.shape != ws:
            self.wear_pw_s = np.zeros(ws)
        if self.wear_pp_s.shape != (ws[0],):
            self.wear_pp_s = np.zeros(ws[0])
        if self.wc_wall.size and int(self.wc_wall.max()) >= max(self.W, 1):
            raise ValueError("state refers to walls the scene does not have")
        self.t = float(d["t"])
        self.step_count = int(d["step_count"])
        self.fac_inserted = [int(x) for x in d["fac_inserted"]]
        self.wall_state_ref = np.array(d["wall_state_ref"])
        self.wall_geo_ref = np.array(d["wall_geo_ref"])
        self.force_rebuild = bool(d["force_rebuild"])
        if "wall_phase" in d:
            self.wall_phase = np.array(d["wall_phase"], float)
        self.reset = np.zeros(self.S, np.bool_)
        self.skin_cubes = None

    # ------------------------------------------------------------------ memory order
    def permute_bodies(self, bp: np.ndarray) -> None:
        """Slot b takes the body now in slot bp[b]; spheres, neighbour rows and histories follow.
        Only what a rebuild carries over is permuted (rows, partners, histories, wall sides):
        both callers replace the scatter plan and the per-contact outputs right after
        (lists.rebuild builds new ones, Simulation.restore loads them)."""
        ns = np.diff(self.bs_start)
        ns_new = ns[bp]
        start_new = np.zeros(self.B + 1, np.int64)
        np.cumsum(ns_new, out=start_new[1:])
        S = self.S
        sp = np.repeat(self.bs_start[:-1][bp] - start_new[:-1], ns_new) + np.arange(S, dtype=np.int64)
        inv = np.empty(S, np.int64)
        inv[sp] = np.arange(S, dtype=np.int64)
        for k in BODY_ARRAYS:
            setattr(self, k, np.ascontiguousarray(getattr(self, k)[bp]))
        for k in SPHERE_ARRAYS:
            setattr(self, k, np.ascontiguousarray(getattr(self, k)[sp]))
        if self.wear_pp_s.shape[0] == S:
            self.wear_pp_s = np.ascontiguousarray(self.wear_pp_s[sp])
        if self.wear_pw_s.shape[0] == S:
            self.wear_pw_s = np.ascontiguousarray(self.wear_pw_s[sp])
        self.bs_start = start_new
        self.sbody = np.repeat(np.arange(self.B, dtype=np.int64), ns_new)
        # pair rows (by sphere) move with their sphere; partners are renamed
        cnt = np.diff(self.pstart)[sp]
        pst = np.zeros(S + 1, np.int64)
        np.cumsum(cnt, out=pst[1:])
        src = np.empty(int(pst[-1]), np.int64)
        NB.permute_rows(self.pstart, sp, pst, src)
        self.pj = inv[self.pj[src]]
        self.pi = np.repeat(np.arange(S, dtype=np.int64), cnt)
        self.phist = np.ascontiguousarray(self.phist[src])
        self.ptouch = np.ascontiguousarray(self.ptouch[src])
        self.pstart = pst
        # wall candidate rows move with their sphere
        cnt = np.diff(self.wstart)[sp]
        wst = np.zeros(S + 1, np.int64)
        np.cumsum(cnt, out=wst[1:])
        src = np.empty(int(wst[-1]), np.int64)
        NB.permute_rows(self.wstart, sp, wst, src)
        for k in ("wc_wall", "wc_elem", "whist", "wside", "wtouch"):
            setattr(self, k, np.ascontiguousarray(getattr(self, k)[src]))
        self.wstart = wst
        self.force_rebuild = True
        self.last_good = self.light_snapshot()

    def slots_of(self, ids) -> np.ndarray:
        """Memory slots of the bodies with these ids (identity unless `sort_every` is on)."""
        inv = np.empty(self.B, np.int64)
        inv[self.body_id] = np.arange(self.B, dtype=np.int64)
        return inv[np.asarray(ids, np.int64)]
