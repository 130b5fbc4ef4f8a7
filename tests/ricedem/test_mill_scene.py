"""The built-in vertical-mill scene: Table 2 values as written, parts named,
the right parts moving, presets that load, --rpm reaching every driven wall."""
import math

import numpy as np
import pytest

from ricedem.engine.simulation import Simulation
from ricedem.scene import load_scene


def test_table2_values_as_written():
    d = load_scene("vertical-mill", fidelity="paper").data
    mats = {m["name"]: m for m in d["materials"]}
    rice, steel = mats["rice"], mats["steel"]
    assert (rice["density"], rice["G"], rice["nu"]) == (1550.0, 1.0e6, 0.25)
    assert (steel["density"], steel["G"], steel["nu"]) == (7800.0, 7.0e8, 0.3)   # density: steel, not in Table 2
    inter = {tuple(i["pair"]): i for i in d["interactions"]}
    pp, pm = inter[("rice", "rice")], inter[("rice", "steel")]
    assert (pp["restitution"], pp["static_friction"], pp["rolling_friction"]) == (0.68, 0.15, 0.01)
    assert (pm["restitution"], pm["static_friction"], pm["rolling_friction"]) == (0.68, 0.1, 0.01)
    assert d["simulation"]["dt"] == 1.5e-5
    assert d["factories"][0]["count"] == 6000
    t = d["templates"][0]
    assert (t["long"], t["short"]) == (6.6e-3, 2.2e-3)
    w = {x["name"]: x for x in d["walls"]}
    assert w["shaft"]["params"]["shaft_diameter"] == 0.020 and w["shaft"]["params"]["shaft_height"] == 0.140
    assert w["screw"]["params"]["screw_pitch"] == 0.012 and w["screw"]["params"]["screw_diameter"] == 0.030
    assert w["screen"]["params"]["screen_side"] == 0.0148
    assert w["hopper"]["radius"] * 2 == pytest.approx(0.082) and w["hopper"]["extent"] == [0.0, 0.19]
    r = w["ribs"]["params"]
    assert (r["rib_length"], r["rib_radial"], r["rib_thickness"]) == (0.080, 0.0035, 0.0042)
    for n in ("shaft", "screw", "ribs"):
        assert w[n]["motion"]["rpm"] == 1400.0


def test_parts_named_and_moving_as_specified():
    sc = load_scene("vertical-mill", overrides={"factories.0.count": "10"}, fidelity="paper")
    sim = Simulation(sc, threads=1)
    parts = {wi.name: wi.part for wi in sim.walls}
    assert parts == {"shaft": "shaft", "screw": "screw", "ribs": "ribs", "screen": "screen",
                     "housing": "housing", "hopper": "hopper", "hopper_floor": "hopper",
                     "hopper_lid": "hopper"}
    moving = {w["name"]: w["motion"] for w in sc.data["walls"] if w["motion"]}
    assert set(moving) == {"shaft", "screw", "ribs"}
    for m in moving.values():
        assert m["type"] == "rotate" and m["axis"] == [0.0, 0.0, 1.0] and m["point"] == [0.0, 0.0, 0.0]
        assert m["start"] == 0.6 and m["driven"]
    # at rest before the start, turning at 1400 rpm after it
    sim.update_walls(0.3)
    assert np.all(sim.wall_om == 0)
    sim.update_walls(0.7)
    om = 1400 * 2 * math.pi / 60
    for name in ("shaft", "screw", "ribs"):
        assert sim.wall_om[sim.wall_index(name)] == pytest.approx([0, 0, om])
    for name in ("screen", "housing", "hopper"):
        assert np.all(sim.wall_om[sim.wall_index(name)] == 0)


def test_rpm_reaches_every_driven_wall():
    sc = load_scene("vertical-mill", fidelity="paper")
    assert sc.set_rpm(700) == 3
    assert {w["name"]: w["motion"]["rpm"] for w in sc.data["walls"] if w["motion"]} == \
        {"shaft": 700, "screw": 700, "ribs": 700}


@pytest.mark.parametrize("preset", ["paper", "fast-dt", "small-hopper", "quick", "warm", "warm-fast", "smoke"])
def test_presets_load_and_keep_the_mill(preset):
    d = load_scene("vertical-mill", fidelity=preset).data
    assert d["fidelity"] == preset
    names = [w["name"] for w in d["walls"]]
    assert names[:5] == ["shaft", "screw", "ribs", "screen", "housing"]
    # every preset keeps Table 2's materials and the 5-sphere grain
    assert d["templates"][0]["n_spheres"] == 5
    assert {m["name"]: m["density"] for m in d["materials"]} == {"rice": 1550.0, "steel": 7800.0}


@pytest.mark.parametrize("rpm", [1400.0, 700.0])
def test_shipped_steady_state_fits_the_scene(rpm):
    """The `warm` presets start from the shipped state of a `paper` run: every grain must sit
    where the rotor (at its saved angle, whatever the rpm) leaves room for it, and the chamber
    must hold the steady charge, not an empty or overfilled one."""
    sc = load_scene("vertical-mill", fidelity="warm-fast")
    sc.set_rpm(rpm)
    sim = Simulation(sc, threads=1)
    meta = sim.initial_state_meta
    assert meta["n_bodies"] == 6000 and meta["rpm"] == 1400.0 and meta["fidelity"] == "paper"
    assert sim.n_active == 6000 and sim.t == 0.0
    sim.rebuild_lists()
    sim.compute_forces()
    # Table 2's soft rice overlaps deeply in the bed (up to ~0.7 x the end-sphere radius in the
    # paper run itself), but a rotor at the wrong angle would put ribs through grains (> 1)
    assert 0.05 < sim.sovl.max() < sim.max_overlap
    ang = {w.name: sim.wall_phase[w.index] for w in sim.walls if w.name in ("shaft", "screw", "ribs")}
    assert len(set(ang.values())) == 1
    assert ang["ribs"] == pytest.approx(1400 * 2 * math.pi / 60 * (meta["t"] - 0.6), rel=1e-9)
    r = np.hypot(sim.bpos[:, 0], sim.bpos[:, 1])
    in_chamber = ((r < 0.0193) & (sim.bpos[:, 2] > 0.05) & (sim.bpos[:, 2] < 0.13)).sum()
    assert 1200 < in_chamber < 1700      # the paper run's steady charge: ~1440 grains
