"""Effect "shared_damping": the dashpot mass of contacts that one body pair shares.

A multi-sphere grain that rests on a plane with two spheres, or touches another grain with
two sphere pairs, has two contacts in parallel. Each contact's dashpot is sized for the
whole (reduced) mass, so together they damp like sqrt(n) times one contact: a flat two-sphere
grain dropped on a plane with e = 0.68 rebounds at 0.577 of its speed (docs/contact_model.md).
With this effect the n contacts of a body pair (or of a body and one wall) each take m*/n in
their dashpots, so the pair's stiffness n k and damping n c(m*/n) have the damping ratio of
one contact: the restitution of the body pair is e again. The stiffness is unchanged.

n is counted from the touch flags of the previous step (carried across list rebuilds): the
contacts of the pair that touched then, plus this one if it is new. So a contact's first step
damps as if the others that start at the same step were not there yet; over a contact that
lasts tens of steps this moves the rebound speed by well under one per cent (`ricedem verify
--case multisphere_damping` states its tolerance).
"""
import numpy as np
from numba import njit, prange

MAX_PARTNERS = 32       # bodies one body can touch at once (overflow is reported, not hidden)


@njit(parallel=True, cache=True)
def share_factors(bs_start, sbody, pstart, pj, ptouch, wstart, wc_wall, wtouch,
                  part_b, part_n, part_c, wcount, pshare, wshare):
    """pshare[k] = 1 / n of pair k's body pair, wshare[e] = 1 / n of wall contact e's body and
    wall. part_b/part_c (B, MAX_PARTNERS), part_n (B,), wcount (B, W): scratch. Returns the
    number of bodies whose touching partners overflowed MAX_PARTNERS (0 when all is well)."""
    B = bs_start.shape[0] - 1
    M = part_b.shape[1]
    W = wcount.shape[1]
    over = np.zeros(B, np.int64)
    # pass 1: per body, its touching partner bodies (rows of its own spheres) and wall counts
    for b in prange(B):
        n = 0
        for w in range(W):
            wcount[b, w] = 0
        for s in range(bs_start[b], bs_start[b + 1]):
            for k in range(pstart[s], pstart[s + 1]):
                if ptouch[k] == 0:
                    continue
                bj = sbody[pj[k]]
                found = False
                for q in range(n):
                    if part_b[b, q] == bj:
                        part_c[b, q] += 1
                        found = True
                        break
                if not found:
                    if n < M:
                        part_b[b, n] = bj
                        part_c[b, n] = 1
                        n += 1
                    else:
                        over[b] = 1
            for e in range(wstart[s], wstart[s + 1]):
                if wtouch[e] != 0:
                    wcount[b, wc_wall[e]] += 1
        part_n[b] = n
    # pass 2: each contact's share (a pair may be listed in the rows of either body)
    for b in prange(B):
        for s in range(bs_start[b], bs_start[b + 1]):
            for k in range(pstart[s], pstart[s + 1]):
                bj = sbody[pj[k]]
                n = 1 - ptouch[k]
                for q in range(part_n[b]):
                    if part_b[b, q] == bj:
                        n += part_c[b, q]
                        break
                for q in range(part_n[bj]):
                    if part_b[bj, q] == b:
                        n += part_c[bj, q]
                        break
                pshare[k] = 1.0 / n
            for e in range(wstart[s], wstart[s + 1]):
                n = wcount[b, wc_wall[e]] + 1 - wtouch[e]
                wshare[e] = 1.0 / n
    return over.sum()
