"""Contact force terms. One file per term, all with the same shape of hook:

* `hertz.normal_force(delta, vn, Estar, Rstar, mstar, beta, attract) -> (fn, kn_delta)`
* `tangential.tangential_force(...)` -> tangential force on i and the new spring history
* `rolling.rolling_edem_a(...)`, `rolling.rolling_cdt(...)` -> rolling torque on i

They are `numba.njit(inline="always")` functions; `ricedem.engine.kernels` calls only the terms
that the scene's `effects` list names (compile-time flags), so an unnamed term runs no code.
`params.py` turns materials and interactions into the per-pair tables the kernels read.
"""
