"""The contact sample's rows gathered from the engine's per-pair and per-wall-candidate arrays
in one compiled pass each (engine/views.contact_sample). The geometry is the same arithmetic as
numpy's on whole arrays: |d| = sqrt((dx^2 + dy^2) + dz^2), n = d / |d|, and the point on the
plane of the overlap, x_i + n (r_i - delta / 2)."""
import math

import numpy as np
from numba import njit, prange

from .kernels.common import W_MESH


@njit(parallel=True, cache=True)
def pair_rows(act, pi, pj, spos, srad, sbody, body_id, pfn, pvt, pvn, pnew,
              body_i, body_j, sph_i, sph_j, point, normal, fn, vt, vn, new):
    """Rows 0 .. len(act) of the sample's arrays from the touching pairs `act`."""
    for q in prange(act.shape[0]):
        k = act[q]
        i = pi[k]
        j = pj[k]
        dx = spos[j, 0] - spos[i, 0]
        dy = spos[j, 1] - spos[i, 1]
        dz = spos[j, 2] - spos[i, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        den = dist if dist > 0 else 1.0
        nx = dx / den
        ny = dy / den
        nz = dz / den
        delta = srad[i] + srad[j] - dist
        h = srad[i] - 0.5 * delta
        point[q, 0] = spos[i, 0] + nx * h
        point[q, 1] = spos[i, 1] + ny * h
        point[q, 2] = spos[i, 2] + nz * h
        normal[q, 0] = nx
        normal[q, 1] = ny
        normal[q, 2] = nz
        body_i[q] = body_id[sbody[i]]
        body_j[q] = body_id[sbody[j]]
        sph_i[q] = i
        sph_j[q] = j
        fn[q] = pfn[k]
        vt[q] = pvt[k]
        vn[q] = pvn[k]
        new[q] = pnew[k] != 0


@njit(parallel=True, cache=True)
def wall_rows(we, owner, off, wc_wall, wc_elem, wall_type, tri_offset, sbody, body_id, wcp, wnrm,
              wfn, wvt, wvn, wnew, wfv, body_i, body_j, wall, element, sph_i, sph_j, point, normal,
              fn, vt, vn, new, force):
    """Rows off .. off + len(we) of the sample's arrays from the active wall candidates `we`
    (owner: the sphere of each)."""
    for q in prange(we.shape[0]):
        k = we[q]
        r = off + q
        s = owner[q]
        w = wc_wall[k]
        body_i[r] = body_id[sbody[s]]
        body_j[r] = -1
        wall[r] = w
        element[r] = wc_elem[k] - tri_offset[w] if wall_type[w] == W_MESH else -1
        sph_i[r] = s
        sph_j[r] = -1
        for c in range(3):
            point[r, c] = wcp[k, c]
            normal[r, c] = wnrm[k, c]
            force[r, c] = wfv[k, c]
        fn[r] = wfn[k]
        vt[r] = wvt[k]
        vn[r] = wvn[k]
        new[r] = wnew[k] != 0
