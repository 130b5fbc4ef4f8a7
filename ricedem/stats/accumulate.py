"""Collect contact samples over the averaging window and reduce them.

:class:`ContactStatistics` takes one snapshot of the contacts at a time
(plain arrays, as the engine's ``ContactSample`` carries them) and keeps per
snapshot sums per region and contact type, so that block averages can be
formed at the end.  :meth:`ContactStatistics.result` returns plain tables
(dicts of numpy arrays); writing them is the caller's business.

Definitions (see docs/mill.md):

* contact number (region r, type c): time-averaged number of contacts of
  type c whose contact point lies in region r;
* mean normal force: sum of |Fn| over the sampled contacts / their number;
* mean sliding distance per contact: ``|vt| * dt`` averaged over the sampled
  contacts, i.e. the sliding distance per time step ``dt``;
* abrasion rate: ``rho * K/H * <sum_c w_c Fn_c |vt_c|>`` with w = 2 for pp,
  in g/s.  Only contacts inside the 8 chamber regions count (the seed:
  'for each contact in the milling chamber');
* grain wear: each grain's own ``K/H * Fn * |vt|`` from its chamber
  contacts, time-averaged (m3/s); summed over grains it equals the total;
* wear profile (with ``n_slots``): the same charged to the sphere of the
  clump that touched (its slot along the grain's long axis), per contact
  type, summed over grains (m3/s);
* chamber presence (with grain ids): per chunk, each grain's share of the
  samples with its centre in the regions (for :mod:`.circulation`).
"""
from __future__ import annotations

import numpy as np

from .archard import H_RICE, K_RICE, RHO_RICE
from .blocks import block_mean, block_ratio
from .contacts import N_TYPES, TYPE_NAMES, classify, wall_types
from .porosity import porosity
from . import samplesums as SS
from .regions import Regions
from .velocity import BREAKAGE_SPEED, VelocityHistogram


class ContactStatistics:
    """Accumulator for the seed's per-region contact statistics.

    Parameters
    ----------
    regions : Regions
    wall_parts : sequence of str
        Part name of every wall, indexed like the contacts' ``wall`` column.
    n_grains : int
    dt : float
        Time step, s (turns |vt| into the sliding distance per step).
    region_volume : array (n,), optional
        Free volume of each region, m3 (for porosity).
    particle_volume : float, optional
        Volume of one grain, m3 (for porosity).
    wall_shift : float
        How far (m) a wall contact's point is moved back into its particle
        before the region test; less than the smallest sphere radius.
    """

    def __init__(self, regions: Regions, wall_parts, n_grains: int, dt: float, *,
                 region_volume=None, particle_volume=None,
                 k: float = K_RICE, h: float = H_RICE, rho: float = RHO_RICE,
                 pdf_v_max: float = 12.0, pdf_bins: int = 1200, wall_shift: float = 0.3e-3,
                 n_slots: int = 0, screen_map=None, torque_parts=None, torque_axis=None,
                 breakage_speed: float = BREAKAGE_SPEED):
        if not dt > 0:
            raise ValueError(f"ContactStatistics: dt must be > 0, got {dt}")
        self.regions = regions
        self.wall_parts = list(wall_parts)
        self.types_of_walls = wall_types(self.wall_parts)
        self.n_grains = int(n_grains)
        self.dt = float(dt)
        self.k, self.h, self.rho = float(k), float(h), float(rho)
        self.region_volume = None if region_volume is None else np.asarray(region_volume, dtype=np.float64)
        self.particle_volume = particle_volume
        self.pdf_v_max, self.pdf_bins = pdf_v_max, pdf_bins
        self.breakage_speed = float(breakage_speed)
        self.wall_shift = float(wall_shift)
        self.n_slots = int(n_slots)
        self.screen_map = screen_map            # ricedem.stats.pressure.ScreenMap, or None
        # torque of the contact forces on the driven walls about the shaft axis: {part: [wall indices]},
        # axis = (point, unit direction)
        self.torque_parts = dict(torque_parts or {})
        self.torque_axis = torque_axis
        self._torque: list[np.ndarray] = []
        self._in_part = SS.part_matrix(self.torque_parts, len(self.wall_parts))
        if self.torque_parts:
            try:
                p0, ax = (np.ascontiguousarray(v, np.float64) for v in self.torque_axis)
            except (TypeError, ValueError):
                p0 = ax = np.zeros(0)
            if p0.shape != (3,) or ax.shape != (3,):
                raise ValueError("ContactStatistics: torque_axis must be (point, unit direction) of 3 "
                                 f"values each with torque_parts; got {torque_axis!r}")
        else:
            p0, ax = np.zeros(3), np.zeros(3)
        self._axis = (p0, ax)
        self._region_args = regions.kernel_args()
        self._screen_args = screen_map.kernel_args() if screen_map is not None else SS.NO_SCREEN
        self.t: list[float] = []
        self._count: list[np.ndarray] = []
        self._fn: list[np.ndarray] = []
        self._ds: list[np.ndarray] = []
        self._new: list[np.ndarray] = []         # contacts on their first step (NaN: not known)
        self._wear: list[np.ndarray] = []        # m3/s per region and type, pp doubled
        self._wear_all: list[np.ndarray] = []    # m3/s per type over the whole mill (+ other)
        self._grains_in: list[np.ndarray] = []   # grains per region (centre of mass)
        self._grains_t: list[float] = []
        # residence: each grain's zone at its last sample (-2 unknown, 0 below the chamber,
        # 1 in it, 2 above it), when it entered from below, and the passes it completed
        self._zone = np.full(self.n_grains, -2, np.int8)
        self._since = np.full(self.n_grains, np.nan)
        self._passes: list[tuple[float, float]] = []     # (exit time, time in the chamber), s
        self._returns: list[float] = []                  # times a grain fell back out of the bottom
        # per-grain wear and the |vn| histogram are kept in chunks of samples,
        # so that the averaging can start at a chunk boundary chosen later
        # (the steady state is detected at the end of the run)
        self.chunk_samples = 50
        self._chunks: list[dict] = []
        self._open_chunk()

    def _open_chunk(self) -> None:
        self._chunk_grain = np.zeros(self.n_grains)
        self._chunk_presence = np.zeros(self.n_grains)
        self._chunk_profile = np.zeros((self.n_slots, N_TYPES))
        self._chunk_screen = np.zeros(self.screen_map.shape) if self.screen_map is not None else None
        self.pdf = self._histogram()
        self.impact = self._histogram()       # |vn| at the first step of each new contact
        self.impact_known = False             # set by a sample that tells new contacts apart
        self._chunk_first = len(self.t)

    def _histogram(self) -> VelocityHistogram:
        return VelocityHistogram(self.pdf_v_max, self.pdf_bins, self.breakage_speed)

    def _chunk_record(self) -> dict:
        """The current chunk's sums as one record (the form of ``self._chunks``)."""
        return {"first": self._chunk_first, "t0": self.t[self._chunk_first],
                "n": len(self.t) - self._chunk_first,
                "grain": self._chunk_grain, "presence": self._chunk_presence,
                "profile": self._chunk_profile, "pdf_counts": self.pdf.counts,
                **({"screen": self._chunk_screen} if self._chunk_screen is not None else {}),
                "pdf_n": self.pdf.n, "pdf_above": self.pdf.above,
                "pdf_overflow": self.pdf.overflow, "impact_counts": self.impact.counts,
                "impact_n": self.impact.n, "impact_above": self.impact.above,
                "impact_overflow": self.impact.overflow,
                "impact_known": self.impact_known}

    def close_chunk(self) -> None:
        """End the current chunk (a later averaging window may start here)."""
        if len(self.t) > self._chunk_first:
            self._chunks.append(self._chunk_record())
        self._open_chunk()

    def state_dict(self) -> dict:
        """Everything needed to continue after a restart. The chunk in progress is kept open (its
        sums go in ``_open``): a checkpoint must not cut a chunk short, since the per-grain series
        keep full chunks only and take them as consecutive."""
        d = {k: getattr(self, k) for k in ("t", "_count", "_fn", "_ds", "_new", "_wear", "_wear_all",
                                           "_grains_in", "_grains_t", "_chunks", "_torque")}
        d["_open"] = self._chunk_record() if len(self.t) > self._chunk_first else None
        d["_residence"] = {"zone": self._zone, "since": self._since,
                           "passes": np.asarray(self._passes, np.float64).reshape(-1, 2),
                           "returns": np.asarray(self._returns, np.float64)}
        return d

    def _check_state(self, state: dict) -> None:
        """Refuse a state whose per-grain, histogram, profile or screen arrays do not fit these
        statistics (another pdf_bins, grain count, slot count or screen map), before anything
        is taken: the one-pass sums index them unchecked."""
        want = {"grain": (self.n_grains,), "presence": (self.n_grains,), "profile": (self.n_slots, N_TYPES),
                "pdf_counts": (int(self.pdf_bins),), "impact_counts": (int(self.pdf_bins),)}
        if self.screen_map is not None:
            want["screen"] = tuple(self.screen_map.shape)
        chunks = list(state.get("_chunks", [])) + ([state["_open"]] if state.get("_open") is not None else [])
        for c in chunks:
            for k, shape in want.items():
                if k in c and np.shape(c[k]) != shape:
                    raise ValueError(f"ContactStatistics: the saved {k} has shape {np.shape(c[k])}, these "
                                     f"statistics need {shape} (other parameters or grains than the saved run)")
        resid = state.get("_residence")
        if resid is not None:
            for k in ("zone", "since"):
                if np.shape(resid[k]) != (self.n_grains,):
                    raise ValueError(f"ContactStatistics: the saved residence {k} has shape "
                                     f"{np.shape(resid[k])}, these statistics need ({self.n_grains},)")

    def load_state_dict(self, state: dict) -> None:
        self._check_state(state)
        state = dict(state)
        open_chunk = state.pop("_open", None)
        resid = state.pop("_residence", None)
        for k, v in state.items():
            setattr(self, k, v)
        self._open_chunk()
        if open_chunk is not None:
            self._chunk_first = int(open_chunk["first"])
            self._chunk_grain = np.array(open_chunk["grain"], np.float64)
            self._chunk_presence = np.array(open_chunk["presence"], np.float64)
            self._chunk_profile = np.array(open_chunk["profile"], np.float64)
            if self._chunk_screen is not None and "screen" in open_chunk:
                self._chunk_screen = np.array(open_chunk["screen"], np.float64)
            for h, name in ((self.pdf, "pdf"), (self.impact, "impact")):
                h.counts = np.array(open_chunk[f"{name}_counts"], np.int64)
                h.n = int(open_chunk[f"{name}_n"])
                h.above = int(open_chunk[f"{name}_above"])
                h.overflow = int(open_chunk[f"{name}_overflow"])
            self.impact_known = bool(open_chunk["impact_known"])
        if resid is not None:
            self._zone = np.array(resid["zone"], np.int8)
            self._since = np.array(resid["since"], np.float64)
            self._passes = [(float(a), float(b)) for a, b in np.asarray(resid["passes"]).reshape(-1, 2)]
            self._returns = [float(x) for x in resid["returns"]]

    @property
    def n_samples(self) -> int:
        return len(self.t)

    def add_sample(self, t: float, body_i, body_j, wall, point, fn, vt, vn, grain_pos=None,
                   normal=None, slot_i=None, slot_j=None, grain_ids=None, force=None, new=None) -> None:
        """Add one snapshot of all active contacts (and optionally grain centres).

        A wall contact's point lies on the wall, e.g. exactly on the screen,
        where it cannot tell a grain inside the chamber from one outside it.
        With ``normal`` (unit, from the particle into the wall) such a contact
        is placed ``wall_shift`` back into its particle for the region test.
        ``slot_i``/``slot_j``: the slot (0 .. n_slots-1, or -1 for none) of
        the touching sphere in each grain, for the wear profile.
        ``grain_ids``: the ids of the grains at ``grain_pos``, for the
        per-grain chamber presence. ``new``: bool per contact, its first step (the engine's
        ContactSample.new); the |vn| of those is the impact-speed distribution (the seed's Fig. 4).
        A sample every k steps catches each impact's first step with chance 1/k, so the sampled
        impacts are an unbiased sample of all impacts.
        """
        nr = self.regions.n
        body_i = np.ascontiguousarray(body_i, dtype=np.int64)
        body_j = np.ascontiguousarray(body_j, dtype=np.int64)
        wall = np.ascontiguousarray(wall, dtype=np.int64)
        fn = np.ascontiguousarray(fn, dtype=np.float64)
        vt = np.ascontiguousarray(vt, dtype=np.float64)
        vn = np.ascontiguousarray(vn, dtype=np.float64)
        point = np.ascontiguousarray(point, dtype=np.float64).reshape(-1, 3)
        n = len(fn)
        given = (("body_i", body_i), ("body_j", body_j), ("vt", vt), ("vn", vn), ("point", point),
                 ("new", new), ("slot_i", slot_i), ("slot_j", slot_j),
                 ("force", None if force is None else np.reshape(force, (-1, 3))))
        for name, a in given:
            if a is not None and len(a) != n:
                raise ValueError(f"ContactStatistics.add_sample: {name} has {len(a)} rows, fn has {n}")
        if body_j.shape != wall.shape:
            classify(body_j, wall, self.types_of_walls)          # raises with both shapes
        if normal is not None:
            normal = np.ascontiguousarray(normal, dtype=np.float64).reshape(-1, 3)
            if len(normal) != n:
                raise ValueError(f"ContactStatistics.add_sample: normal has {len(normal)} rows, fn has {n}")
        gpos, gid = self._grains(grain_pos, grain_ids)
        code = SS.check_contacts(body_i, body_j, wall, len(self.types_of_walls), self.n_grains)
        if code == SS.BAD_WALL:
            classify(body_j, wall, self.types_of_walls)          # raises with the wall indices
        if code == SS.BAD_GRAIN:
            raise ValueError(f"ContactStatistics.add_sample: grain index >= n_grains={self.n_grains}")
        if code == SS.NO_GRAIN:
            raise ValueError("ContactStatistics.add_sample: a contact's first grain (body_i) is negative")
        size = nr * N_TYPES
        sums = [np.zeros(size) for _ in range(5)]       # count, fn, ds, wear, new
        wear_all = np.zeros(N_TYPES + 1)
        pdf_stats, imp_stats = np.zeros(3, np.int64), np.zeros(3, np.int64)
        grain_i, grain_j = np.zeros(self.n_grains), np.zeros(self.n_grains)
        torque = np.zeros(len(self.torque_parts) + 1)
        use_force = bool(self.torque_parts) and force is not None
        screen = np.zeros(int(np.prod(self.screen_map.shape)) if self._chunk_screen is not None else 0)
        use_slots = bool(self.n_slots) and slot_i is not None
        prof_i, prof_j = np.zeros(self.n_slots * N_TYPES), np.zeros(self.n_slots * N_TYPES)
        SS.sample_sums(
            body_i, body_j, wall, point, SS.EMPTY_F2 if normal is None else normal, fn, vt, vn,
            SS.EMPTY_B if new is None else np.ascontiguousarray(new, dtype=np.bool_),
            np.ascontiguousarray(slot_i, np.int64) if use_slots else SS.EMPTY_I,
            (np.ascontiguousarray(slot_j, np.int64) if slot_j is not None else np.full(n, -1, np.int64))
            if use_slots else SS.EMPTY_I,
            np.ascontiguousarray(force, np.float64).reshape(-1, 3) if use_force else SS.EMPTY_F2,
            self.types_of_walls, self._region_args, self.k, self.h, self.dt, self.wall_shift,
            self.pdf.edges, self.pdf.scale, self.pdf.threshold, self._in_part, *self._axis,
            self._screen_args, self.n_slots if use_slots else 0,
            *sums, wear_all, self.pdf.counts, pdf_stats, self.impact.counts, imp_stats,
            grain_i, grain_j, torque, screen, prof_i, prof_j)
        count, fsum, ds, wear, newsum = (x.reshape(nr, N_TYPES) for x in sums)
        self._count.append(count)
        self._fn.append(fsum)
        self._ds.append(ds)
        self._wear.append(wear)
        self._wear_all.append(wear_all)
        self._new.append(np.full((nr, N_TYPES), np.nan) if new is None else newsum)
        for hist, st in ((self.pdf, pdf_stats), (self.impact, imp_stats)):
            hist.n += int(st[0])
            hist.above += int(st[1])
            hist.overflow += int(st[2])
        if new is not None:
            self.impact_known = True
        self._chunk_grain += grain_i
        self._chunk_grain += grain_j
        if use_force:
            torque[-1] = torque[:-1].sum()
            self._torque.append(torque)
        if self._chunk_screen is not None:
            self._chunk_screen += screen.reshape(self.screen_map.shape)
        if use_slots:
            self._chunk_profile += prof_i.reshape(self.n_slots, N_TYPES)
            self._chunk_profile += prof_j.reshape(self.n_slots, N_TYPES)
        if grain_pos is not None:
            counts = np.zeros(self.regions.n)
            done = np.empty(len(gid))
            n_done, n_back = SS.grain_sums(gpos, gid, self._region_args, float(t), self._zone, self._since,
                                           self._chunk_presence, counts, done)
            self._grains_in.append(counts)
            self._grains_t.append(float(t))
            self._passes.extend((float(t), float(d)) for d in done[:n_done])
            self._returns.extend([float(t)] * int(n_back))
        self.t.append(float(t))
        if len(self.t) - self._chunk_first >= self.chunk_samples:
            self.close_chunk()

    def _grains(self, grain_pos, grain_ids):
        """The sample's grain centres (n, 3) and ids (empty: none), checked."""
        if grain_pos is None:
            return None, SS.EMPTY_I
        gpos = np.ascontiguousarray(grain_pos, dtype=np.float64)
        if gpos.ndim != 2 or gpos.shape[1] != 3:
            raise ValueError(f"ContactStatistics.add_sample: grain_pos must have shape (n, 3), got {gpos.shape}")
        if grain_ids is None:
            return gpos, SS.EMPTY_I
        gid = np.ascontiguousarray(grain_ids, dtype=np.int64)
        if len(gid) != len(gpos):
            raise ValueError(f"ContactStatistics.add_sample: grain_ids has {len(gid)} rows, grain_pos {len(gpos)}")
        if len(gid) and (gid.min() < 0 or gid.max() >= self.n_grains):
            raise ValueError(f"ContactStatistics.add_sample: grain id outside 0..{self.n_grains - 1}")
        return gpos, gid

    def residence(self, t_from: float = -np.inf) -> dict:
        """Passes completed from `t_from` on: their number, mean, median, 10th and 90th percentile
        time in the chamber, the times (s), and the grains that fell back out of the bottom."""
        d = np.array([p[1] for p in self._passes if p[0] >= t_from])
        n_back = sum(1 for x in self._returns if x >= t_from)
        if not len(d):
            return {"n_passes": 0, "n_returned_below": n_back, "times_s": d}
        return {"n_passes": int(len(d)), "n_returned_below": n_back, "mean_s": float(d.mean()),
                "median_s": float(np.median(d)), "p10_s": float(np.percentile(d, 10)),
                "p90_s": float(np.percentile(d, 90)), "times_s": d}

    def result(self, n_blocks: int = 10, t_from: float = -np.inf) -> dict:
        """Reduce the samples taken at ``t >= t_from``: per-region tables,
        totals, uncertainties.

        The window starts at the first chunk boundary at or after ``t_from``
        (chunks hold ``chunk_samples`` samples); ``t_first`` in the result is
        the time really used.  ``n_blocks`` is reduced to the number of
        samples when there are fewer.
        """
        self.close_chunk()
        chunks = [c for c in self._chunks if c["t0"] >= t_from]
        if not chunks:
            raise ValueError("ContactStatistics.result: no samples in the averaging window "
                             f"(t >= {t_from}); run longer or start averaging earlier")
        i0 = chunks[0]["first"]
        ns = len(self.t) - i0
        nb = max(1, min(int(n_blocks), ns))
        count = np.stack(self._count[i0:])
        fn = np.stack(self._fn[i0:])
        ds = np.stack(self._ds[i0:])
        wear = np.stack(self._wear[i0:])
        grain_sum = np.sum([c["grain"] for c in chunks], axis=0)
        pdf, imp = self._histogram(), self._histogram()
        for h, pre in ((pdf, "pdf"), (imp, "impact")):
            h.counts = np.sum([c[f"{pre}_counts"] for c in chunks], axis=0)
            h.n = int(sum(c[f"{pre}_n"] for c in chunks))
            h.above = int(sum(c[f"{pre}_above"] for c in chunks))
            h.overflow = int(sum(c[f"{pre}_overflow"] for c in chunks))
        imp_known = all(c["impact_known"] for c in chunks)
        t0 = self.t[i0]
        g = self.rho * 1e3  # m3 -> g
        cn, cn_err = block_mean(count, nb)
        mfn, mfn_err = block_ratio(fn, count, nb)
        mds, mds_err = block_ratio(ds, count, nb)
        # Little's law: contacts born per sample step and sliding done per sample step give the
        # sliding distance over a contact's whole life (dt-independent) and its mean lifetime
        new = np.stack(self._new[i0:]) if len(self._new) >= len(self.t) else np.full_like(count, np.nan)
        if np.all(np.isfinite(new)):
            life_ds, life_ds_err = block_ratio(ds, new, nb)
            life_t, life_t_err = block_ratio(count * self.dt, new, nb)
        else:
            life_ds = life_ds_err = life_t = life_t_err = np.full(count.shape[1:], np.nan)
        w, w_err = block_mean(wear * g, nb)
        by_type = wear.sum(axis=1) * g                          # (ns, 3)
        tot_t, tot_t_err = block_mean(by_type, nb)
        total, total_err = block_mean(by_type.sum(axis=1), nb)
        per_reg, per_reg_err = block_mean(wear.sum(axis=2) * g, nb)
        whole, whole_err = block_mean(np.stack(self._wear_all[i0:]) * g, nb)
        out = {
            "n_samples": ns,
            "n_blocks": nb,
            "t_first": t0,
            "t_last": self.t[-1],
            "contact_number": cn, "contact_number_err": cn_err,
            "mean_normal_force_N": mfn, "mean_normal_force_N_err": mfn_err,
            "mean_sliding_distance_m": mds, "mean_sliding_distance_m_err": mds_err,
            "lifetime_sliding_distance_m": life_ds, "lifetime_sliding_distance_m_err": life_ds_err,
            "contact_lifetime_s": life_t, "contact_lifetime_s_err": life_t_err,
            "abrasion_rate_g_s": w, "abrasion_rate_g_s_err": w_err,
            "total_g_s": float(total), "total_g_s_err": float(total_err),
            "by_type_g_s": dict(zip(TYPE_NAMES, map(float, tot_t))),
            "by_type_g_s_err": dict(zip(TYPE_NAMES, map(float, tot_t_err))),
            "per_region_g_s": per_reg, "per_region_g_s_err": per_reg_err,
            "whole_mill_g_s": dict(zip(TYPE_NAMES + ("other",), map(float, whole))),
            "whole_mill_g_s_err": dict(zip(TYPE_NAMES + ("other",), map(float, whole_err))),
            "grain_volume_rate_m3_s": grain_sum / ns,
            "pdf_v_m_s": pdf.centers, "pdf_density": pdf.density(),
            "share_above_breakage": pdf.share_above(),
            "breakage_speed_m_s": pdf.threshold,
            "archard_K": self.k, "hardness_Pa": self.h, "grain_density_kg_m3": self.rho,
            "vn_mode_m_s": pdf.mode(),
            "vn_mean_m_s": pdf.mean(),
            "n_contacts_sampled": pdf.n,
            "impact_pdf_density": imp.density() if imp_known else np.full(len(pdf.centers), np.nan),
            "impact_share_above_breakage": imp.share_above() if imp_known else float("nan"),
            "impact_vn_mean_m_s": imp.mean() if imp_known and imp.n else float("nan"),
            "n_impacts_sampled": imp.n if imp_known else 0,
            # per chunk (rows) and grain: wear volume (m3) and share of samples in the chamber; the
            # last chunk may be shorter than the others and is left out of these series
            "chunk_s": self.chunk_samples * self._sample_interval(),
            "grain_chunk_volume_m3": self._chunk_series(chunks, "grain", scale=self._sample_interval()),
            "grain_chunk_presence": self._chunk_series(chunks, "presence", scale=None),
        }
        if self.torque_parts and len(self._torque) == len(self.t):
            tq, tq_err = block_mean(np.stack(self._torque[i0:]), nb)
            names = list(self.torque_parts) + ["total"]
            out["torque_N_m"] = dict(zip(names, map(float, tq)))
            out["torque_N_m_err"] = dict(zip(names, map(float, tq_err)))
        if self.screen_map is not None:
            out["screen_force_N"] = np.sum([c["screen"] for c in chunks], axis=0) / ns
        if self.n_slots:
            out["wear_profile_m3_s"] = np.sum([c["profile"] for c in chunks], axis=0) / ns
        sel = [g for g, tg in zip(self._grains_in, self._grains_t) if tg >= t0]
        if sel:
            gcount = np.stack(sel)
            mc, mc_err = block_mean(gcount, max(1, min(nb, len(gcount))))
            out["grains_per_region"] = mc
            out["grains_per_region_err"] = mc_err
            if self.region_volume is not None and self.particle_volume:
                out["porosity"] = porosity(mc, self.region_volume, self.particle_volume)
                out["porosity_err"] = mc_err * self.particle_volume / self.region_volume
        return out

    def _sample_interval(self) -> float:
        """Time between samples (s), from the sample times."""
        if len(self.t) < 2:
            return self.dt
        return float(np.median(np.diff(self.t)))

    def _chunk_series(self, chunks, key, scale):
        """(chunks, grains) array of a per-chunk per-grain sum over the full-length chunks;
        ``scale`` multiplies (rate sums -> volumes), ``None`` divides by the chunk's samples."""
        full = [c for c in chunks if c["n"] == self.chunk_samples]
        if not full:
            return np.zeros((0, self.n_grains))
        a = np.stack([c[key] for c in full])
        return a * scale if scale is not None else a / self.chunk_samples
