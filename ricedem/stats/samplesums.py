"""One pass over a contact sample: every per-sample sum of `ContactStatistics.add_sample`.

The sums are the ones numpy's ``bincount`` would give over the same contacts (each bin summed
in contact order, from zero), so the statistics are the same numbers whichever way they are
formed; one compiled loop instead of some sixty array operations over the 20 000-odd contacts
of a mill sample (docs/performance.md, "Where a mill step goes").

Pure computation, no I/O.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .contacts import N_TYPES, OTHER, PP, PS
from .pressure import screen_bin
from .regions import region_of
from .velocity import add_value

OK, BAD_WALL, BAD_GRAIN, NO_GRAIN = 0, 1, 2, 3


@njit(cache=True)
def check_contacts(body_i, body_j, wall, n_walls, n_grains):
    """OK, BAD_WALL (a contact without a grain partner and without a valid wall index),
    BAD_GRAIN (a grain index >= n_grains) or NO_GRAIN (a negative first grain), before anything
    is summed: the passes index per-grain arrays with them unchecked."""
    for q in range(body_i.shape[0]):
        if body_j[q] < 0 and (wall[q] < 0 or wall[q] >= n_walls):
            return BAD_WALL
    for q in range(body_i.shape[0]):
        if body_i[q] >= n_grains or body_j[q] >= n_grains:
            return BAD_GRAIN
    for q in range(body_i.shape[0]):
        if body_i[q] < 0:
            return NO_GRAIN
    return OK


@njit(cache=True)
def sample_sums(body_i, body_j, wall, point, normal, fn_in, vt_in, vn, new, slot_i, slot_j, force,
                types_of_walls, reg, k, h, dt, wall_shift, edges, scale, threshold, in_part, p0, ax,
                screen, n_slots,
                count, fsum, dsum, wear, newsum, wear_all, pdf_counts, pdf_stats, imp_counts,
                imp_stats, grain_i, grain_j, torque, screen_sum, prof_i, prof_j):
    """Sum one sample. Inputs per contact: body_i, body_j (-1: a wall), wall, point, normal (an
    empty array: none given), fn, vt, vn, new (empty: not known), slot_i, slot_j (empty: no
    profile), force (empty: no torque). `reg` is `Regions.kernel_args()`, `screen` the screen
    map's (an empty tuple's stand-in: screen_sum of size 0 turns the map off), `in_part[m, w]`
    whether wall w belongs to driven part m.

    Per region and type (flat, region * N_TYPES + type) of the contacts in the chamber: count,
    fsum (clipped Fn), dsum (|vt| dt), wear (K Fn |vt| / H, twice for pp), newsum; wear_all per
    type over every contact (OTHER last); the |vn| histograms of the chamber's contacts and of
    those on their first step; each grain's wear from its chamber contacts as grain i and as
    grain j (grain_i, grain_j); the torque of the wall forces on each part about (p0, ax); the
    chamber's screen contacts' Fn per screen bin; the wear per slot as sphere i and as sphere j."""
    n = fn_in.shape[0]
    shift = normal.shape[0] == n
    has_new = new.shape[0] == n
    has_slots = n_slots > 0 and slot_i.shape[0] == n
    has_force = force.shape[0] == n and in_part.shape[0] > 0
    has_screen = screen_sum.shape[0] > 0
    for q in range(n):
        bj = body_j[q]
        w = wall[q]
        c = PP if bj >= 0 else types_of_walls[w]
        f = fn_in[q]
        if f < 0.0:
            f = 0.0
        vt = abs(vt_in[q])
        rate = k * f * vt / h
        wr = (2.0 if c == PP else 1.0) * rate
        wear_all[c] += wr
        if has_force and bj < 0:
            for m in range(in_part.shape[0]):
                if in_part[m, w]:
                    arx = point[q, 0] - p0[0]
                    ary = point[q, 1] - p0[1]
                    arz = point[q, 2] - p0[2]
                    gx = -force[q, 0]
                    gy = -force[q, 1]
                    gz = -force[q, 2]
                    torque[m] += ((ary * gz - arz * gy) * ax[0] + (arz * gx - arx * gz) * ax[1]
                                  + (arx * gy - ary * gx) * ax[2])
        x = point[q, 0]
        y = point[q, 1]
        z = point[q, 2]
        if shift and bj < 0:
            x = x - normal[q, 0] * wall_shift
            y = y - normal[q, 1] * wall_shift
            z = z - normal[q, 2] * wall_shift
        r = region_of(x, y, z, reg[0], reg[1], reg[2], reg[3], reg[4], reg[5], reg[6], reg[7], reg[8])
        if r < 0 or c == OTHER:
            continue
        key = r * N_TYPES + c
        count[key] += 1.0
        fsum[key] += f
        dsum[key] += vt * dt
        wear[key] += wr
        v = abs(vn[q])
        add_value(v, edges, scale, threshold, pdf_counts, pdf_stats)
        if has_new:
            newsum[key] += 1.0 if new[q] else 0.0
            if new[q]:
                add_value(v, edges, scale, threshold, imp_counts, imp_stats)
        grain_i[body_i[q]] += rate
        if bj >= 0:
            grain_j[bj] += rate
        if has_screen and c == PS:
            b = screen_bin(point[q, 0], point[q, 1], point[q, 2], screen[0], screen[1], screen[2],
                           screen[3], screen[4], screen[5], screen[6], screen[7], screen[8])
            if b >= 0:
                screen_sum[b] += f
        if has_slots:
            si = slot_i[q]
            if si >= 0 and si < n_slots:
                prof_i[si * N_TYPES + c] += rate
            if bj >= 0:
                sj = slot_j[q]
                if sj >= 0 and sj < n_slots:
                    prof_j[sj * N_TYPES + c] += rate


@njit(cache=True)
def grain_sums(pos, gid, reg, t, zone, since, presence, counts, done):
    """The grains' side of a sample: counts[r] += 1 for each grain centre in region r; with
    grain ids (gid, as long as pos; empty: none) also presence[g] += 1 for those in the chamber
    and the residence passes. A pass starts when a grain seen below region 1 is next seen in
    the chamber and ends when it is next seen above region n; a grain that falls back out of
    the bottom ends its pass unfinished. zone[g] is the grain's zone at its last sample (0
    below the chamber, 1 in it, 2 above it, -2 unknown; kept while it is beside the chamber),
    since[g] when it entered from below. done gets the time in the chamber of each pass that
    ends now (sample times, one sample interval apart), in grain order. Returns (passes ended,
    grains that fell back out of the bottom)."""
    track = gid.shape[0] == pos.shape[0]
    z0 = reg[0]
    z_top = reg[0] + reg[2] * reg[1]
    n_done = 0
    n_back = 0
    for q in range(pos.shape[0]):
        r = region_of(pos[q, 0], pos[q, 1], pos[q, 2], reg[0], reg[1], reg[2], reg[3], reg[4], reg[5], reg[6],
                      reg[7], reg[8])
        if r >= 0:
            counts[r] += 1.0
        if not track:
            continue
        g = gid[q]
        z = pos[q, 2]
        if r >= 0:
            presence[g] += 1.0
            zq = 1
        elif z < z0:
            zq = 0
        elif z >= z_top:
            zq = 2
        else:
            zq = -1
        prev = zone[g]
        if prev == 0 and zq == 1:
            since[g] = t
        elif prev == 1 and zq == 2:
            if np.isfinite(since[g]):
                done[n_done] = t - since[g]
                n_done += 1
            since[g] = np.nan
        elif prev == 1 and zq == 0:
            n_back += 1
            since[g] = np.nan
        if zq != -1:
            zone[g] = zq
    return n_done, n_back


def part_matrix(torque_parts: dict, n_walls: int) -> np.ndarray:
    """in_part[m, w]: wall w is one of the walls of the m-th driven part."""
    out = np.zeros((len(torque_parts), max(int(n_walls), 1)), np.bool_)
    for m, walls in enumerate(torque_parts.values()):
        for w in walls:
            if 0 <= int(w) < out.shape[1]:
                out[m, int(w)] = True
    return out


NO_SCREEN = (np.zeros(1), np.zeros(1), 0.0, 0.0, 1.0, 1, 1, 0.0, 1.0)   # a stand-in when the map is off
EMPTY_F = np.zeros(0)
EMPTY_F2 = np.zeros((0, 3))
EMPTY_I = np.zeros(0, np.int64)
EMPTY_B = np.zeros(0, np.bool_)
__all__ = ["OK", "BAD_WALL", "BAD_GRAIN", "NO_GRAIN", "check_contacts", "sample_sums", "grain_sums", "part_matrix",
           "NO_SCREEN", "EMPTY_F", "EMPTY_F2", "EMPTY_I", "EMPTY_B"]
