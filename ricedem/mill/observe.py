"""The mill's observer: plugged into ``ricedem simulate`` by the scene's
``[[observers]] factory = "ricedem.mill.observe:make_observer"``.

The run procedure of the seed's section 3.2 is in the scene (grains
generated in the hopper with the shaft at rest, the shaft starting at
``motion.start`` once they have settled); this observer

1. records the mean particle speed and the contact count over the whole run
   (timeseries.csv, the seed's Fig. 3);
2. from the shaft start on, samples every contact every ``sample_every``
   steps into :class:`ricedem.stats.ContactStatistics`;
3. at the end detects the macroscopic steady state from the mean speed
   (:func:`ricedem.stats.detect_steady_state`), averages only after it and
   writes regions.csv, porosity.csv, velocity_pdf.csv, grain_wear.csv,
   grain_wear_convergence.csv (the per-grain wear's spread against the
   window length, :mod:`ricedem.stats.circulation`) and the mill's part of
   summary.json; with ``wear_profile = true`` also wear_profile.csv: the
   wear charged to each sphere of the grain's clump (its slot along the long
   axis) per contact type, from the samples, beside the engine's exact
   per-sphere integrals (whole mill) as a check;
4. saves its own state next to the engine's checkpoints so a resumed run
   continues the statistics.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ricedem.scene import driven_walls
from ricedem.stats import ContactStatistics, Regions, detect_steady_state, wall_types
from ricedem.stats.profile import slot_layout, slot_work

from .dimensions import MillDimensions
from . import state as state_file
from .output import mill_summary, write_all, write_residence
from .results import derived_results, screen_map, torque_walls

BUILDER = "ricedem.mill.geometry:build_part"
STATE_FILE = state_file.STATE_FILE

DEFAULTS = {
    "archard_k": 0.04, "hardness": 50.0e6, "region_height": 0.010, "n_regions": 8,
    "steady_window": 0.25, "steady_rel_tol": 0.05, "n_blocks": 10, "breakage_speed": 10.0,
    "timeseries_every": 0.005, "pdf_v_max": 12.0, "pdf_bins": 1200, "wear_profile": False,
    "screen_map": False, "screen_strips_per_face": 6, "screen_bands": 16,
}


_POSITIVE = ("archard_k", "hardness", "region_height", "steady_window", "steady_rel_tol", "breakage_speed",
             "timeseries_every", "pdf_v_max")
_COUNTS = ("n_regions", "n_blocks", "pdf_bins", "screen_strips_per_face", "screen_bands")


def check_params(params: dict | None, scene_data: dict) -> list[tuple[str, str]]:
    """Problems with the observer's ``params`` as (key, reason) pairs, before any run starts.

    Unknown names (with the closest known one), non-numbers, values that must be positive or
    whole, and regions that would run past the top of the screen.
    """
    import difflib
    out: list[tuple[str, str]] = []
    params = params or {}
    for k in sorted(set(params) - set(DEFAULTS)):
        near = difflib.get_close_matches(k, list(DEFAULTS), n=1)
        out.append((k, "unknown parameter" + (f"; did you mean {near[0]!r}?" if near else "")
                    + f" (known: {', '.join(sorted(DEFAULTS))})"))
    for k, v in params.items():
        if k not in DEFAULTS:
            continue
        if k in ("wear_profile", "screen_map"):
            if not isinstance(v, bool):
                out.append((k, f"must be true or false, got {v!r}"))
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            out.append((k, f"must be a number, got {v!r}"))
        elif k in _COUNTS and (v != int(v) or v < 1):
            out.append((k, f"must be a whole number >= 1, got {v!r}"))
        elif k in _POSITIVE and not v > 0:
            out.append((k, f"must be > 0, got {v!r}"))
    if out:
        return out
    p = {**DEFAULTS, **params}
    try:
        dims = mill_dimensions(scene_data)
    except (ValueError, TypeError, KeyError) as exc:
        return [("walls", str(exc))]
    top = dims.rib_z0 + float(p["region_height"]) * int(p["n_regions"])
    if top > dims.screen_top + 1e-9:
        out.append(("n_regions", f"{int(p['n_regions'])} regions of {p['region_height']:g} m from z = {dims.rib_z0:g} m "
                                 f"reach z = {top:.4g} m, past the top of the screen ({dims.screen_top:g} m)"))
    return out


def check_run(scene_data: dict, duration: float) -> str | None:
    """Why a run of ``duration`` seconds would give the observer nothing, or None."""
    try:
        start, _ = shaft_motion(scene_data)
    except ValueError as exc:
        return str(exc)
    if start >= duration:
        return (f"the shaft starts at {start:g} s (walls.*.motion.start) but the run ends at {duration:g} s: "
                "the mill observer would see no milling; raise the duration or start the shaft earlier")
    return None


def mill_dimensions(scene_data: dict) -> MillDimensions:
    """Merge the builder params of every mill wall into one MillDimensions;
    a dimension given differently by two walls is refused, naming both."""
    merged: dict = {}
    source: dict = {}
    for i, w in enumerate(scene_data.get("walls", [])):
        if w.get("builder") != BUILDER:
            continue
        name = w.get("name", f"walls[{i}]")
        for k, v in (w.get("params") or {}).items():
            if k == "kind":
                continue
            if k in merged and merged[k] != v:
                raise ValueError(f"mill scene: walls.{source[k]}.params.{k} = {merged[k]!r} but "
                                 f"walls.{name}.params.{k} = {v!r}; the parts must agree")
            merged[k] = v
            source.setdefault(k, name)
    return MillDimensions.from_params(merged)


def shaft_motion(scene_data: dict) -> tuple[float, float]:
    """(start time, rpm) of the driven rotating walls (shaft, ribs, screw)."""
    starts, rpms = set(), set()
    for w in driven_walls(scene_data):
        starts.add(float(w["motion"].get("start", 0.0)))
        rpms.add(float(w["motion"].get("rpm", 0.0)))
    if not starts:
        raise ValueError("mill scene: no rotating wall (walls.*.motion.type = 'rotate'): nothing drives the mill")
    if len(starts) > 1 or len(rpms) > 1:
        raise ValueError(f"mill scene: the driven walls disagree: starts {sorted(starts)}, rpm {sorted(rpms)}")
    return starts.pop(), rpms.pop()


class MillObserver:
    def __init__(self, sim, scene_data: dict, params: dict | None, out_dir, sample_every: int = 1):
        p = dict(DEFAULTS)
        unknown = sorted(set(params or {}) - set(DEFAULTS))
        if unknown:
            raise ValueError(f"mill observer: unknown params {unknown}; known: {sorted(DEFAULTS)}")
        p.update(params or {})
        self.p = p
        self.out = Path(out_dir)
        self.dims = mill_dimensions(scene_data)
        self.shaft_start, self.rpm = shaft_motion(scene_data)
        d = self.dims
        self.regions = Regions(z0=d.rib_z0, dz=float(p["region_height"]), n=int(p["n_regions"]),
                               apothem=d.screen_apothem, sides=d.screen_sides, rotation=d.screen_rotation)
        if self.regions.z_top > d.screen_top + 1e-9:
            raise ValueError(f"mill observer: {p['n_regions']} regions of {p['region_height']} m run past "
                             f"the top of the screen ({d.screen_top} m)")
        vols = self._region_volumes()
        parts = [w.part for w in sim.walls]
        n_bodies = len(sim.state.pos)
        self.particle_volume = self._grain_volume(sim)
        self.layout = None
        if p["wear_profile"]:
            tpl = self._grain_template(sim)
            self.layout = slot_layout(tpl.offsets, tpl.radii)
        self.wall_type = wall_types(parts)
        self.profile_exact: list = []           # (t, (slots, 4) cumulative J) at the timeseries times
        self._slots_off, self._slots_all = None, None    # slot of every sphere, for these offsets
        tparts, taxis = torque_walls(scene_data, [(w.name, w.part, w.index) for w in sim.walls])
        self.stats = ContactStatistics(
            self.regions, parts, n_bodies, sim.dt, region_volume=vols,
            particle_volume=self.particle_volume, k=float(p["archard_k"]), h=float(p["hardness"]),
            rho=self._grain_density(sim, scene_data), pdf_v_max=float(p["pdf_v_max"]), pdf_bins=int(p["pdf_bins"]),
            n_slots=self.layout.n if self.layout is not None else 0,
            torque_parts=tparts, torque_axis=taxis, screen_map=screen_map(d, p),
            breakage_speed=float(p["breakage_speed"]))
        self.grain_mass = self.particle_volume * self.stats.rho
        rmin = getattr(sim, "rmin", None)
        if rmin:
            self.stats.wall_shift = 0.5 * float(rmin)
        self.sample_every = int(sample_every)
        self.timeseries: list[dict] = []
        self._next_ts = -np.inf
        self.summary_extra: dict = {}
        self.resumed_from = None
        ck = float((scene_data.get("simulation") or {}).get("checkpoint_every") or 0.0)
        self.ck_steps = int(round(ck / sim.dt)) if ck > 0 else 0

    # ----------------------------------------------------------- helpers
    def _region_volumes(self) -> np.ndarray:
        d = self.dims
        if abs(self.regions.dz - d.region_height) < 1e-12 and self.regions.n == d.n_regions:
            return np.array(d.region_volumes())
        edges = self.regions.edges()
        n = 200
        out = []
        for a, b in zip(edges[:-1], edges[1:]):
            zs = a + (np.arange(n) + 0.5) * (b - a) / n
            out.append(sum(d.free_area(z) for z in zs) * (b - a) / n)
        return np.array(out)

    @staticmethod
    def _grain_template(sim):
        """The template of most grains (the mill has one: rice)."""
        tpl = getattr(sim, "templates", None)
        if not tpl:
            raise ValueError("mill observer: the simulation exposes no templates (sim.templates)")
        if isinstance(tpl, dict):
            keys = getattr(sim, "template_keys", list(tpl))
            idx = np.asarray(sim.state.template)
            k = keys[int(np.bincount(idx).argmax())] if idx.size else keys[0]
            return tpl[k]
        return tpl[0]

    def _grain_volume(self, sim) -> float:
        return float(self._grain_template(sim).volume)

    def _grain_density(self, sim, scene_data) -> float:
        """Density of the grains' material (from the scene's materials)."""
        mats = {m["name"]: m for m in scene_data.get("materials", [])}
        names = getattr(sim, "materials", None)
        bm = np.asarray(getattr(sim.state, "material", []))
        if names and bm.size and isinstance(names[0], str):
            name = names[int(np.bincount(bm).argmax())]
        else:
            name = "rice"
        if name not in mats:
            raise ValueError(f"mill observer: grain material {name!r} not in the scene's materials")
        return float(mats[name]["density"])

    # ----------------------------------------------------------- protocol
    def on_sample(self, sim, contacts) -> None:
        if contacts is None:
            raise ValueError('mill observer: no contact sample; add "wear" to simulation.effects '
                             "(the kernel records contacts only then)")
        t = float(sim.t)
        st = sim.state
        act = np.asarray(st.active, dtype=bool)
        if t >= self._next_ts:
            speed = np.linalg.norm(st.vel[act], axis=1)
            row = {"t": t, "mean_speed_m_s": float(speed.mean()) if speed.size else 0.0,
                   "n_contacts": len(contacts.fn), "n_grains": int(act.sum()),
                   "n_in_chamber": int(self.regions.count_per_region(st.pos[act]).sum())}
            ww_pp = getattr(st, "wear_work_pp", None)
            ww_pw = getattr(st, "wear_work_pw", None)
            if ww_pp is not None and ww_pw is not None:
                row["wear_work_pp_J"] = float(np.sum(ww_pp))
                row["wear_work_pw_J"] = float(np.sum(ww_pw))
            self.timeseries.append(row)
            self._next_ts = t + float(self.p["timeseries_every"]) - 1e-12
            if self.layout is not None:
                sp = sim.spheres
                slots = self._slots(sim)
                self.profile_exact.append((t, slot_work(slots, sp.wear_work_pp, sp.wear_work_pw,
                                                        self.wall_type, self.layout.n)))
        if t >= self.shaft_start:
            si = sj = None
            if self.layout is not None:
                slots = self._slots(sim)
                si = slots[contacts.sphere_i]
                sj = np.where(contacts.sphere_j >= 0, slots[np.maximum(contacts.sphere_j, 0)], -1)
            ids = getattr(st, "id", None)
            self.stats.add_sample(t, contacts.body_i, contacts.body_j, contacts.wall, contacts.point,
                                  contacts.fn, contacts.vt, contacts.vn, grain_pos=st.pos[act],
                                  normal=getattr(contacts, "normal", None), slot_i=si, slot_j=sj,
                                  force=getattr(contacts, "force", None), new=getattr(contacts, "new", None),
                                  grain_ids=(np.asarray(ids)[act] if ids is not None
                                             else np.nonzero(act)[0]))
        if self.ck_steps and sim.step_count % self.ck_steps == 0:
            self.save_state(sim)       # same step as the engine's checkpoint

    def _slots(self, sim) -> np.ndarray:
        """Slot of every sphere (by the engine's sphere index). The body-frame offsets change
        only when the engine reorders its bodies, so the slots are recomputed only then."""
        off = sim.spheres.offset
        if self._slots_off is None or not np.array_equal(off, self._slots_off):
            self._slots_all = self.layout.slots_of(off)
            self._slots_off = np.array(off)
        return self._slots_all

    def _checkpoint_callback(self, sim) -> None:
        """Checkpoint steps that are not sample steps (then on_sample does not run)."""
        if sim.step_count % self.sample_every != 0:
            self.save_state(sim)

    def steady_state(self) -> dict:
        """Detect the steady state from the mean speed and the chamber hold-up after the shaft start."""
        ts = [r for r in self.timeseries if r["t"] >= self.shaft_start]
        if len(ts) < 4:
            raise ValueError(f"mill observer: the run ended before the shaft had turned long enough "
                             f"(shaft start {self.shaft_start} s); raise simulation.duration")
        t = np.array([r["t"] for r in ts])
        v = np.array([r["mean_speed_m_s"] for r in ts])
        series = [v]
        if all("n_in_chamber" in r for r in ts):
            # the chamber's hold-up must have settled too (stats/steady.py says why)
            series.append(np.array([r["n_in_chamber"] for r in ts], float))
        tss = detect_steady_state(t, np.array(series), window=float(self.p["steady_window"]),
                                  rel_tol=float(self.p["steady_rel_tol"]), t_min=self.shaft_start)
        reached = tss is not None
        if not reached:
            tss = 0.5 * (self.shaft_start + t[-1])
            warnings.warn(f"mill observer: no steady state by t = {t[-1]:.3f} s; averaging the last half "
                          f"of the run after the shaft start (from {tss:.3f} s). Raise simulation.duration.")
        sel = t >= tss
        return {"steady_state_s": float(tss), "steady_state_reached": reached,
                "steady_state_after_start_s": float(tss - self.shaft_start),
                "mean_speed_steady_m_s": float(v[sel].mean()),
                "shaft_start_s": self.shaft_start, "rpm": self.rpm}

    def exact_whole_mill(self, t0: float) -> dict:
        """Whole-mill wear rate from the engine's per-step integrals of
        Fn*vt*dt between t0 and the end (pp counted on both grains), g/s."""
        rows = [r for r in self.timeseries if r["t"] >= t0 and "wear_work_pp_J" in r]
        if len(rows) < 2 or rows[-1]["t"] <= rows[0]["t"]:
            return {}
        dt = rows[-1]["t"] - rows[0]["t"]
        f = self.stats.k / self.stats.h * self.stats.rho * 1e3 / dt
        return {"abrasion_rate_exact_whole_mill_g_s": {
            "pp": f * (rows[-1]["wear_work_pp_J"] - rows[0]["wear_work_pp_J"]),
            "walls": f * (rows[-1]["wear_work_pw_J"] - rows[0]["wear_work_pw_J"])}}

    def finish(self) -> dict:
        steady = self.steady_state()
        res = self.stats.result(n_blocks=int(self.p["n_blocks"]), t_from=steady["steady_state_s"])
        extra = {"sample_every": self.sample_every, "sample_interval_s": self.sample_every * self.stats.dt,
                 "region_volume_m3": self.stats.region_volume, "grain_volume_m3": self.particle_volume,
                 "archard": {"K": self.stats.k, "H_Pa": self.stats.h, "rho_kg_m3": self.stats.rho,
                             "pp_counted_twice": True},
                 "mill_dimensions": self.dims.to_dict(), "resumed_from_s": self.resumed_from}
        extra.update(self.exact_whole_mill(res["t_first"]))
        derived = derived_results(self.stats, res, self.rpm, self.grain_mass)
        extra.update(derived["extra"])
        profile = self._profile(res)
        if profile is not None:
            extra["wear_profile"] = profile["summary"]
        summary = mill_summary(res, steady, extra)
        write_residence(self.out, derived["residence_times_s"])
        write_all(self.out, res, self.timeseries, summary, convergence=derived["convergence"],
                  profile=profile["rows"] if profile is not None else None, screen=derived["screen"])
        self.result = res
        self.summary_extra = summary
        return summary

    def _profile(self, res: dict):
        """The wear profile along the grain (rows of wear_profile.csv, summary block), or None."""
        if self.layout is None or "wear_profile_m3_s" not in res:
            return None
        lay = self.layout
        prof = np.asarray(res["wear_profile_m3_s"])                 # (slots, 3) sampled, chamber
        seg = lay.segments_rel()
        exact = None
        rows_t = [(t, a) for t, a in self.profile_exact if t >= res["t_first"] - 1e-12]
        if len(rows_t) >= 2 and rows_t[-1][0] > rows_t[0][0]:
            span = rows_t[-1][0] - rows_t[0][0]
            exact = (rows_t[-1][1] - rows_t[0][1]) * self.stats.k / self.stats.h / span   # m3/s
        total = float(prof.sum())
        names = ("pp", "pr", "ps")
        rows = []
        for k in range(lay.n):
            r = {"slot": k, "axial_m": float(lay.axial[k]), "axial_rel": float(lay.axial[k] / lay.half_length),
                 "sphere_radius_m": float(lay.radii[k]), "segment_lo_rel": float(seg[k, 0]),
                 "segment_hi_rel": float(seg[k, 1])}
            for c, name in enumerate(names):
                r[f"{name}_m3_s"] = float(prof[k, c])
            r["total_m3_s"] = float(prof[k].sum())
            r["share"] = float(prof[k].sum() / total) if total > 0 else float("nan")
            for c, name in enumerate(names + ("other",)):
                r[f"exact_whole_mill_{name}_m3_s"] = float(exact[k, c]) if exact is not None else float("nan")
            rows.append(r)
        ends = [0, lay.n - 1] if lay.n > 1 else [0]
        share = {name: (prof[:, c] / prof[:, c].sum()).tolist() if prof[:, c].sum() > 0 else None
                 for c, name in enumerate(names)}
        share["all"] = (prof.sum(axis=1) / total).tolist() if total > 0 else None
        summ = {"n_slots": lay.n, "axial_rel": (lay.axial / lay.half_length).tolist(),
                "half_length_m": lay.half_length, "share": share,
                "end_share": {name: (float(sum(share[name][e] for e in ends)) if share[name] else None)
                              for name in share},
                "method": "sampled chamber contacts charged to the touching sphere's slot along the grain's "
                          "long axis (ricedem/stats/profile.py); exact whole-mill per-sphere integrals beside"}
        if exact is not None:
            ex = exact[:, :3]
            summ["exact_whole_mill_share"] = {name: (ex[:, c] / ex[:, c].sum()).tolist() if ex[:, c].sum() > 0
                                              else None for c, name in enumerate(names)}
        return {"rows": rows, "summary": summ}

    def on_end(self, sim) -> None:
        self.finish()
        if self.ck_steps:
            self.save_state(sim)      # the engine writes its final checkpoint too

    # ----------------------------------------------------------- checkpoints
    def save_state(self, sim, path=None) -> Path:
        """The observer's state beside the engine's checkpoint, as data only (ricedem/mill/state.py).

        It is written just before the engine's checkpoint of the same step; the previous state is
        kept (``.prev.npz``) so that a run killed between the two writes still finds the state of
        the checkpoint it resumes from."""
        path = Path(path or self.out / STATE_FILE)
        if path.exists():
            path.replace(_prev(path))
        return state_file.save(path, t=float(sim.t), step=int(sim.step_count),
                               stats=self.stats.state_dict(), timeseries=self.timeseries,
                               next_ts=self._next_ts, profile_exact=self.profile_exact)

    def load_state(self, sim, path=None) -> bool:
        """Continue from the saved state of the step the simulation was restored at (the
        current one or the kept previous one).  False, with a warning, if neither matches."""
        path = Path(path or self.out / STATE_FILE)
        legacy = path.with_name(state_file.LEGACY_FILE)
        if legacy.exists():
            raise state_file.StateFileError(
                f"{legacy}: a pickled observer state is not loaded (reading a pickle can run code); "
                "delete it, or rerun the simulation without --resume")
        if not path.exists() and not _prev(path).exists():
            return False
        state = None
        for cand in (path, _prev(path)):
            if cand.exists():
                st = state_file.load(cand)
                if int(st["step"]) == int(sim.step_count):
                    state = st
                    break
        if state is None:
            warnings.warn(f"{path}: no saved observer state of step {sim.step_count} (t = {sim.t} s, the "
                          "checkpoint's); starting the statistics afresh")
            return False
        self.stats.load_state_dict(state["stats"])
        self.timeseries = state["timeseries"]
        self._next_ts = state["next_ts"]
        self.profile_exact = [(t, a) for t, a in state.get("profile_exact", []) if t <= float(sim.t) + 1e-12]
        self.resumed_from = float(sim.t)
        return True


def _prev(path: Path) -> Path:
    return path.with_name(path.name.replace(".npz", ".prev.npz"))


def make_observer(sim, scene, params, out_dir, sample_every: int | None = None):
    """Factory named in the scene's ``[[observers]]`` table.  Continues a
    saved state when the simulation was restored from a checkpoint."""
    data = scene.data if hasattr(scene, "data") else scene
    if sample_every is None:
        me = f"{__name__}:make_observer"
        sample_every = next((o.get("sample_every", 1) for o in data.get("observers", [])
                             if o.get("factory") == me), 1)
    obs = MillObserver(sim, data, params, out_dir, sample_every=sample_every)
    if getattr(sim, "step_count", 0) > 0:
        obs.load_state(sim)
    if obs.ck_steps and hasattr(sim, "add_callback"):
        sim.add_callback(obs._checkpoint_callback, every=obs.ck_steps)
    return obs
