"""Compile the two force kernels in a second process while this one compiles the rest of a step.

With an empty Numba cache the mill's first step costs about 42 s on the project's 2-core
machine, 24 s of it in `pair_forces` and `sphere_forces` (docs/performance.md,
"Compilation"). `start(sim)` hands those two to a second interpreter
(`python -m ricedem.engine.compile_helper`) that builds the same scene and calls
`compute_forces` once, so that they land in the on-disk cache while this process compiles
the integration and the rebuild; `Helper.wait` blocks before this process's first force call
until the helper is done, and that call then loads them from the cache. Nothing else
changes: the kernels, their arguments and so every number are the same.

Only when it can pay: a scene of MIN_SPHERES spheres or more, two cores or more, kernels
cached on disk, and no cached specialisation of the force kernels at all (a filled cache is
loaded in about a second). RICEDEM_PARALLEL_COMPILE=0 turns it off.
"""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

from . import kernels as K

MIN_SPHERES = 5000
WAIT_S = 300.0            # longest wait for the helper before compiling here after all
_started: set = set()     # effect sets handed to a helper by this process


def _cold() -> bool:
    """True when the on-disk cache holds no specialisation of either force kernel (numba's
    cache index files; False when their location cannot be read)."""
    try:
        paths = [Path(k._cache._cache_file._index_path) for k in (K.pair_forces, K.sphere_forces)]
    except AttributeError:
        return False
    return not any(p.exists() for p in paths)


class Helper:
    """The helper process and the file that passed it the scene."""

    def __init__(self, proc: subprocess.Popen, scene_file: str):
        self.proc, self.scene_file = proc, scene_file

    def wait(self) -> None:
        """Let the helper finish (its kernels are then in the cache); stop it if it takes too
        long. This process compiles whatever the helper did not leave in the cache."""
        try:
            self.proc.wait(WAIT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        finally:
            Path(self.scene_file).unlink(missing_ok=True)


def start(sim) -> Helper | None:
    """A started helper process for `sim`'s force kernels, or None when it would not pay. A
    separate interpreter (not a multiprocessing child), so that a user's script is never
    re-imported."""
    if os.environ.get("RICEDEM_PARALLEL_COMPILE", "1") == "0":
        return None
    if sim.S < MIN_SPHERES or (os.cpu_count() or 1) < 2:
        return None
    key = tuple(sorted(sim.effects))
    if key in _started or not _cold():
        return None
    _started.add(key)
    path = None
    try:
        fd, path = tempfile.mkstemp(prefix="ricedem-scene-", suffix=".pkl")
        with os.fdopen(fd, "wb") as f:
            pickle.dump(sim.scene, f)
        env = dict(os.environ, RICEDEM_PARALLEL_COMPILE="0", NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
        # run from the folder that holds this ricedem, so that `-m` imports this very package
        proc = subprocess.Popen([sys.executable, "-m", "ricedem.engine.compile_helper", path], env=env,
                                cwd=str(Path(__file__).resolve().parents[2]),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        # no helper then: this process compiles everything itself, as without one
        if path is not None:
            Path(path).unlink(missing_ok=True)
        return None
    return Helper(proc, path)
