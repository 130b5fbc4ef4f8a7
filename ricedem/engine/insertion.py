"""Random non-overlapping insertion of bodies into a region (factories)."""
import math

import numpy as np
from numba import njit


@njit(cache=True)
def _try_place(cand_pos, cand_quat, offs, radii, ex_pos, ex_rad, n_ex, placed_pos, placed_rad,
               n_placed):
    """Index of the first candidate whose spheres overlap nothing, or -1. Also returns sphere
    positions of that candidate through placed_pos[n_placed:...]."""
    k = offs.shape[0]
    tmp = np.empty((k, 3))
    for c in range(cand_pos.shape[0]):
        q0, q1, q2, q3 = cand_quat[c, 0], cand_quat[c, 1], cand_quat[c, 2], cand_quat[c, 3]
        r00 = 1 - 2 * (q2 * q2 + q3 * q3)
        r01 = 2 * (q1 * q2 - q0 * q3)
        r02 = 2 * (q1 * q3 + q0 * q2)
        r10 = 2 * (q1 * q2 + q0 * q3)
        r11 = 1 - 2 * (q1 * q1 + q3 * q3)
        r12 = 2 * (q2 * q3 - q0 * q1)
        r20 = 2 * (q1 * q3 - q0 * q2)
        r21 = 2 * (q2 * q3 + q0 * q1)
        r22 = 1 - 2 * (q1 * q1 + q2 * q2)
        ok = True
        for s in range(k):
            ox, oy, oz = offs[s, 0], offs[s, 1], offs[s, 2]
            tmp[s, 0] = cand_pos[c, 0] + r00 * ox + r01 * oy + r02 * oz
            tmp[s, 1] = cand_pos[c, 1] + r10 * ox + r11 * oy + r12 * oz
            tmp[s, 2] = cand_pos[c, 2] + r20 * ox + r21 * oy + r22 * oz
        for s in range(k):
            if not ok:
                break
            for e in range(n_ex):
                dx = tmp[s, 0] - ex_pos[e, 0]
                dy = tmp[s, 1] - ex_pos[e, 1]
                dz = tmp[s, 2] - ex_pos[e, 2]
                rr = radii[s] + ex_rad[e]
                if dx * dx + dy * dy + dz * dz < rr * rr:
                    ok = False
                    break
            if not ok:
                break
            for e in range(n_placed):
                dx = tmp[s, 0] - placed_pos[e, 0]
                dy = tmp[s, 1] - placed_pos[e, 1]
                dz = tmp[s, 2] - placed_pos[e, 2]
                rr = radii[s] + placed_rad[e]
                if dx * dx + dy * dy + dz * dz < rr * rr:
                    ok = False
                    break
        if ok:
            for s in range(k):
                placed_pos[n_placed + s, 0] = tmp[s, 0]
                placed_pos[n_placed + s, 1] = tmp[s, 1]
                placed_pos[n_placed + s, 2] = tmp[s, 2]
                placed_rad[n_placed + s] = radii[s]
            return c
    return -1


def random_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[q[:, 0] < 0] *= -1
    return q


def sample_region(rng, region, n, margin):
    if region["type"] == "cylinder":
        R = region["radius"] - margin
        z0, z1 = region["z"][0] + margin, region["z"][1] - margin
        if R <= 0 or z1 <= z0:
            return None
        r = R * np.sqrt(rng.random(n))
        th = 2 * math.pi * rng.random(n)
        cx, cy = region["center"]
        return np.column_stack([cx + r * np.cos(th), cy + r * np.sin(th), z0 + (z1 - z0) * rng.random(n)])
    lo = np.asarray(region["min"]) + margin
    hi = np.asarray(region["max"]) - margin
    if np.any(hi <= lo):
        return None
    return lo + (hi - lo) * rng.random((n, 3))


def region_bounds(region):
    if region["type"] == "cylinder":
        cx, cy = region["center"]
        R = region["radius"]
        return np.array([cx - R, cy - R, region["z"][0]]), np.array([cx + R, cy + R, region["z"][1]])
    return np.asarray(region["min"], float), np.asarray(region["max"], float)


def place_bodies(rng, region, n, offsets, radii, bounding_radius, ex_pos, ex_rad, max_tries,
                 orient=True):
    """Place up to n bodies; returns (centres (m,3), quats (m,4)) with m <= n."""
    k = len(radii)
    placed_pos = np.empty((n * k, 3))
    placed_rad = np.empty(n * k)
    centres, quats = [], []
    npl = 0
    batch = max(8, min(max_tries, 64))
    for _ in range(n):
        ok = False
        tries = 0
        while tries < max_tries:
            m = min(batch, max_tries - tries)
            cp = sample_region(rng, region, m, bounding_radius)
            if cp is None:
                return np.zeros((0, 3)), np.zeros((0, 4))
            cq = random_quaternions(rng, m) if orient else np.tile([1.0, 0, 0, 0], (m, 1))
            c = _try_place(cp, cq, offsets, radii, ex_pos, ex_rad, len(ex_rad), placed_pos,
                           placed_rad, npl)
            tries += m
            if c >= 0:
                centres.append(cp[c])
                quats.append(cq[c])
                npl += k
                ok = True
                break
        if not ok:
            break
    if not centres:
        return np.zeros((0, 3)), np.zeros((0, 4))
    return np.array(centres), np.array(quats)
