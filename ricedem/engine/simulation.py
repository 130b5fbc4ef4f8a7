"""The run loop: state arrays, walls, neighbour lists, stability guard, observers, checkpoints."""
from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from ..contact.params import pair_table, rayleigh_time
from ..geometry import TriMesh, rotation_matrix
from ..particles import ellipsoid_template, sphere_template, spheres_template
from ..plugins import PluginError, load_callable
from ..scene import Scene, SceneError
from . import kernels as K
from . import neighbors as NB
from .errors import InstabilityError, TimeStepError
from .insertion import place_bodies, region_bounds

W_TYPES = {"plane": 0, "cylinder": 1, "mesh": 2}


@dataclass
class WallInfo:
    index: int
    name: str
    part: str
    type: str
    material: str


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

    def __init__(self, **kw):
        for f in self.FIELDS:
            setattr(self, f, kw[f])

    def __len__(self):
        return len(self.fn)

    @property
    def pp(self):
        return self.body_j >= 0

    @property
    def pw(self):
        return self.wall >= 0


def _load_callable(spec, what):
    try:
        return load_callable(spec, what)
    except PluginError as exc:
        raise SceneError(str(exc)) from None


class Simulation:
    def __init__(self, scene: Scene, threads: int | None = None):
        self._threads_req = int(threads) if threads else None
        self.scene = scene
        d = scene.data
        sim = d["simulation"]
        self.dt = float(sim["dt"])
        self.t = 0.0
        self.step_count = 0
        eff = set(sim["effects"])
        self.effects = sorted(eff)
        self.f_tang = "hertz_mindlin" in eff
        self.f_cap = "coulomb_friction" in eff
        self.f_roll = 1 if "rolling_friction" in eff else (2 if "rolling_friction_cdt" in eff else 0)
        self.f_wear = "wear" in eff
        self.f_grav = "gravity" in eff
        self.attract = bool(sim["normal_attraction"])
        self.g = np.asarray(sim["gravity"], float)
        self.max_overlap = float(sim["max_overlap_fraction"])
        self.on_leave = sim["on_leave"]
        self.callbacks = []
        self.wall_clock = 0.0
        self.n_rebuilds = 0
        self._force_rebuild = True
        self._pair_width = 16      # one-pass neighbour scan: scratch row widths (grow on overflow)
        self._wall_width = 8
        self.sort_every = int(sim.get("sort_every") or 0)
        self._last_sort_step = 0
        self.n_sorts = 0

        # materials / pair table
        self.materials = [m["name"] for m in d["materials"]]
        midx = {n: i for i, n in enumerate(self.materials)}
        inter = {}
        for it in d["interactions"]:
            inter[(midx[it["pair"][0]], midx[it["pair"][1]])] = it
        self.tab = pair_table(d["materials"], inter, attract=self.attract)
        self._midx = midx

        # templates
        self.templates = {t["name"]: scene_template(t) for t in d["templates"]}
        self.template_names = list(self.templates)

        self._build_bodies(d)
        self._build_walls(d, scene)
        self._setup_domain(d)
        self._check_dt(d)
        self._alloc_lists()
        self.rng = np.random.default_rng(sim["seed"])
        self._fac_inserted = [0] * len(d["factories"])
        self.initial_state_meta = None
        if sim.get("initial_state"):
            # warm start: every body placed from a saved state; factories count as done
            from .state_file import StateFileError, apply_state
            try:
                self.initial_state_meta = apply_state(self, sim["initial_state"])
            except StateFileError as exc:
                raise SceneError(f"{scene.fname}: simulation.initial_state: {exc}") from None
            self._fac_inserted = [f["count"] for f in d["factories"]]
            self._update_walls(0.0)
            self._wall_state_ref[:] = self._wall_state
        else:
            self._insert_due(initial=True)
        # small systems run faster on one thread (starting the parallel regions costs more than
        # the work). With OpenMP the crossover on 2 cores is 500-1000 spheres (docs/performance.md;
        # it was 4000 with TBB's slower start)
        self.threads = self._threads_req or (1 if self.S < 1000 else numba.config.NUMBA_NUM_THREADS)
        self.state = State(self)
        self.spheres = Spheres(self)
        self._last_good = self.light_snapshot()

    # ------------------------------------------------------------------ construction
    def _body_list(self, d):
        bodies = []   # (template_name or None, radius, material, pos, vel, omega, quat, factory)
        for p in d["particles"]:
            bodies.append((p["template"], p["radius"], p["material"], p["position"], p["velocity"],
                           p["angular_velocity"], p["orientation"], -1))
        for fi, f in enumerate(d["factories"]):
            for _ in range(f["count"]):
                bodies.append((f["template"], None, f["material"], None, f["velocity"],
                               [0.0, 0.0, 0.0], [1.0, 0, 0, 0], fi))
        return bodies

    def _build_bodies(self, d):
        bodies = self._body_list(d)
        B = len(bodies)
        dens = {m["name"]: m["density"] for m in d["materials"]}
        tlist = []
        for tb in bodies:
            if tb[0] is None:
                key = ("__sphere__", tb[1])
                if key not in self.templates:
                    self.templates[key] = sphere_template(f"sphere r={tb[1]:g}", tb[1])
                tlist.append(key)
            else:
                tlist.append(tb[0])
        self.template_keys = list(dict.fromkeys(tlist))
        tk_index = {k: i for i, k in enumerate(self.template_keys)}
        ns = np.array([self.templates[k].n_spheres for k in tlist], np.int64)
        self.B = B
        self.S = int(ns.sum())
        S = self.S
        self.bs_start = np.zeros(B + 1, np.int64)
        self.bs_start[1:] = np.cumsum(ns)
        self.clumps = bool(np.any(ns > 1)) or any(self.templates[k].kind == "spheres" for k in tlist)
        self.bpos = np.zeros((B, 3))
        self.bvel = np.zeros((B, 3))
        self.bL = np.zeros((B, 3))
        self.bomega = np.zeros((B, 3))
        self.bquat = np.zeros((B, 4))
        self.bquat[:, 0] = 1.0
        self.bF = np.zeros((B, 3))
        self.bT = np.zeros((B, 3))
        self.bmass = np.ones(B)
        self.binert = np.ones((B, 3))
        self.binvI = np.zeros(B)
        self.active = np.zeros(B, np.bool_)
        self.btemplate = np.zeros(B, np.int64)
        self.bmat = np.zeros(B, np.int64)
        self.bfactory = np.full(B, -1, np.int64)
        # body_id[b]: the scene's id of the body stored in slot b (slots are reordered in memory
        # by `sort_every`; outputs and contact samples use the ids)
        self.body_id = np.arange(B, dtype=np.int64)
        self.srad = np.zeros(S)
        self.soff = np.zeros((S, 3))
        self.sbody = np.repeat(np.arange(B, dtype=np.int64), ns)
        self.smat = np.zeros(S, np.int64)
        for b, (tb, key) in enumerate(zip(bodies, tlist)):
            t = self.templates[key]
            rho = dens[tb[2]]
            self.bmass[b] = t.mass(rho)
            I = t.inertia(rho)
            self.binert[b] = I
            self.binvI[b] = 1.0 / I.min()
            self.btemplate[b] = tk_index[key]
            self.bmat[b] = self._midx[tb[2]]
            self.bfactory[b] = tb[7]
            s0, s1 = self.bs_start[b], self.bs_start[b + 1]
            self.srad[s0:s1] = t.radii
            self.soff[s0:s1] = t.offsets
            self.smat[s0:s1] = self._midx[tb[2]]
            if tb[3] is not None:
                self.bpos[b] = tb[3]
                self.bvel[b] = tb[4]
                # orientation: user quaternion acts on the template's input frame
                qf = _mat_to_quat(t.frame)
                self.bquat[b] = _qmul(np.asarray(tb[6], float), qf)
                self._set_omega(b, np.asarray(tb[5], float))
                self.active[b] = True
            else:
                self.bvel[b] = tb[4]
        self.spos = np.zeros((S, 3))
        self.svel = np.zeros((S, 3))
        self.sref = np.zeros((S, 3))
        self.disp2 = np.zeros(S)
        self._dmax2 = 0.0                # max of disp2, returned by first_half each step
        self.sF = np.zeros((S, 3))
        self.sT = np.zeros((S, 3))
        self.sovl = np.zeros(S)
        self.wear_pp_s = np.zeros(S if self.f_wear else 0)
        self.flag = np.zeros(B, np.int64)
        self._place_spheres()
        self.rmax = float(self.srad.max()) if S else 1.0
        self.rmin = float(self.srad.min()) if S else 1.0

    def _set_omega(self, b, w):
        R = _quat_to_mat(self.bquat[b])
        Iw = R @ np.diag(self.binert[b]) @ R.T
        self.bL[b] = Iw @ w
        self.bomega[b] = w

    def _place_spheres(self, bodies=None):
        idx = range(self.B) if bodies is None else bodies
        for b in idx:
            s0, s1 = self.bs_start[b], self.bs_start[b + 1]
            R = _quat_to_mat(self.bquat[b])
            r = self.soff[s0:s1] @ R.T
            self.spos[s0:s1] = self.bpos[b] + r
            self.svel[s0:s1] = self.bvel[b] + np.cross(self.bomega[b], r)

    def _build_walls(self, d, scene):
        walls = d["walls"]
        self.W = len(walls)
        W = max(self.W, 1)
        self.walls = []
        self.wall_type = np.zeros(W, np.int64)
        self.wall_mat = np.zeros(W, np.int64)
        self.wall_geo0 = np.zeros((W, 10))
        self.wall_geo = np.zeros((W, 10))
        self.wall_vel = np.zeros((W, 3))
        self.wall_om = np.zeros((W, 3))
        self.wall_pt = np.zeros((W, 3))
        self.meshes = {}
        tri_v, tri_vid, tri_wall = [], [], []
        self.tri_offset = np.zeros(W + 1, np.int64)
        voff = 0
        ntri = 0
        self.wall_rmax = np.zeros(W)   # max distance of the wall's vertices from its rotation axis
        for i, w in enumerate(walls):
            self.walls.append(WallInfo(i, w["name"], w["part"], w["type"], w["material"]))
            self.wall_type[i] = W_TYPES[w["type"]]
            self.wall_mat[i] = self._midx[w["material"]]
            g = self.wall_geo0[i]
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
            self.tri_offset[i] = ntri
            if w["type"] == "mesh":
                mesh = self._load_mesh(w, scene, i)
                self.meshes[i] = mesh
                tri_v.append(mesh.vertices[mesh.faces])
                tri_vid.append(mesh.faces + voff)
                tri_wall.append(np.full(mesh.n_faces, i, np.int64))
                voff += len(mesh.vertices)
                ntri += mesh.n_faces
            mot = w["motion"]
            if mot and mot["type"] == "rotate":
                pts = self._wall_points(i, w)
                if len(pts):
                    a = np.asarray(mot["axis"])
                    rel = pts - np.asarray(mot["point"])
                    rel -= np.outer(rel @ a, a)
                    self.wall_rmax[i] = float(np.sqrt((rel ** 2).sum(1)).max())
        self.tri_offset[self.W:] = ntri
        self.T = ntri
        if ntri:
            self.tri_v0 = np.ascontiguousarray(np.concatenate(tri_v))
            self.tri_vid = np.ascontiguousarray(np.concatenate(tri_vid))
            self.tri_wall = np.concatenate(tri_wall)
        else:
            self.tri_v0 = np.zeros((0, 3, 3))
            self.tri_vid = np.zeros((0, 3), np.int64)
            self.tri_wall = np.zeros(0, np.int64)
        self.tri_v = self.tri_v0.copy()
        n0 = np.cross(self.tri_v0[:, 1] - self.tri_v0[:, 0], self.tri_v0[:, 2] - self.tri_v0[:, 0])
        ln = np.linalg.norm(n0, axis=1)
        ln[ln == 0] = 1.0
        self.tri_n0 = np.ascontiguousarray(n0 / ln[:, None])
        self.tri_n = self.tri_n0.copy()
        self._mesh_placed = False
        moving = np.array([bool(w["motion"]) for w in walls] + [False], bool)
        tw = self.tri_wall if ntri else np.zeros(0, np.int64)
        self._tri_moving = np.nonzero(moving[tw])[0].astype(np.int64)
        self._tri_static = np.nonzero(~moving[tw])[0].astype(np.int64)
        self._static_bins = None
        self._moving_idx = [i for i, w in enumerate(walls) if w["motion"]]
        self.tri_wear = np.zeros(ntri)
        self.has_mesh = ntri > 0
        self.analytic_walls = np.array([i for i in range(self.W) if self.wall_type[i] != 2], np.int64)
        self._moving_walls = any(w["motion"] for w in walls)
        # angle of each rotating wall at its motion start (rad); a warm start sets it so that the
        # rotor stays where the saved state had it relative to the grains
        self.wall_phase = np.zeros(max(W, 1))
        self._wall_state_ref = np.zeros((W, 4))   # angle, offset xyz at last list build
        self._update_walls(0.0)
        self._wall_state_ref[:] = self._wall_state

    def _wall_points(self, i, w):
        if w["type"] == "mesh":
            return self.meshes[i].vertices
        return np.zeros((0, 3))

    def _load_mesh(self, w, scene, i):
        return load_wall_mesh(w, scene.fname, i)

    def _motion(self, i, mot):
        """Constants of wall i's motion, cached per wall and rebuilt whenever the scene's motion
        entry changes (a caller may change rpm or start between steps)."""
        if mot["type"] == "rotate":
            key = ("rotate", mot["rpm"], mot["start"], tuple(mot["axis"]), tuple(mot["point"]))
        else:
            key = ("translate", tuple(mot["velocity"]), mot["start"])
        cache = self.__dict__.setdefault("_mcache", {})
        c = cache.get(i)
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
        cache[i] = (key, val)
        return val

    def _update_walls(self, t, only_moving=False):
        """Place every wall at time t and set its surface velocity (`only_moving`: the walls
        with a motion only; the others stay where the last full update put them). Runs every
        step, so the per-wall Python work is kept small (`_motion` caches the constants)."""
        d = self.scene.data["walls"]
        W = max(self.W, 1)
        if getattr(self, "_wall_state", None) is None or self._wall_state.shape != (W, 4) or not only_moving:
            self._wall_state = np.zeros((W, 4))
        for i in (self._moving_idx if only_moving else range(len(d))):
            w = d[i]
            mot = w["motion"]
            R = None
            off = _ZERO3
            c = _ZERO3
            if mot:
                rot, start, om, omvec, u, c, vel = self._motion(i, mot)
                tau = t - start if t > start else 0.0
                if rot:
                    ang = om * tau + self.wall_phase[i]
                    self._wall_state[i, 0] = ang
                    if t >= start:
                        self.wall_om[i] = omvec
                    else:
                        self.wall_om[i] = 0.0
                    self.wall_pt[i] = c
                    if ang != 0.0:
                        R = rotation_matrix(u, ang)
                    self.wall_vel[i] = 0.0
                else:
                    off = vel * tau
                    self._wall_state[i, 1:] = off
                    self.wall_vel[i] = vel if t >= start else 0.0
                    self.wall_om[i] = 0.0
            else:
                self.wall_vel[i] = 0.0
                self.wall_om[i] = 0.0
            typ = w["type"]
            if typ == "plane" or typ == "cylinder":
                g0 = self.wall_geo0[i]
                g = self.wall_geo[i]
                g[:] = g0
                if R is not None:
                    g[0:3] = R @ (g0[0:3] - c) + c
                    g[3:6] = R @ g0[3:6]
                g[0:3] += off
            elif typ == "mesh" and (mot or not self._mesh_placed):
                NB.move_mesh(self.tri_v0, self.tri_n0, int(self.tri_offset[i]), int(self.tri_offset[i + 1]),
                             _EYE3 if R is None else R, c, off, self.tri_v, self.tri_n)
        self._mesh_placed = True

    def _wall_disp(self):
        """Largest displacement of any wall point since the last list build."""
        m = 0.0
        diag = math.dist(self.hi, self.lo) if hasattr(self, "hi") else 1.0
        for i in self._moving_idx:          # static walls do not move between updates
            if self.wall_type[i] == 2:
                st, ref = self._wall_state[i].tolist(), self._wall_state_ref[i].tolist()
                da = abs(st[0] - ref[0])
                dm = 2.0 * self.wall_rmax[i] * math.sin(min(da, math.pi) / 2.0)
                dm += math.dist(st[1:], ref[1:])
            else:
                g, r = self.wall_geo[i].tolist(), self._wall_geo_ref[i].tolist()
                dm = math.dist(g[0:3], r[0:3]) + math.dist(g[3:6], r[3:6]) * diag
            m = max(m, dm)
        return m

    def _setup_domain(self, d):
        dom = d["simulation"]["domain"]
        if dom is not None:
            lo, hi = np.asarray(dom["min"], float), np.asarray(dom["max"], float)
        else:
            pts = []
            act = self.active[self.sbody]
            if act.any():
                pts.append(self.spos[act])
            for f in d["factories"]:
                a, b = region_bounds(f["region"])
                pts += [a[None], b[None]]
            if self.T:
                pts.append(self.tri_v0.reshape(-1, 3))
                for i, w in enumerate(d["walls"]):
                    if w["type"] == "mesh" and w["motion"] and w["motion"]["type"] == "rotate":
                        c = np.asarray(w["motion"]["point"])
                        r = self.wall_rmax[i]
                        pts.append((c + np.array([[-r, -r, 0], [r, r, 0]])))
            for w in d["walls"]:
                if w["type"] in ("plane", "cylinder"):
                    pts.append(np.asarray(w["point"], float)[None])
                if w["type"] == "cylinder" and w["extent"]:
                    a = np.asarray(w["axis"])
                    p = np.asarray(w["point"])
                    for z in w["extent"]:
                        c = p + a * z
                        pts.append(c[None] - w["radius"])
                        pts.append(c[None] + w["radius"])
            allp = np.vstack(pts)
            lo, hi = allp.min(0), allp.max(0)
            size = float(np.max(hi - lo))
            pad = 0.1 * size + 4 * self.rmax
            lo, hi = lo - pad, hi + pad
        self.lo, self.hi = lo, hi
        sk = d["simulation"]["skin"]
        self.skin = float(sk) if sk else 0.4 * self.rmin
        h = 2 * self.rmax + self.skin
        ext = hi - lo
        while np.prod(np.ceil(ext / h)) > max(8 * self.S, 2_000_000):
            h *= 1.25
        self.h = h
        self.inv_h = 1.0 / h
        self.nc = tuple(int(max(1, math.ceil(e / h))) for e in ext)

    def _check_dt(self, d):
        sim = d["simulation"]
        mats = {m["name"]: m for m in d["materials"]}
        best = None
        for mi in np.unique(self.smat):
            m = mats[self.materials[mi]]
            rmin = float(self.srad[self.smat == mi].min())
            tr = rayleigh_time(rmin, m["density"], m["G"], m["nu"])
            if best is None or tr < best[0]:
                best = (tr, m["name"], rmin)
        self.t_rayleigh = best[0]
        frac = sim["dt_max_fraction"]
        if self.dt > frac * best[0] and not sim["force_dt"]:
            raise TimeStepError(
                f"{self.scene.fname}: simulation.dt = {self.dt:g} s is above {frac:g} x the Rayleigh "
                f"time {best[0]:.3g} s (material {best[1]!r}, sphere radius {best[2]:g} m); use "
                f"dt <= {frac * best[0]:.3g} s, or set simulation.force_dt = true (--force-dt)")

    def _alloc_lists(self):
        S = self.S
        self.pstart = np.zeros(S + 1, np.int64)
        self.pi = np.zeros(0, np.int64)
        self.pj = np.zeros(0, np.int64)
        self.phist = np.zeros((0, 3))
        self.wstart = np.zeros(S + 1, np.int64)
        self.wc_wall = np.zeros(0, np.int64)
        self.wc_elem = np.zeros(0, np.int64)
        self.whist = np.zeros((0, 3))
        self.wside = np.zeros(0, np.int64)
        # per-sphere wear sums exist only when "wear" is an effect
        self.wear_pw_s = np.zeros((S if self.f_wear else 0, max(self.W, 1)))
        self._reset = np.zeros(S, np.bool_)
        self._wall_geo_ref = self.wall_geo.copy()
        self._alloc_pair_out(0)
        self._plan_scatter()
        self._alloc_wall_out(0)

    def _pooled(self, name, n, tail=(), dtype=np.float64, fill=None):
        """A length-n view of a reusable buffer (grown by 25 % when too small, reallocated when
        its row shape or dtype changes); `fill` sets the view's values. The per-contact outputs
        and the rebuild's lists and scratch rows all come from here: allocating them afresh
        page-faulted megabytes at every list rebuild. Outputs are rewritten by the force kernels
        before anything reads them, so reuse needs no zeroing."""
        pool = self.__dict__.setdefault("_pool", {})
        a = pool.get(name)
        if a is None or a.shape[0] < n or a.shape[1:] != tuple(tail) or a.dtype != dtype:
            a = np.zeros((int(n * 1.25) + 16,) + tuple(tail), dtype)
            pool[name] = a
        v = a[:n]
        if fill is not None:
            v[...] = fill
        return v

    def _alloc_pair_out(self, P):
        self.povl = self._pooled("povl", P)
        n = P if self.f_wear else 0
        self.pfn = self._pooled("pfn", n)
        self.pvt = self._pooled("pvt", n)
        self.pvn = self._pooled("pvn", n)

    def _pooled_rows(self, name, n, width, align=64):
        """As `_pooled` for an (n, width) float64 array whose rows start on `align`-byte
        boundaries (width * 8 a multiple of align)."""
        pool = self.__dict__.setdefault("_pool", {})
        a = pool.get(name)
        if a is None or a.shape[0] < n:
            m = int(n * 1.25) + 16
            raw = np.zeros(m * width + align // 8, np.float64)
            off = (-raw.ctypes.data % align) // 8
            a = raw[off:off + m * width].reshape(m, width)
            pool[name] = a
        return a[:n]

    def _plan_scatter(self, cbound=None):
        """Chunks and halo rows of the pair kernel for the current lists (neighbors.scatter_plan),
        and the accumulator: one 64-byte row per sphere (kernels.AC_*) plus one per halo row.
        Made after every rebuild, with chunks cut by the work at that moment, and on restore
        with the saved chunk bounds `cbound` (the order of the force sums depends on them, so
        a resumed run continues bit for bit)."""
        S = self.S
        P = len(self.pj)
        if cbound is None:
            cum = self._pooled("row_work", S + 1, (), np.int64)
            NB.row_work(self.pstart, self.pj, self.spos, self.srad, cum)
            cbound = NB.chunk_bounds(cum, NB.n_chunks(P))
        self.cbound = cbound
        self.tgt = self._pooled("tgt", P, (), np.int64)
        self.hbase = self._pooled("hbase", len(self.cbound), (), np.int64)
        hj = self._pooled("hj", P, (), np.int64)
        H = int(NB.scatter_plan(self.pstart, self.pj, self.cbound, self.tgt, self.hbase, hj,
                                self._pooled("plan_mark", S, (), np.int64),
                                self._pooled("plan_slot", S, (), np.int64)))
        self.hstart = self._pooled("hstart", S + 1, (), np.int64)
        self.hlist = self._pooled("hlist", H, (), np.int64)
        NB.transpose(hj[:H], S, self.hstart, self.hlist)
        self.acc = self._pooled_rows("acc", S + H, K.AC_WIDTH)

    def _alloc_wall_out(self, E):
        self.e_d = self._pooled("e_d", E)
        self.e_cp = self._pooled("e_cp", E, (3,))
        self.e_feat = self._pooled("e_feat", E, (), np.int64)
        self.e_del = self._pooled("e_del", E)
        self.wact = self._pooled("wact", E, (), np.int8)
        n = E if self.f_wear else 0
        self.wfn = self._pooled("wfn", n)
        self.wvt = self._pooled("wvt", n)
        self.wvn = self._pooled("wvn", n)
        self.wcp = self._pooled("wcp", n, (3,))
        self.wnrm = self._pooled("wnrm", n, (3,))
        self.wfv = self._pooled("wfv", n, (3,))

    def _listbuf(self, name, n, tail=(), dtype=np.int64):
        """The neighbour lists a rebuild makes are double-buffered: the old lists are read
        (history transfer) while the new ones are written, and the next rebuild writes over the
        older pair. Arrays a list ever took from elsewhere (restore, reorder) are not pooled."""
        return self._pooled(f"{name}#{self.n_rebuilds & 1}", n, tail, dtype)

    # ------------------------------------------------------------------ lists
    def _rebuild(self):
        """New pair and wall-candidate lists. Every array of size S or P comes from a pool (see
        `_pooled`, `_listbuf`): allocating them afresh page-faulted megabytes per rebuild,
        which showed as a sixth of a mill run's CPU time spent in the kernel."""
        if self.sort_every and self.step_count - self._last_sort_step >= self.sort_every:
            self._sort_bodies()
        S = self.S
        sact = self.active[self.sbody]
        nx, ny, nz = self.nc
        cell = self._pooled("cell", S, (), np.int64)
        cstart = self._pooled("cstart", nx * ny * nz + 1, (), np.int64)
        order = self._pooled("order", S, (), np.int64)
        no = int(NB.cell_sort(self.spos, sact, self.lo, self.inv_h, nx, ny, nz, cell, cstart, order))
        order = order[:no]
        counts = self._pooled("counts", S, (), np.int64, fill=0)
        ps = self._pooled("ps", no, (3,))
        rs = self._pooled("rs", no)
        bs = self._pooled("bs", no, (), np.int64)
        NB.gather_sorted(order, self.spos, self.srad, self.sbody, ps, rs, bs)
        dummy = np.zeros(0, np.int64)
        nobuf = np.zeros((0, 1), np.int32)
        # one pass into fixed-width scratch rows; the second (fill) pass only when a row overflowed
        buf = self._pooled("pair_rows", S, (self._pair_width,), np.int32)
        NB.scan_pairs(False, ps, rs, bs, order, cell, cstart, nx, ny, nz, self.skin, counts,
                      dummy, dummy, dummy, buf)
        pstart = self._listbuf("pstart", S + 1)
        pstart[0] = 0
        np.cumsum(counts, out=pstart[1:])
        P = int(pstart[-1])
        pi = self._listbuf("pi", P)
        pj = self._listbuf("pj", P)
        cmax = int(counts.max()) if S else 0
        if cmax <= self._pair_width:
            NB.compact_rows(buf, counts, pstart, pi, pj)
        else:
            NB.scan_pairs(True, ps, rs, bs, order, cell, cstart, nx, ny, nz, self.skin, counts,
                          pstart, pi, pj, nobuf)
        self._pair_width = _scratch_width(cmax, self._pair_width)
        hist = self._listbuf("phist", P, (3,), np.float64)
        NB.transfer_pairs(self.pstart, self.pj, self.phist, pstart, pj, hist, self._reset)
        self.pstart, self.pi, self.pj, self.phist = pstart, pi, pj, hist
        self._alloc_pair_out(P)
        self._plan_scatter()
        # walls
        if self.W:
            if self.T:
                # static meshes are binned once; moving ones at every rebuild
                mg = self.rmax + self.skin
                if self._static_bins is None:
                    self._static_bins = NB.bin_triangles(self.tri_v, self._tri_static, self.lo,
                                                         self.inv_h, nx, ny, nz, mg)
                if len(self._tri_moving):
                    mb = NB.bin_triangles(self.tri_v, self._tri_moving, self.lo, self.inv_h,
                                          nx, ny, nz, mg)
                    tcstart, tclist = NB.merge_bins(self._static_bins[0], self._static_bins[1], mb[0], mb[1])
                else:
                    tcstart, tclist = self._static_bins
            else:
                tcstart = np.zeros(nx * ny * nz + 1, np.int64)
                tclist = np.zeros(0, np.int64)
            wc = self._pooled("wcounts", S, (), np.int64)      # written for every sphere
            dummy_i = np.zeros(0, np.int64)
            bw = self._pooled("wall_rows", S, (self._wall_width,), np.int32)     # int32: half the memory of the widest rows
            be = self._pooled("elem_rows", S, (self._wall_width,), np.int32)
            NB.wall_candidates(False, self.spos, self.srad, cell, self.wall_type, self.wall_geo,
                               self.analytic_walls, tcstart, tclist, self.tri_v, self.skin,
                               self.wstart, dummy_i, dummy_i, wc, self.tri_wall, bw, be)
            wstart = self._listbuf("wstart", S + 1)
            wstart[0] = 0
            np.cumsum(wc, out=wstart[1:])
            E = int(wstart[-1])
            wc_wall = self._listbuf("wc_wall", E)
            wc_elem = self._listbuf("wc_elem", E)
            wmax = int(wc.max()) if S else 0
            if wmax <= self._wall_width:
                NB.compact_rows2(bw, be, wc, wstart, wc_wall, wc_elem)
            else:
                nb = np.zeros((0, 1), np.int32)
                NB.wall_candidates(True, self.spos, self.srad, cell, self.wall_type, self.wall_geo,
                                   self.analytic_walls, tcstart, tclist, self.tri_v, self.skin,
                                   wstart, wc_wall, wc_elem, wc, self.tri_wall, nb, nb)
            self._wall_width = _scratch_width(wmax, self._wall_width)
            whist = self._listbuf("whist", E, (3,), np.float64)
            wside = self._listbuf("wside", E)
            NB.transfer_walls(self.wstart, self.wc_wall, self.wc_elem, self.whist, self.wside,
                              wstart, wc_wall, wc_elem, whist, wside, self._reset)
            self.wstart, self.wc_wall, self.wc_elem, self.whist, self.wside = wstart, wc_wall, wc_elem, whist, wside
            self._alloc_wall_out(E)
        self.sref[:] = self.spos
        self.disp2[:] = 0.0
        self._wall_state_ref[:] = self._wall_state
        self._wall_geo_ref = self.wall_geo.copy()
        self._reset[:] = False
        self._force_rebuild = False
        self.n_rebuilds += 1

    # ------------------------------------------------------------------ memory order
    _BODY_ARRAYS = ("bpos", "bvel", "bL", "bomega", "bquat", "bF", "bT", "bmass", "binert", "binvI",
                    "active", "btemplate", "bmat", "bfactory", "flag", "body_id")
    _SPHERE_ARRAYS = ("srad", "soff", "smat", "spos", "svel", "sref", "disp2", "sF", "sT", "sovl",
                      "_reset")

    def _sort_bodies(self):
        """Reorder bodies (and their spheres) in memory by the cell of their centre, so that
        neighbours sit close together in every array the force kernels read (as LAMMPS' atom
        sort). Inactive bodies go last in their old order, so factories insert the same ids."""
        self._last_sort_step = self.step_count
        B = self.B
        nx, ny, nz = self.nc
        c = np.floor((self.bpos - self.lo) * self.inv_h).astype(np.int64)
        c = np.clip(c, 0, np.array([nx - 1, ny - 1, nz - 1]))
        key = (c[:, 2] * ny + c[:, 1]) * nx + c[:, 0]
        key = np.where(self.active, key, nx * ny * nz)
        bp = np.argsort(key, kind="stable")
        if np.array_equal(bp, np.arange(B)):
            return
        self._apply_body_perm(bp)
        self.n_sorts += 1

    def _apply_body_perm(self, bp):
        """Slot b takes the body now in slot bp[b]; spheres, neighbour rows and histories follow.
        Only what a rebuild carries over is permuted (rows, partners, histories, wall sides):
        both callers replace the scatter plan and the per-contact outputs right after
        (`_rebuild` builds new ones, `restore` loads them)."""
        ns = np.diff(self.bs_start)
        ns_new = ns[bp]
        start_new = np.zeros(self.B + 1, np.int64)
        np.cumsum(ns_new, out=start_new[1:])
        S = self.S
        sp = np.repeat(self.bs_start[:-1][bp] - start_new[:-1], ns_new) + np.arange(S, dtype=np.int64)
        inv = np.empty(S, np.int64)
        inv[sp] = np.arange(S, dtype=np.int64)
        for k in self._BODY_ARRAYS:
            setattr(self, k, np.ascontiguousarray(getattr(self, k)[bp]))
        for k in self._SPHERE_ARRAYS:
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
        self.pstart = pst
        # wall candidate rows move with their sphere
        cnt = np.diff(self.wstart)[sp]
        wst = np.zeros(S + 1, np.int64)
        np.cumsum(cnt, out=wst[1:])
        src = np.empty(int(wst[-1]), np.int64)
        NB.permute_rows(self.wstart, sp, wst, src)
        for k in ("wc_wall", "wc_elem", "whist", "wside"):
            setattr(self, k, np.ascontiguousarray(getattr(self, k)[src]))
        self.wstart = wst
        self._force_rebuild = True
        self._last_good = self.light_snapshot()

    def slots_of(self, ids):
        """Memory slots of the bodies with these ids (identity unless `sort_every` is on)."""
        inv = np.empty(self.B, np.int64)
        inv[self.body_id] = np.arange(self.B, dtype=np.int64)
        return inv[np.asarray(ids, np.int64)]

    def _need_rebuild(self):
        if self._force_rebuild:
            return True
        dmax = math.sqrt(self._dmax2)           # max of disp2, from first_half
        if 2.0 * dmax > self.skin:
            return True
        if self._moving_walls and dmax + self._wall_disp() > self.skin:
            return True
        return False

    # ------------------------------------------------------------------ factories
    def _insert_due(self, initial=False):
        d = self.scene.data
        for fi, f in enumerate(d["factories"]):
            if self.t + 1e-15 < f["start"]:
                continue
            if f["rate"] is None:
                target = f["count"]
            else:
                target = min(f["count"], int(math.floor(f["rate"] * (self.t - f["start"]))) + 1)
            n = target - self._fac_inserted[fi]
            if n <= 0:
                continue
            ids = np.nonzero((self.bfactory == fi) & ~self.active)[0][:n]
            if not len(ids):
                continue
            tkey = self.template_keys[self.btemplate[ids[0]]]
            t = self.templates[tkey]
            lo, hi = region_bounds(f["region"])
            m = 2 * t.bounding_radius + self.skin
            act = self.active[self.sbody]
            near = act & np.all(self.spos > lo - m, axis=1) & np.all(self.spos < hi + m, axis=1)
            rng = np.random.default_rng([d["simulation"]["seed"], f["seed"], self.step_count])
            cen, qs = place_bodies(rng, f["region"], len(ids), t.offsets, t.radii, t.bounding_radius,
                                   np.ascontiguousarray(self.spos[near]),
                                   np.ascontiguousarray(self.srad[near]), f["max_tries"],
                                   orient=t.n_spheres > 1)
            k = len(cen)
            if k < len(ids) and f["rate"] is None:
                raise SceneError(f"{self.scene.fname}: factories[{fi}] ({f['name']}): placed only "
                                 f"{self._fac_inserted[fi] + k} of {f['count']} bodies in its region; "
                                 "enlarge the region, lower count, or give a rate")
            use = ids[:k]
            self.bpos[use] = cen
            self.bquat[use] = qs
            self.bvel[use] = f["velocity"]
            self.bL[use] = 0.0
            self.bomega[use] = 0.0
            self.bF[use] = 0.0
            self.bT[use] = 0.0
            self.active[use] = True
            self._place_spheres(use)
            self._fac_inserted[fi] += k
            if k:
                self._force_rebuild = True

    # ------------------------------------------------------------------ public API
    @property
    def n_active(self):
        return int(self.active.sum())

    @property
    def n_spheres_active(self):
        return int(self.active[self.sbody].sum())

    def wall_index(self, name):
        for w in self.walls:
            if w.name == name:
                return w.index
        raise KeyError(name)

    def add_callback(self, fn, every=1):
        self.callbacks.append((fn, max(1, int(every))))

    def relocate(self, ids, new_pos, new_vel=None, new_omega=None):
        ids = np.atleast_1d(np.asarray(ids, np.int64))
        self.bpos[ids] = np.asarray(new_pos, float).reshape(len(ids), 3)
        self.bvel[ids] = 0.0 if new_vel is None else np.asarray(new_vel, float).reshape(len(ids), 3)
        self.bF[ids] = 0.0
        self.bT[ids] = 0.0
        for k, b in enumerate(ids):
            w = np.zeros(3) if new_omega is None else np.asarray(new_omega, float).reshape(len(ids), 3)[k]
            self._set_omega(b, w)
        self._place_spheres(ids)
        for b in ids:
            self._reset[self.bs_start[b]:self.bs_start[b + 1]] = True
        self._force_rebuild = True

    def remove(self, ids):
        ids = np.atleast_1d(np.asarray(ids, np.int64))
        self.active[ids] = False
        self.bvel[ids] = 0.0
        self.bL[ids] = 0.0
        self.bomega[ids] = 0.0
        for b in ids:
            self._reset[self.bs_start[b]:self.bs_start[b + 1]] = True
        self._force_rebuild = True

    def step(self, n=1):
        numba.set_num_threads(self.threads)
        for _ in range(n):
            self._step()

    def _step(self):
        dt = self.dt
        self._dmax2 = K.call(K.first_half, 2, self.clumps, self.f_grav, self.active, self.bpos, self.bvel, self.bL,
                     self.bomega, self.bquat, self.bF, self.bT, self.bmass, self.binert,
                     self.bs_start, self.soff, self.spos, self.svel, self.sref, self.disp2,
                     self.g, dt)
        tn = self.t + dt
        if self._moving_walls:
            self._update_walls(tn, only_moving=self._mesh_placed)
        if self._need_rebuild():
            self._rebuild()
        ov = self._forces()
        fl = K.call(K.second_half, 2, self.clumps, self.f_grav, self.active, self.bpos, self.bvel, self.bL,
                      self.bomega, self.bquat, self.bF, self.bT, self.bmass, self.binert,
                      self.bs_start, self.spos, self.sF, self.sT, self.g, dt, self.lo, self.hi,
                      self.flag)
        self.t = tn
        self.step_count += 1
        self._guard(fl, ov)

    def _forces(self):
        """Contact forces of the current configuration (the scene's effects only). Returns the
        deepest overlap / radius (max of sovl)."""
        dt = self.dt
        K.call(K.pair_forces, 4, self.f_tang, self.f_cap, self.f_roll, self.f_wear, self.cbound,
                      self.tgt, self.hbase, self.pstart, self.pj, self.phist, self.spos, self.srad,
                      self.sbody, self.smat, self.svel, self.bomega, self.bmass, self.binvI,
                      self.tab, self.attract, dt, self.acc, self.povl, self.pfn, self.pvt, self.pvn)
        return K.call(K.sphere_forces, 4, self.f_tang, self.f_cap, self.f_roll, self.f_wear, self.has_mesh,
                        self.hstart, self.hlist, self.acc,
                        self.wstart, self.wc_wall, self.wc_elem, self.whist, self.wside,
                        self.wall_type, self.wall_mat, self.wall_geo, self.wall_vel, self.wall_om,
                        self.wall_pt, self.tri_v, self.tri_n, self.tri_vid, self.e_d, self.e_cp,
                        self.e_feat, self.e_del, self.spos, self.srad, self.sbody, self.smat, self.svel,
                        self.bomega, self.bmass, self.binvI, self.tab, self.attract, dt,
                        self.sF, self.sT, self.sovl, self.wfn, self.wvt, self.wvn, self.wcp,
                        self.wnrm, self.wfv, self.wact, self.wear_pp_s, self.wear_pw_s)

    def _guard(self, fl, ov):
        """fl: largest body flag (second_half), ov: deepest overlap / radius (sphere_forces)."""
        if fl == 0 and ov <= self.max_overlap:
            if self.step_count % 200 == 0 or self._last_good is None:
                self._last_good = self.light_snapshot()
            return
        if fl == 2 and ov <= self.max_overlap and self.on_leave == "remove":
            gone = np.nonzero(self.flag == 2)[0]
            self.remove(gone)
            if np.all(self.flag[self.active] == 0):
                return
        speed = np.linalg.norm(self.bvel, axis=1)
        vmax = float(np.nanmax(np.where(self.active, speed, 0.0))) if self.B else 0.0
        if fl == 1:
            b = int(np.nonzero(self.flag == 1)[0][0])
            cause = "NaN in position/velocity"
        elif ov > self.max_overlap:
            s = int(np.argmax(self.sovl))
            b = int(self.sbody[s])
            cause = (f"overlap {ov:.3g} x radius (limit simulation.max_overlap_fraction = "
                     f"{self.max_overlap:g})")
        else:
            b = int(np.nonzero(self.flag == 2)[0][0])
            cause = f"body left the domain {self.lo.tolist()} .. {self.hi.tolist()}"
        tc_hint = (f"dt = {self.dt:g} s is {self.dt / self.t_rayleigh:.2f} x the Rayleigh time; "
                   f"fastest body {vmax:.3g} m/s")
        frac = self.scene.data["simulation"]["dt_max_fraction"]
        likely = "dt too large or speed too high" if fl != 2 else (
            "a wall missing or too soft, speed too high, or simulation.domain too small "
            "(or set simulation.on_leave = \"remove\")")
        if self.dt > frac * self.t_rayleigh:
            likely = f"dt too large (forced above {frac:g} x the Rayleigh time); or " + likely
        slot = b
        b = int(self.body_id[slot])
        msg = (f"unstable at step {self.step_count} (t = {self.t:.6g} s): body {b}: {cause}. "
               f"Likely cause: {likely} ({tc_hint}); body {b} at "
               f"{np.round(self.bpos[slot], 6).tolist()} moving {np.round(self.bvel[slot], 4).tolist()} m/s")
        raise InstabilityError(msg, step=self.step_count, body=b, cause=cause,
                               last_good=self._last_good)

    # ------------------------------------------------------------------ contacts
    def contacts(self) -> ContactSample | None:
        if not self.f_wear:
            return None
        act = np.nonzero(self.povl > 0)[0]
        i = self.pi[act]
        j = self.pj[act]
        dvec = self.spos[j] - self.spos[i]
        dist = np.linalg.norm(dvec, axis=1)
        n = dvec / np.where(dist > 0, dist, 1.0)[:, None]
        delta = self.srad[i] + self.srad[j] - dist
        pt = self.spos[i] + n * (self.srad[i] - 0.5 * delta)[:, None]
        we = np.nonzero(self.wact == 1)[0]
        owner = np.repeat(np.arange(self.S), np.diff(self.wstart))[we]
        wall = self.wc_wall[we]
        elem = np.where(self.wall_type[wall] == 2, self.wc_elem[we] - self.tri_offset[wall], -1)
        npp = len(act)
        bid = self.body_id
        return ContactSample(
            body_i=bid[np.concatenate([self.sbody[i], self.sbody[owner]])],
            body_j=np.concatenate([bid[self.sbody[j]], np.full(len(we), -1, np.int64)]),
            wall=np.concatenate([np.full(npp, -1, np.int64), wall]),
            element=np.concatenate([np.full(npp, -1, np.int64), elem]),
            sphere_i=np.concatenate([i, owner]),
            sphere_j=np.concatenate([j, np.full(len(we), -1, np.int64)]),
            point=np.concatenate([pt, self.wcp[we]]),
            normal=np.concatenate([n, self.wnrm[we]]),
            fn=np.concatenate([self.pfn[act], self.wfn[we]]),
            vt=np.concatenate([self.pvt[act], self.wvt[we]]),
            vn=np.concatenate([self.pvn[act], self.wvn[we]]),
            # force on the sphere as a vector: wall contacts only (pair contacts: NaN)
            force=np.concatenate([np.full((npp, 3), np.nan), self.wfv[we]]))

    def n_contacts(self):
        return int((self.povl > 0).sum() + (self.wact == 1).sum())

    # ------------------------------------------------------------------ run
    def run(self, duration, observers=(), sample_every=10, progress=False, checkpoint=None,
            checkpoint_every=0.0, on_frame=None, frame_every=0.0):
        """Advance by `duration` seconds of simulated time."""
        nsteps = int(round(duration / self.dt))
        sample_every = max(1, int(sample_every))
        bar = None
        if progress:
            from .progress import make_progress
            bar = make_progress(nsteps)       # a bar on a terminal, plain lines in a log
        ck_steps = int(round(checkpoint_every / self.dt)) if checkpoint_every else 0
        fr_steps = int(round(frame_every / self.dt)) if frame_every else 0
        numba.set_num_threads(self.threads)
        t0 = time.perf_counter()
        last_upd = 0
        last_bar = t0
        try:
            for k in range(nsteps):
                self._step()
                if self.scene.data["factories"] and self.step_count % 20 == 0:
                    self._insert_due()
                for fn, every in self.callbacks:
                    if self.step_count % every == 0:
                        fn(self)
                if observers and self.step_count % sample_every == 0:
                    c = self.contacts()
                    if c is not None and self.T:
                        m = c.wall >= 0
                        mm = m & (c.element >= 0)
                        np.add.at(self.tri_wear, c.element[mm] + self.tri_offset[c.wall[mm]],
                                  c.fn[mm] * c.vt[mm] * self.dt * sample_every)
                    for ob in observers:
                        ob.on_sample(self, c)
                if fr_steps and on_frame and self.step_count % fr_steps == 0:
                    on_frame(self)
                if ck_steps and checkpoint and self.step_count % ck_steps == 0:
                    self.save_checkpoint(checkpoint)
                if bar is not None and (k == nsteps - 1 or (k & 63) == 0
                                        and time.perf_counter() - last_bar > 0.5):
                    last_bar = time.perf_counter()
                    el = last_bar - t0
                    bar.set_postfix_str(f"t={self.t:.4g}s {self.n_active * (k + 1) / max(el, 1e-9):.3g} particle-steps/s")
                    bar.update(k + 1 - last_upd)
                    last_upd = k + 1
        finally:
            self.wall_clock += time.perf_counter() - t0
            if bar is not None:
                bar.close()
        for ob in observers:
            if hasattr(ob, "on_end"):
                ob.on_end(self)
        return self

    # ------------------------------------------------------------------ state I/O
    _STATE = ("bpos", "bvel", "bL", "bomega", "bquat", "bF", "bT", "active", "spos", "svel",
              "sref", "disp2", "pstart", "pi", "pj", "phist", "wstart",
              "wc_wall", "wc_elem", "whist", "wside", "wear_pp_s", "wear_pw_s", "tri_wear",
              "povl", "wact", "sovl")

    def light_snapshot(self):
        """Body state only (what the stability guard keeps as the last good state)."""
        d = {k: getattr(self, k).copy() for k in ("bpos", "bvel", "bomega", "bquat", "bL", "active", "body_id")}
        d["t"] = self.t
        d["step_count"] = self.step_count
        return d

    def snapshot(self):
        d = {k: getattr(self, k).copy() for k in self._STATE}
        d["t"] = self.t
        d["step_count"] = self.step_count
        d["fac_inserted"] = np.array(self._fac_inserted, np.int64)
        d["wall_state_ref"] = self._wall_state_ref.copy()
        d["wall_geo_ref"] = self._wall_geo_ref.copy()
        d["force_rebuild"] = self._force_rebuild
        d["wall_phase"] = self.wall_phase.copy()
        d["body_id"] = self.body_id.copy()
        d["last_sort_step"] = self._last_sort_step
        d["cbound"] = self.cbound.copy()
        return d

    def restore(self, d):
        # shapes are checked: the kernels do not bounds-check, a mismatched state must not reach them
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
        if "body_id" in d:
            bid = np.asarray(d["body_id"], np.int64)
            if len(bid) != self.B or not np.array_equal(np.sort(bid), np.arange(self.B)):
                raise ValueError("state's body ids do not match the scene")
            if not np.array_equal(bid, self.body_id):
                # the saved slots hold bodies body_id[b]: lay the scene's bodies out the same way
                inv = np.empty(self.B, np.int64)
                inv[self.body_id] = np.arange(self.B, dtype=np.int64)
                self._apply_body_perm(inv[bid])
            self._last_sort_step = int(d.get("last_sort_step", 0))
        for k in self._STATE:
            setattr(self, k, np.array(d[k]))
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
        self._fac_inserted = [int(x) for x in d["fac_inserted"]]
        self._wall_state_ref = np.array(d["wall_state_ref"])
        self._wall_geo_ref = np.array(d["wall_geo_ref"])
        self._force_rebuild = bool(d["force_rebuild"])
        if "wall_phase" in d:
            self.wall_phase = np.array(d["wall_phase"], float)
        P = len(self.pi)
        povl, wact = self.povl, self.wact
        self._alloc_pair_out(P)
        cb = np.asarray(d["cbound"], np.int64) if "cbound" in d else None
        if cb is not None and not (cb.ndim == 1 and len(cb) >= 2 and cb[0] == 0 and cb[-1] == self.S
                                   and np.all(np.diff(cb) >= 0)):
            raise ValueError("state's pair-kernel chunks (cbound) do not match the scene")
        self._plan_scatter(cb)          # a state saved without chunk bounds: cut afresh
        self._alloc_wall_out(len(self.wc_wall))
        self.povl[:] = povl
        self.wact[:] = wact
        self._reset = np.zeros(self.S, np.bool_)
        self._update_walls(self.t)
        # forces of the last step are needed for the first half kick: bF/bT are in the state
        self._last_good = self.light_snapshot()

    def save_checkpoint(self, path):
        d = self.snapshot()
        tmp = str(path) + ".tmp.npz"
        np.savez(tmp, **d)
        import os
        os.replace(tmp, path)

    def load_checkpoint(self, path):
        """Restore from ``save_checkpoint``'s file; an unreadable file raises ValueError naming it."""
        import zipfile
        try:
            with np.load(path, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{path}: not a readable checkpoint (truncated, edited or not an .npz: "
                             f"{str(exc).splitlines()[0]}); rerun without --resume") from None
        self.restore(d)

    def summary(self):
        from importlib.metadata import PackageNotFoundError, version
        try:
            ver = version("ricemill")
        except PackageNotFoundError:
            ver = "unknown"
        pss = self.n_active * self.step_count / self.wall_clock if self.wall_clock > 0 else 0.0
        return {"format_version": 1, "ricemill_version": ver, "scene": self.scene.name,
                "dt": self.dt, "steps": self.step_count, "simulated_s": self.t,
                "wall_s": self.wall_clock, "particle_steps_per_s": pss,
                "n_particles": self.n_active, "n_spheres": self.n_spheres_active,
                "effects": self.effects, "rayleigh_time_s": self.t_rayleigh,
                "dt_over_rayleigh": self.dt / self.t_rayleigh, "neighbour_rebuilds": self.n_rebuilds,
                "n_contacts": self.n_contacts(), "threads": self.threads}


def scene_template(t: dict):
    """The particle template of a scene's [[templates]] entry."""
    if t["type"] == "sphere":
        return sphere_template(t["name"], t["radius"])
    if t["type"] == "ellipsoid":
        return ellipsoid_template(t["name"], t["long"], t["short"], t["n_spheres"])
    return spheres_template(t["name"], t["spheres"])


_ZERO3 = np.zeros(3)      # shared constants of _update_walls: never written to
_EYE3 = np.eye(3)


def _scratch_width(seen: int, width: int) -> int:
    """Width of the one-pass scratch rows for the next rebuild: grows (to 1.5 x the longest row
    seen) after an overflow, never shrinks below 8; memory S x width x 4-8 bytes, transient."""
    if seen > width:
        return int(max(8, math.ceil(1.5 * seen)))
    return width


def _quat_to_mat(q):
    q0, q1, q2, q3 = q
    return np.array([[1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                     [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
                     [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)]])


def _mat_to_quat(R):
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


def _qmul(a, b):
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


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
        fn = _load_callable(w["builder"], f"{what}.builder")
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
