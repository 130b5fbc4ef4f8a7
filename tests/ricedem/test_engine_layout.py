"""The engine's shared pieces: the effect registry, the explicit kernel-cache step, the one
rule for driven walls, and the state object's snapshot/restore."""
import numpy as np
import pytest

from ricedem.contact import effects
from ricedem.contact.effects import KernelFlags
from ricedem.engine.kernels import cache
from ricedem.scene import SceneError, driven_walls
from ricedem.testing import floor, make_scene, sphere


def test_registry_gives_the_kernel_flags():
    f = KernelFlags.of(["hertz_mindlin", "coulomb_friction", "rolling_friction_cdt", "wear"])
    assert (f.tang, f.cap, f.roll, f.wear, f.grav) == (True, True, effects.ROLL_CDT, True, False)
    f = KernelFlags.of(["hertz", "gravity"])
    assert (f.tang, f.cap, f.roll, f.wear, f.grav) == (False, False, effects.ROLL_NONE, False, True)


@pytest.mark.parametrize("eff, msg", [
    (["hertz_mindlin", "glue"], "unknown effect 'glue'"),
    (["gravity"], "needs a normal contact term"),
    (["hertz", "coulomb_friction"], "caps the tangential spring"),
    (["hertz_mindlin", "rolling_friction", "rolling_friction_cdt"], "choose one of"),
])
def test_scene_refuses_what_the_registry_refuses(eff, msg):
    assert msg in effects.check(eff)
    with pytest.raises(SceneError, match="simulation.effects: .*" + msg):
        make_scene([sphere([0, 0, 0.01])], [floor()], effects=eff)


def test_prepare_cache_drops_stale_kernels_once(tmp_path, monkeypatch):
    pyc = tmp_path / "__pycache__"
    pyc.mkdir()
    (pyc / "pair.pair_forces-12.py311.nbi").write_bytes(b"x")
    (pyc / "kernels.deps").write_text("an old hash")
    (tmp_path / "cache.py").write_text("")            # prepare_cache looks beside its own file
    monkeypatch.setattr(cache, "__file__", str(tmp_path / "cache.py"))
    monkeypatch.setattr(cache, "sources", lambda: [tmp_path / "cache.py"])
    monkeypatch.setattr(cache, "_done", False)
    assert cache.prepare_cache() is True
    assert not (pyc / "pair.pair_forces-12.py311.nbi").exists()
    assert (pyc / "kernels.deps").read_text() != "an old hash"
    (pyc / "pair.pair_forces-12.py311.nbi").write_bytes(b"x")
    assert cache.prepare_cache() is False                     # once per process
    monkeypatch.setattr(cache, "_done", False)
    assert cache.prepare_cache() is False                     # hash unchanged: nothing deleted
    assert (pyc / "pair.pair_forces-12.py311.nbi").exists()


def _rotating(name, driven=None):
    mot = {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 100.0}
    if driven is not None:
        mot["driven"] = driven
    return {"name": name, "motion": mot}


def test_driven_walls_marked_or_all_rotating():
    d = {"walls": [_rotating("a"), _rotating("b"), {"name": "c", "motion": None}]}
    assert [w["name"] for w in driven_walls(d)] == ["a", "b"]
    d["walls"][1]["motion"]["driven"] = True
    assert [w["name"] for w in driven_walls(d)] == ["b"]


def test_snapshot_restore_round_trip_keeps_every_array():
    from ricedem import Simulation
    sc = make_scene([sphere([0.0021 * k, 0, 0.0012 + 0.0003 * k], vel=(0.01 * k, 0, 0)) for k in range(3)],
                    [floor()], effects=["hertz_mindlin", "coulomb_friction", "gravity", "wear"])
    a = Simulation(sc)
    a.step(30)
    snap = a.snapshot()
    b = Simulation(sc)
    b.restore(snap)
    a.step(20)
    b.step(20)
    for k in ("bpos", "bvel", "bomega", "wear_pp_s", "wear_pw_s", "phist"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
