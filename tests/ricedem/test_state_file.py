"""Warm starts: state files (`ricedem save-state`, `simulation.initial_state`)."""
import math

import numpy as np
import pytest
from click.testing import CliRunner

from ricedem import Simulation
from ricedem.cli import main as cli
from ricedem.engine.state_file import StateFileError, read_state, write_state
from ricedem.output.checkpoint import load_checkpoint, save_checkpoint
from ricedem.scene import SceneError
from ricedem.testing import floor, make_scene

TM = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]


def _scene(tmp_path, count=24, rpm=600.0, start=0.0, initial_state=None, more_walls=(), fit=None,
           region_z=(0.056, 0.08)):
    fac = [{"template": "rice", "material": "rice", "count": count,
            "region": {"type": "cylinder", "center": [0, 0], "radius": 0.022, "z": list(region_z)}}]
    screw = {"type": "mesh", "name": "screw", "material": "steel",
             "builder": "ricedem.mill.geometry:build_part", "params": {"kind": "screw"},
             "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": rpm,
                        "start": start}}
    extra = {"domain": {"min": [-0.05, -0.05, -0.01], "max": [0.05, 0.05, 0.1]}}
    if initial_state is not None:
        extra["initial_state"] = str(initial_state)
    if fit is not None:
        extra["initial_state_fit"] = fit
    return make_scene(walls=[floor(), screw, *more_walls], templates=TM, factories=fac, dt=1e-5,
                      extra_sim=extra)


def test_warm_start_puts_bodies_and_rotor_back(tmp_path):
    a = Simulation(_scene(tmp_path, rpm=600.0, start=0.002))
    a.step(400)                                   # t = 4 ms: the screw has turned 0.126 rad
    f = write_state(a, tmp_path / "s.npz", source="test")
    meta = read_state(f)["meta"]
    assert meta["n_bodies"] == 24 and meta["t"] == pytest.approx(0.004)
    # another speed and another start time: the rotor must still start where a left it
    b = Simulation(_scene(tmp_path, rpm=150.0, start=0.0, initial_state=f))
    assert b.t == 0.0 and b.n_active == 24
    assert np.abs(b.tri_v - a.tri_v).max() < 1e-12
    assert np.abs(b.bpos - a.bpos).max() < 1e-8          # float32 storage: ~1e-9 m here
    assert np.abs(b.bvel - a.bvel).max() < 1e-6
    assert np.abs(b.spos - a.spos).max() < 1e-8
    ang_a = 600 * 2 * math.pi / 60 * (0.004 - 0.002)
    assert b.wall_phase[1] == pytest.approx(ang_a, rel=1e-12)
    b.step(100)                                    # then it turns at its own rpm
    assert b.wall_state[1, 0] == pytest.approx(ang_a + 150 * 2 * math.pi / 60 * 100 * 1e-5, rel=1e-9)
    assert b.n_active == 24 and np.all(np.isfinite(b.bpos))


def test_phase_survives_checkpoint_resume(tmp_path):
    a = Simulation(_scene(tmp_path))
    a.step(200)
    f = write_state(a, tmp_path / "s.npz")
    b = Simulation(_scene(tmp_path, rpm=300.0, initial_state=f))
    b.step(50)
    save_checkpoint(b, tmp_path / "ck.npz")
    c = Simulation(_scene(tmp_path, rpm=300.0, initial_state=f))
    load_checkpoint(c, tmp_path / "ck.npz")
    assert c.wall_phase[1] == b.wall_phase[1]
    b.step(50)
    c.step(50)
    assert np.array_equal(b.bpos, c.bpos) and np.array_equal(b.tri_v, c.tri_v)


def test_state_of_another_particle_set_is_refused(tmp_path):
    a = Simulation(_scene(tmp_path, count=24))
    f = write_state(a, tmp_path / "s.npz")
    with pytest.raises(SceneError) as ei:
        Simulation(_scene(tmp_path, count=23, initial_state=f))
    msg = str(ei.value)
    assert "simulation.initial_state" in msg and str(tmp_path / "s.npz") in msg
    assert "24 bodies" in msg and "23" in msg and "different particle set" in msg


def test_missing_or_foreign_state_file(tmp_path):
    with pytest.raises(SceneError) as ei:
        _scene(tmp_path, initial_state=tmp_path / "nope.npz")
    assert "nope.npz: file not found" in str(ei.value) and "ricedem save-state" in str(ei.value)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(SceneError) as ei:
        Simulation(_scene(tmp_path, initial_state=tmp_path / "other.npz"))
    assert "not a ricedem state file (missing bpos" in str(ei.value)


def test_changed_geometry_warns(tmp_path):
    a = Simulation(_scene(tmp_path))
    f = write_state(a, tmp_path / "s.npz")
    sc = _scene(tmp_path, initial_state=f)
    sc.data["walls"][0]["point"] = [0.0, 0.0, -1e-3]       # floor moved since the state was saved
    with pytest.warns(UserWarning, match="other walls or grain templates"):
        Simulation(sc)


def test_save_state_cli(tmp_path):
    from ricedem.run import simulate_scene
    simulate_scene(_scene(tmp_path), tmp_path / "run", duration=2e-3, progress=False,
                   checkpoint_every=1e-3)
    r = CliRunner().invoke(cli, ["save-state", str(tmp_path / "run"), "--out", str(tmp_path / "w.npz")])
    assert r.exit_code == 0, r.output
    assert "state of 24 bodies at t = 0.002 s" in r.output
    d = read_state(tmp_path / "w.npz")
    assert d["meta"]["source"].endswith("(checkpoint at t = 0.002 s)")
    r = CliRunner().invoke(cli, ["save-state", str(tmp_path), "--out", str(tmp_path / "x.npz")])
    assert r.exit_code == 2
    assert f"{tmp_path / 'checkpoint.npz'}: not found" in r.output
    assert not (tmp_path / "x.npz").exists()
    r = CliRunner().invoke(cli, ["save-state", str(tmp_path / "run"), "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "must end in .npz" in r.output


def test_read_state_rejects_garbage(tmp_path):
    (tmp_path / "g.npz").write_bytes(b"not a zip")
    with pytest.raises(StateFileError, match="not a readable state file"):
        read_state(tmp_path / "g.npz")


def _block(tmp_path):
    """A closed square prism around the axis, 0..70 mm high: grains of the 24-grain fill near
    the axis lie inside it."""
    from ricedem import TriMesh
    from ricedem.mill.geometry import closed_cylinder
    v, f = closed_cylinder(0.012, 0.0, 0.07, 4, 1.0)
    TriMesh(v, f, "block").to_stl(tmp_path / "block.stl")
    return {"type": "mesh", "name": "block", "material": "steel", "file": str(tmp_path / "block.stl")}


def _with_block(tmp_path, f, fit=None):
    return _scene(tmp_path, initial_state=f, more_walls=[_block(tmp_path)], fit=fit, region_z=(0.082, 0.095))


def test_warm_start_into_a_changed_mill_relocates_the_cut_grains(tmp_path):
    from ricedem.engine.fit import cut_bodies
    a = Simulation(_scene(tmp_path))
    saved = a.bpos.copy()
    f = write_state(a, tmp_path / "s.npz")
    with pytest.warns(UserWarning, match='initial_state_fit = "relocate"'):
        stop = Simulation(_with_block(tmp_path, f))
    cut = cut_bodies(stop)
    r = np.hypot(saved[:, 0], saved[:, 1])
    assert len(cut) > 0 and np.all(r[cut] < 0.012 * 1.5)        # the grains near the axis
    assert stop.initial_state_meta.get("relocated") is None        # by default nothing moves
    with pytest.warns(UserWarning, match="the grains its walls cut are moved"):
        b = Simulation(_with_block(tmp_path, f, fit="relocate"))
    assert b.initial_state_meta["relocated"] == len(cut)
    assert len(cut_bodies(b)) == 0 and b.n_active == 24
    moved = np.zeros(24, bool)
    moved[cut] = True
    assert np.array_equal(b.bpos[~moved], saved[~moved].astype(np.float32))   # the others stay put (float32 state)
    assert np.all(b.bpos[moved, 2] > 0.08) and np.all(b.bvel[moved] == 0.0)
    b.step(50)                                                     # and the run goes on


def test_initial_state_fit_is_checked(tmp_path):
    with pytest.raises(SceneError, match="simulation.initial_state_fit: must be one of"):
        _scene(tmp_path, fit="move")
