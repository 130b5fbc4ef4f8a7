"""The force kernels' compile helper (engine/warmup.py): when it starts, what it is given, and
that waiting for it never blocks a run (the time it saves is measured by
benchmarks/bench_mill_compile.py)."""
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np

from ricedem import Simulation
from ricedem.engine import warmup
from ricedem.testing import floor, make_scene, sphere


def _bed(n):
    parts = [sphere([0.003 * (i % 20), 0.003 * ((i // 20) % 20), 0.0015 + 0.003 * (i // 400)]) for i in range(n)]
    return make_scene(parts, [floor()], extra_sim={"domain": {"min": [-0.01] * 3, "max": [0.07, 0.07, 0.1]}})


class _FakePopen:
    calls = []

    def __init__(self, cmd, env=None, **kw):
        self.cmd, self.env = cmd, env
        _FakePopen.calls.append(self)

    def wait(self, timeout=None):
        return 0


def test_helper_starts_only_for_a_large_scene_with_a_cold_cache(monkeypatch):
    monkeypatch.setattr(warmup.subprocess, "Popen", _FakePopen)
    monkeypatch.setattr(warmup, "_started", set())
    monkeypatch.delenv("RICEDEM_PARALLEL_COMPILE", raising=False)
    _FakePopen.calls.clear()
    monkeypatch.setattr(warmup, "_cold", lambda: False)
    assert Simulation(_bed(6000)).compile_helper is None            # the cache holds the kernels
    monkeypatch.setattr(warmup, "_cold", lambda: True)
    assert Simulation(_bed(200)).compile_helper is None             # small: compiling is not the cost
    monkeypatch.setenv("RICEDEM_PARALLEL_COMPILE", "0")
    assert Simulation(_bed(6000)).compile_helper is None            # turned off
    monkeypatch.delenv("RICEDEM_PARALLEL_COMPILE")
    sim = Simulation(_bed(6000))
    h = sim.compile_helper
    assert h is not None and len(_FakePopen.calls) == 1
    cmd, env = _FakePopen.calls[0].cmd, _FakePopen.calls[0].env
    assert cmd[:3] == [sys.executable, "-m", "ricedem.engine.compile_helper"]
    assert env["RICEDEM_PARALLEL_COMPILE"] == "0"                   # the helper starts no helper
    scene = pickle.loads(Path(cmd[3]).read_bytes())                 # it gets this very scene
    assert scene.to_json() == sim.scene.to_json()
    assert Simulation(_bed(6000)).compile_helper is None            # once per effect set
    sim.step(2)                                                     # waits for it, then runs
    assert sim.compile_helper is None and not Path(cmd[3]).exists()
    assert np.all(np.isfinite(sim.bpos))


def test_a_helper_that_hangs_is_stopped(monkeypatch, tmp_path):
    monkeypatch.setattr(warmup, "WAIT_S", 0.2)
    f = tmp_path / "scene.pkl"
    f.write_bytes(b"")
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    warmup.Helper(p, str(f)).wait()
    assert p.poll() is not None and not f.exists()


def test_the_helper_compiles_from_the_scene_it_is_given(tmp_path):
    """The helper as the engine runs it, on a small scene: it loads the pickled scene, builds the
    simulation, calls the force kernels and exits 0."""
    f = tmp_path / "scene.pkl"
    f.write_bytes(pickle.dumps(_bed(50)))
    r = subprocess.run([sys.executable, "-m", "ricedem.engine.compile_helper", str(f)], capture_output=True,
                       text=True, timeout=600, env=dict(os.environ, RICEDEM_PARALLEL_COMPILE="0"))
    assert r.returncode == 0, r.stderr
    assert not f.exists()


def test_no_helper_when_it_cannot_be_started(monkeypatch):
    """A helper that cannot start (here: no interpreter to run) leaves the run to compile
    everything itself; the scene file is not left behind."""
    def broken(*a, **kw):
        raise OSError("no such file")
    monkeypatch.setattr(warmup.subprocess, "Popen", broken)
    monkeypatch.setattr(warmup, "_started", set())
    monkeypatch.setattr(warmup, "_cold", lambda: True)
    monkeypatch.delenv("RICEDEM_PARALLEL_COMPILE", raising=False)
    made = []
    real = warmup.tempfile.mkstemp
    monkeypatch.setattr(warmup.tempfile, "mkstemp", lambda **kw: made.append(real(**kw)) or made[-1])
    sim = Simulation(_bed(6000))
    assert sim.compile_helper is None and len(made) == 1 and not Path(made[0][1]).exists()
    sim.step(1)
