"""Contact force terms. One file per term, all with the same shape of hook:

* `hertz.normal_force(delta, vn, Estar, sq, sm, gam_n, attract) -> (fn, kn_delta)`
* `tangential.tangential_force(...)` -> tangential force on i and the new spring history
* `rolling.rolling_torque(...)` -> rolling torque on i (EDEM type A and LIGGGHTS cdt differ only
  in the torque's magnitude, which the kernel passes)

sq = sqrt(R* d) and sm = sqrt(sq m*) are computed once per contact by the kernel and shared.

They are `numba.njit(inline="always")` functions; `ricedem.engine.kernels` calls only the terms
that the scene's `effects` list names (compile-time flags), so an unnamed term runs no code.
`params.py` turns materials and interactions into the per-pair tables the kernels read.
"""
