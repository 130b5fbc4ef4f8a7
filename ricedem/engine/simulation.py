"""The stepping loop: one time step, the stability guard, observers, callbacks.

`Simulation(scene)` builds the run's state (state.py) from a resolved scene: bodies
(bodies.py), walls (walls.py), domain and insertion (domain.py); `run(duration)` steps it,
rebuilding neighbour lists (lists.py) when the skin is used up. Files are written by the
caller (ricedem/output, ricedem/run.py): the engine itself reads only a scene's
`simulation.initial_state` (state_file.py).
"""
from __future__ import annotations

import time

import numba
import numpy as np
from numba.core import event as nb_event

from ..contact.effects import KernelFlags
from ..contact.params import pair_table
from ..scene import Scene, SceneError
from . import kernels as K
from . import lists, warmup
from .bodies import build_bodies, place_spheres, scene_template, set_omega
from .buffers import Pool
from .domain import check_dt, insert_due, rayleigh_limit, setup_domain
from .errors import InstabilityError
from .state import EngineState
from .views import ContactSample, Spheres, State, contact_sample
from .walls import WallInfo, build_walls, update_walls

__all__ = ["Simulation", "ContactSample", "WallInfo", "scene_template"]


COMPILE_NOTE_S = 0.5     # a step that compiled this long is left out of the bar's rate and ETA


class Simulation(EngineState):
    """A scene's run: its state arrays (EngineState) and the loop that advances them."""

    def __init__(self, scene: Scene, threads: int | None = None):
        d = scene.data
        sim = d["simulation"]
        self.flags = KernelFlags.of(sim["effects"])
        super().__init__(self.flags.wear)
        K.prepare_cache()
        self.scene = scene
        self.dt = float(sim["dt"])
        self.effects = sorted(set(sim["effects"]))
        self.f_tang, self.f_cap, self.f_roll = self.flags.tang, self.flags.cap, self.flags.roll
        self.f_grav = self.flags.grav
        self.attract = bool(sim["normal_attraction"])
        self.g = np.asarray(sim["gravity"], float)
        self.max_overlap = float(sim["max_overlap_fraction"])
        self.on_leave = sim["on_leave"]
        self.sort_every = int(sim.get("sort_every") or 0)
        self.callbacks = []
        self.wall_clock = 0.0       # seconds in run(), this process
        self.compile_clock = 0.0    # of them compiling kernels (with loading the flag-specialised
                                    # ones from Numba's cache) or waiting for the compile helper
        self.steps_run = 0          # steps run by run() in this process (a resumed run's are fewer)
        self.helper_wait = 0.0      # seconds waited for the compile helper
        self.pool = Pool()
        # materials and the per-pair table of contact constants
        self.materials = [m["name"] for m in d["materials"]]
        self.midx = {n: i for i, n in enumerate(self.materials)}
        inter = {(self.midx[it["pair"][0]], self.midx[it["pair"][1]]): it for it in d["interactions"]}
        self.tab = pair_table(d["materials"], inter, attract=self.attract)
        self.templates = {t["name"]: scene_template(t) for t in d["templates"]}
        self.template_names = list(self.templates)

        build_bodies(self, d, self.templates, self.midx)
        build_walls(self, d["walls"], scene.fname, self.midx)
        setup_domain(self, d)
        best = rayleigh_limit(self, d, self.materials)
        self.t_rayleigh = best[0]
        check_dt(self.dt, best, sim, scene.fname)
        self.compile_helper = warmup.start(self)    # force kernels compiled beside us (cold cache)
        self.alloc_lists()
        lists.alloc_pair_out(self, self.pool, 0)
        lists.plan_scatter(self, self.pool)
        lists.alloc_wall_out(self, self.pool, 0)
        self.rng = np.random.default_rng(sim["seed"])
        self.fac_inserted = [0] * len(d["factories"])
        self.initial_state_meta = None
        if sim.get("initial_state"):
            # warm start: every body placed from a saved state; factories count as done
            from .state_file import StateFileError, apply_state
            try:
                self.initial_state_meta = apply_state(self, sim["initial_state"])
            except StateFileError as exc:
                raise SceneError(f"{scene.fname}: simulation.initial_state: {exc}") from None
            self.fac_inserted = [f["count"] for f in d["factories"]]
            self.update_walls(0.0)
            self.wall_state_ref[:] = self.wall_state
            if sim.get("initial_state_fit") == "relocate":
                from .fit import cut_bodies, relocate
                n = relocate(self, cut_bodies(self), d, self.templates, scene.fname)
                self.initial_state_meta = dict(self.initial_state_meta, relocated=n)
        else:
            insert_due(self, d, self.templates, scene.fname)
        # small systems run faster on one thread (starting the parallel regions costs more than
        # the work). With OpenMP the crossover on 2 cores is 500-1000 spheres (docs/performance.md)
        self.threads = int(threads) if threads else (1 if self.S < 1000 else numba.config.NUMBA_NUM_THREADS)
        self.state = State(self)
        self.spheres = Spheres(self)
        self.last_good = self.light_snapshot()

    # ------------------------------------------------------------------ changes between steps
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

    def set_threads(self, n: int) -> None:
        """Run on n threads from the next step on (results are the same for any n)."""
        n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
        if n != self.threads:
            self.threads = n
            numba.set_num_threads(n)

    def add_callback(self, fn, every=1):
        self.callbacks.append((fn, max(1, int(every))))

    def update_walls(self, t, only_moving=False):
        """Place the walls at time t (see walls.update_walls)."""
        update_walls(self, self.scene.data["walls"], t, only_moving)

    def rebuild_lists(self):
        """New neighbour lists now (the loop rebuilds by itself when the skin is used up)."""
        lists.rebuild(self, self.pool, self.sort_every)

    def request_rebuild(self):
        """Rebuild the neighbour lists before the next force call."""
        self.force_rebuild = True

    def set_omega(self, b, w):
        """Give body slot b the world angular velocity w."""
        set_omega(self, b, w)

    def place_spheres(self, bodies=None):
        """Sphere positions and velocities from their bodies (all, or the given slots)."""
        place_spheres(self, bodies)

    def relocate(self, ids, new_pos, new_vel=None, new_omega=None):
        ids = np.atleast_1d(np.asarray(ids, np.int64))
        self.bpos[ids] = np.asarray(new_pos, float).reshape(len(ids), 3)
        self.bvel[ids] = 0.0 if new_vel is None else np.asarray(new_vel, float).reshape(len(ids), 3)
        self.bF[ids] = 0.0
        self.bT[ids] = 0.0
        for k, b in enumerate(ids):
            w = np.zeros(3) if new_omega is None else np.asarray(new_omega, float).reshape(len(ids), 3)[k]
            set_omega(self, b, w)
        place_spheres(self, ids)
        for b in ids:
            self.reset[self.bs_start[b]:self.bs_start[b + 1]] = True
        self.force_rebuild = True

    def remove(self, ids):
        ids = np.atleast_1d(np.asarray(ids, np.int64))
        self.active[ids] = False
        self.bvel[ids] = 0.0
        self.bL[ids] = 0.0
        self.bomega[ids] = 0.0
        for b in ids:
            self.reset[self.bs_start[b]:self.bs_start[b + 1]] = True
        self.force_rebuild = True

    # ------------------------------------------------------------------ one step
    def step(self, n=1):
        numba.set_num_threads(self.threads)
        for _ in range(n):
            self._step()

    def _step(self):
        dt = self.dt
        fl = self.flags
        self.dmax2 = K.call(K.first_half, 2, self.clumps, fl.grav, self.active, self.bpos, self.bvel, self.bL,
                            self.bomega, self.bquat, self.bF, self.bT, self.bmass, self.binert,
                            self.bs_start, self.soff, self.spos, self.svel, self.sref, self.disp2,
                            self.g, dt)
        tn = self.t + dt
        if self.moving_walls:
            update_walls(self, self.scene.data["walls"], tn, only_moving=self.mesh_placed)
        if lists.need_rebuild(self):
            lists.rebuild(self, self.pool, self.sort_every)
        ov = self.compute_forces()
        flag = K.call(K.second_half, 2, self.clumps, fl.grav, self.active, self.bpos, self.bvel, self.bL,
                      self.bomega, self.bquat, self.bF, self.bT, self.bmass, self.binert,
                      self.bs_start, self.spos, self.sF, self.sT, self.g, dt, self.lo, self.hi,
                      self.flag)
        self.t = tn
        self.step_count += 1
        self._guard(flag, ov)

    def compute_forces(self):
        """Contact forces of the current configuration (the scene's effects only). Returns the
        deepest overlap / radius (max of sovl)."""
        dt = self.dt
        fl = self.flags
        if self.compile_helper is not None:
            if self.skin_test == "touch":
                lists.compile_touch(self)       # while the helper compiles the force kernels
            t0 = time.perf_counter()
            self.compile_helper.wait()
            self.helper_wait += time.perf_counter() - t0
            self.compile_helper = None
        pshare, wshare = self.share_factors() if fl.share else (self.no_share, self.no_share)
        K.call(K.pair_forces, 5, fl.tang, fl.cap, fl.roll, fl.wear, fl.share, self.cbound,
               self.tgt, self.hbase, self.pstart, self.pj, self.phist, self.spos, self.srad,
               self.sbody, self.smat, self.svel, self.bomega, self.bmass, self.binvI,
               self.tab, self.attract, dt, self.acc, self.povl, self.pfn, self.pvt, self.pvn, self.pnew,
               self.ptouch, pshare)
        return K.call(K.sphere_forces, 5, fl.tang, fl.cap, fl.roll, fl.wear, fl.share, self.has_mesh,
                      self.hstart, self.hlist, self.acc,
                      self.wstart, self.wc_wall, self.wc_elem, self.whist, self.wside,
                      self.wall_type, self.wall_mat, self.wall_geo, self.wall_vel, self.wall_om,
                      self.wall_pt, self.tri_v, self.tri_n, self.tri_vid, self.e_d, self.e_cp,
                      self.e_feat, self.e_del, self.spos, self.srad, self.sbody, self.smat, self.svel,
                      self.bomega, self.bmass, self.binvI, self.tab, self.attract, dt,
                      self.sF, self.sT, self.sovl, self.wfn, self.wvt, self.wvn, self.wcp,
                      self.wnrm, self.wfv, self.wact, self.wnew, self.wtouch, self.wear_pp_s, self.wear_pw_s,
                      wshare)

    def share_factors(self):
        """Effect "shared_damping": each contact's share of its body pair's dashpot mass
        (kernels/share.py), in pooled arrays."""
        B, W, pool = self.B, max(self.W, 1), self.pool
        ps = pool.get("pshare", len(self.pj))
        ws = pool.get("wshare", len(self.wc_wall))
        over = K.share_factors(self.bs_start, self.sbody, self.pstart, self.pj, self.ptouch,
                               self.wstart, self.wc_wall, self.wtouch,
                               pool.get("share_b", B, (K.MAX_PARTNERS,), np.int64),
                               pool.get("share_n", B, (), np.int64),
                               pool.get("share_c", B, (K.MAX_PARTNERS,), np.int64),
                               pool.get("share_w", B, (W,), np.int64), ps, ws)
        if over:
            raise RuntimeError(f"shared_damping: {over} bodies touch more than {K.MAX_PARTNERS} "
                               "other bodies at once; the effect cannot count their contacts "
                               "(remove \"shared_damping\" from simulation.effects)")
        return ps, ws

    def _guard(self, fl, ov):
        """fl: largest body flag (second_half), ov: deepest overlap / radius (sphere_forces)."""
        if fl == 0 and ov <= self.max_overlap:
            if self.step_count % 200 == 0 or self.last_good is None:
                self.last_good = self.light_snapshot()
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
                               last_good=self.last_good)

    # ------------------------------------------------------------------ contacts
    def contacts(self) -> ContactSample | None:
        return contact_sample(self)

    def n_contacts(self):
        return int((self.povl > 0).sum() + (self.wact == 1).sum())

    # ------------------------------------------------------------------ run
    def run(self, duration, observers=(), sample_every=10, progress=False, on_frame=None,
            frame_every=0.0, on_checkpoint=None, checkpoint_every=0.0):
        """Advance by `duration` seconds of simulated time. Every `sample_every` steps the
        observers get the contact sample (ricedem.stats.archard.MeshWear among them charges the
        mesh wear); `on_frame(sim)` and
        `on_checkpoint(sim)` are called every `frame_every` / `checkpoint_every` seconds."""
        nsteps = int(round(duration / self.dt))
        sample_every = max(1, int(sample_every))
        bar = None
        if progress:
            from .progress import exclude_time, make_progress, say_on
            bar = make_progress(nsteps)       # a bar on a terminal, plain lines in a log
        ck_steps = int(round(checkpoint_every / self.dt)) if checkpoint_every else 0
        fr_steps = int(round(frame_every / self.dt)) if frame_every else 0
        numba.set_num_threads(self.threads)
        t0 = time.perf_counter()
        last_upd = 0
        last_bar = t0
        # Numba's "numba:compile" events, the outermost of nested ones timed: a compilation (a
        # cache miss; for the kernels specialised on literal flags, whose first typing is retried
        # with the flags inside the event, also their load from the cache: 1.5 s for the mill's
        # four), plus the waits for the compile helper
        clock = nb_event.TimingListener()
        wait0 = self.helper_wait

        def compiled_so_far():      # of this run
            return (clock.duration if clock.done else 0.0) + self.helper_wait - wait0

        compiled = 0.0              # of this run, as far as the bar has been told
        try:
            with nb_event.install_listener("numba:compile", clock):
                for k in range(nsteps):
                    self._step()
                    self.steps_run += 1
                    if self.scene.data["factories"] and self.step_count % 20 == 0:
                        insert_due(self, self.scene.data, self.templates, self.scene.fname)
                    for fn, every in self.callbacks:
                        if self.step_count % every == 0:
                            fn(self)
                    if observers and self.step_count % sample_every == 0:
                        c = self.contacts()
                        for ob in observers:
                            ob.on_sample(self, c)
                    if fr_steps and on_frame and self.step_count % fr_steps == 0:
                        on_frame(self)
                    if ck_steps and on_checkpoint and self.step_count % ck_steps == 0:
                        on_checkpoint(self)
                    if bar is not None:
                        now_compiled = compiled_so_far()
                        if now_compiled - compiled > COMPILE_NOTE_S:     # compiled since the last note
                            exclude_time(bar, now_compiled - compiled)
                            say_on(bar, f"ricedem: {now_compiled:.1f} s compiling kernels so far (once per "
                                "effect set with an empty Numba cache); the rate and ETA leave it out")
                            compiled = now_compiled
                        if k == nsteps - 1 or (k & 63) == 0 and time.perf_counter() - last_bar > 0.5:
                            last_bar = time.perf_counter()
                            el = max(last_bar - t0 - compiled, 1e-9)
                            bar.set_postfix_str(f"t={self.t:.4g}s {self.n_active * (k + 1) / el:.3g} "
                                                "particle-steps/s")
                            bar.update(k + 1 - last_upd)
                            last_upd = k + 1
        finally:
            spent = time.perf_counter() - t0
            self.wall_clock += spent
            # the listener is process-wide: never more than the run's own time
            self.compile_clock += min(compiled_so_far(), spent)
            if bar is not None:
                bar.close()
        for ob in observers:
            if hasattr(ob, "on_end"):
                ob.on_end(self)
        return self

    # ------------------------------------------------------------------ restore
    def restore(self, d):
        """Continue from a `snapshot()` (bit for bit: the saved chunk bounds are reused)."""
        povl, wact = np.array(d["povl"]), np.array(d["wact"])
        self.restore_arrays(d)
        lists.alloc_pair_out(self, self.pool, len(self.pi))
        cb = np.asarray(d["cbound"], np.int64) if "cbound" in d else None
        if cb is not None and not (cb.ndim == 1 and len(cb) >= 2 and cb[0] == 0 and cb[-1] == self.S
                                   and np.all(np.diff(cb) >= 0)):
            raise ValueError("state's pair-kernel chunks (cbound) do not match the scene")
        lists.plan_scatter(self, self.pool, cb)     # a state saved without chunk bounds: cut afresh
        lists.alloc_wall_out(self, self.pool, len(self.wc_wall))
        self.povl[:] = povl
        self.wact[:] = wact
        self.update_walls(self.t)
        # forces of the last step are needed for the first half kick: bF/bT are in the state
        self.last_good = self.light_snapshot()
