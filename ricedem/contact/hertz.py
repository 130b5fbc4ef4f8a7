"""Normal term: Hertz spring with the EDEM/LIGGGHTS non-linear dashpot.

F_n = (4/3) E* sqrt(R* d) d  -  2 sqrt(5/6) beta sqrt(S_n m*) v_n,    S_n = 2 E* sqrt(R* d),
beta = ln e / sqrt(ln^2 e + pi^2)  (beta <= 0),  v_n > 0 while approaching.
Positive F_n pushes the two bodies apart. With `attract` true (EDEM/LIGGGHTS default,
LIGGGHTS `limitForce off`) F_n may turn slightly negative at the end of a damped contact;
that is what makes the rebound speed exactly e v_in. With `attract` false the force is clipped
at zero and beta comes from `params.beta_no_attraction(e)` so that e is still returned.

The kernel computes the contact's square roots once for all terms: sq = sqrt(R* d) and
sm = sqrt(sq m*). Then S_n = 2 E* sq and sqrt(S_n m*) = sqrt(2 E*) sm, so the damping
coefficient is gam_n sm with gam_n = -2 sqrt(5/6) beta sqrt(2 E*) from the pair table
(params.GAM_N). Same value, one square root fewer per contact (the tangential term reuses sm).
"""
from numba import njit


@njit(inline="always", cache=True)
def normal_force(delta, vn, Estar, sq, sm, gam_n, attract):
    """Normal force (positive: repulsive) and its elastic part k_n d; sq = sqrt(R* d),
    sm = sqrt(sq m*), gam_n = -2 sqrt(5/6) beta sqrt(2 E*)."""
    fel = 4.0 / 3.0 * Estar * sq * delta
    fn = fel + gam_n * sm * vn
    if not attract and fn < 0.0:
        fn = 0.0
    return fn, fel
