"""Normal term: Hertz spring with the EDEM/LIGGGHTS non-linear dashpot.

F_n = (4/3) E* sqrt(R* d) d  -  2 sqrt(5/6) beta sqrt(S_n m*) v_n,    S_n = 2 E* sqrt(R* d),
beta = ln e / sqrt(ln^2 e + pi^2)  (beta <= 0),  v_n > 0 while approaching.
Positive F_n pushes the two bodies apart. With `attract` true (EDEM/LIGGGHTS default,
LIGGGHTS `limitForce off`) F_n may turn slightly negative at the end of a damped contact;
that is what makes the rebound speed exactly e v_in. With `attract` false the force is clipped
at zero and beta comes from `params.beta_no_attraction(e)` so that e is still returned.
"""
import math

from numba import njit

SQRT_5_6 = math.sqrt(5.0 / 6.0)


@njit(inline="always", cache=True)
def normal_force(delta, vn, Estar, Rstar, mstar, beta, attract):
    sq = math.sqrt(Rstar * delta)
    kn = 4.0 / 3.0 * Estar * sq
    sn = 2.0 * Estar * sq
    gamma = -2.0 * SQRT_5_6 * beta * math.sqrt(sn * mstar)
    fel = kn * delta
    fn = fel + gamma * vn
    if not attract and fn < 0.0:
        fn = 0.0
    return fn, fel
