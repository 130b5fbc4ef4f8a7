"""Numba kernels of one time step. Flat arrays in, arrays written in place; no Python objects.

Compile-time flags (``numba.literally``), one cached specialisation per combination:
  tang  -- tangential Mindlin spring ("hertz_mindlin")
  cap   -- Coulomb cap on it ("coulomb_friction")
  roll  -- 0 none, 1 EDEM type A ("rolling_friction"), 2 LIGGGHTS cdt ("rolling_friction_cdt")
  wear  -- per-contact F_n, |v_t|, |v_n| bookkeeping and work sums ("wear")
  grav  -- gravity ("gravity")
  share -- contacts of one body pair share its dashpot mass ("shared_damping", share.py)
  clumps -- multi-sphere bodies present (quaternion integration, sphere offsets)
A term whose flag is off is pruned at compile time, so it runs no code. (Whether mesh walls
exist is a run-time branch: it is geometry, not a force term.)

All prange loops are in gather form (iteration i writes only slot i), so results are bitwise
identical for any thread count.
"""
import numba

from .cache import prepare_cache


def _prefer_openmp():
    """Numba picks its thread pool at the first parallel call: TBB first by default. On this
    project's 2-core machine one TBB parallel region cost 80-400 us to start on 2 threads,
    OpenMP's 2 us (docs/performance.md), and a mill step starts a dozen. So OpenMP comes
    first, then TBB, then Numba's own pool, unless the user chose (NUMBA_THREADING_LAYER or
    NUMBA_THREADING_LAYER_PRIORITY). Numba's OpenMP layer is not fork-safe: our process
    pools start their workers with 'spawn' (ricemill/jobs.py)."""
    import os
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    if numba.config.THREADING_LAYER == "default":
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


_prefer_openmp()

from .common import AC_F, AC_OVL, AC_T, AC_WEAR, AC_WIDTH, W_CYL, W_MESH, W_PLANE  # noqa: E402
from .integrate import first_half, second_half  # noqa: E402
from .pair import pair_forces  # noqa: E402
from .share import MAX_PARTNERS, share_factors  # noqa: E402
from .wall import closest_on_triangle, sphere_forces  # noqa: E402

# Calling a literal-specialised kernel through its dispatcher costs ~10-500 ms per call (numba
# re-resolves the literal types every time). `call` dispatches once per flag combination (which
# compiles, or loads the on-disk cache) and from then on calls the compiled entry point directly.
_ENTRY = {}


def call(kernel, nflags, *args):
    key = (kernel.py_func.__name__,) + tuple(args[:nflags])
    ep = _ENTRY.get(key)
    if ep is not None:
        return ep(*args)
    out = kernel(*args)
    for sig, cres in kernel.overloads.items():
        ok = True
        for i in range(nflags):
            lv = getattr(sig[i], "literal_value", None)
            if lv is None or lv != args[i] or type(lv) is not type(args[i]):
                ok = False
                break
        if ok:
            _ENTRY[key] = cres.entry_point
            break
    return out

__all__ = ["AC_F", "AC_OVL", "AC_T", "AC_WEAR", "AC_WIDTH", "MAX_PARTNERS", "W_CYL", "W_MESH",
           "W_PLANE", "call", "closest_on_triangle", "first_half", "pair_forces", "prepare_cache",
           "second_half", "share_factors", "sphere_forces"]
