"""Scene loading and validation: the docs/contracts.md minimal subset, errors naming file/key."""
import textwrap

import pytest

from ricedem.scene import SceneError, load_scene

MIN = textwrap.dedent("""
    [simulation]
    dt = 1e-6
    duration = 2e-3
    gravity = [0.0, 0.0, -9.81]
    effects = ["hertz_mindlin", "coulomb_friction", "rolling_friction", "gravity"]

    [[materials]]
    name = "rice"
    density = 1550.0
    shear_modulus = 1.0e6
    poisson = 0.25

    [[interactions]]
    pair = ["rice", "rice"]
    restitution = 0.68
    static_friction = 0.15
    rolling_friction = 0.01

    [[particles]]
    material = "rice"
    radius = 1.1e-3
    position = [0.0, 0.0, 0.01]
    velocity = [0.0, 0.0, -0.2]
    angular_velocity = [0.0, 0.0, 0.0]

    [[walls]]
    type = "plane"
    material = "rice"
    point = [0.0, 0.0, 0.0]
    normal = [0.0, 0.0, 1.0]

    [fidelity.quick]
    "simulation.duration" = 1e-3
""")


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_minimal_contract_scene(tmp_path):
    sc = load_scene(write(tmp_path, MIN))
    d = sc.data
    assert d["simulation"]["dt"] == 1e-6
    assert d["materials"][0]["E"] == pytest.approx(2.5e6)          # E = 2 G (1 + nu)
    assert d["particles"][0]["radius"] == 1.1e-3
    assert d["walls"][0]["name"] == "plane0" and d["walls"][0]["part"] == "plane0"
    assert d["fidelity_presets"] == ["quick"]


@pytest.mark.parametrize("old,new,key", [
    ("radius = 1.1e-3", "radius = -1.1e-3", "particles[0].radius"),
    ("restitution = 0.68", "restitution = 1.2", "interactions[0].restitution"),
    ("restitution = 0.68", "restitution = 0.0", "interactions[0].restitution"),
    ("poisson = 0.25", "poisson = 0.5", "materials[0].poisson"),
    ('[[particles]]\nmaterial = "rice"', '[[particles]]\nmaterial = "rize"', "particles[0].material"),
    ("dt = 1e-6", "dt = 1e-6\nbogus = 3", "simulation.bogus"),
    ('"gravity"]', '"gravity", "magic"]', "simulation.effects"),
])
def test_refused_with_file_and_key(tmp_path, old, new, key):
    text = MIN.replace(old, new, 1)
    assert text != MIN
    p = write(tmp_path, text)
    with pytest.raises(SceneError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert str(p) in msg and key.split("[")[0] in msg


def test_missing_interaction_pair_named(tmp_path):
    text = MIN.replace('[[walls]]\ntype = "plane"\nmaterial = "rice"',
                       '[[materials]]\nname = "steel"\nshear_modulus = 7e8\npoisson = 0.3\n\n'
                       '[[walls]]\ntype = "plane"\nmaterial = "steel"')
    with pytest.raises(SceneError, match=r"no entry for pair \['rice', 'steel'\]"):
        load_scene(write(tmp_path, text))


def test_overrides_by_index_and_name_and_fidelity(tmp_path):
    p = write(tmp_path, MIN)
    sc = load_scene(p, overrides={"materials.rice.poisson": "0.3", "walls.0.point": "[0, 0, -1e-3]",
                                  "simulation.dt": "2e-6"}, fidelity="quick")
    d = sc.data
    assert d["materials"][0]["nu"] == 0.3
    assert d["walls"][0]["point"] == [0.0, 0.0, -1e-3]
    assert d["simulation"]["dt"] == 2e-6
    assert d["simulation"]["duration"] == 1e-3
    with pytest.raises(SceneError, match="no list item named 'steel'"):
        load_scene(p, overrides={"materials.steel.poisson": "0.3"})
    with pytest.raises(SceneError, match="--fidelity 'slow'"):
        load_scene(p, fidelity="slow")


def test_unknown_file_and_bad_toml(tmp_path):
    with pytest.raises(SceneError, match="no such scene"):
        load_scene("no-such-scene-anywhere")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(write(tmp_path, "[simulation\n"))


def test_builtin_mill_scene_is_found():
    from ricedem.scene import builtin_scenes
    assert "vertical-mill" in builtin_scenes()


def test_particle_csv(tmp_path):
    (tmp_path / "start.csv").write_text("id,material,radius,x,y,z,vx,vy,vz\n0,rice,0.001,0,0,0.01,0,0,0\n"
                                        "1,rice,0.001,0.005,0,0.01,0,0,0\n")
    text = MIN.split("[[particles]]")[0] + '[particles]\nfile = "start.csv"\n'
    sc = load_scene(write(tmp_path, text))
    assert len(sc.data["particles"]) == 2
    (tmp_path / "start.csv").write_text("id,material,radius,x,y,z,vx,vy,vz\n0,rice,-1,0,0,0.01,0,0,0\n")
    with pytest.raises(SceneError, match="line 2: radius"):
        load_scene(write(tmp_path, text))


def test_fidelity_default_preset(tmp_path):
    from pathlib import Path

    import ricedem.scene
    base = load_scene("vertical-mill")
    assert base.data["fidelity"] == "warm-fast"      # [fidelity] default = "warm-fast"
    assert load_scene("vertical-mill", fidelity="paper").data["fidelity"] == "paper"
    src = Path(ricedem.scene.__file__).parent / "builtin" / "vertical-mill.toml"
    bad = tmp_path / "bad.toml"
    bad.write_text(src.read_text().replace('default = "warm-fast"', 'default = "nope"'))
    with pytest.raises(SceneError, match="fidelity.default: must name one of the presets"):
        load_scene(bad)
    # a copy of the built-in scene in the user's folder still finds the shipped state file
    copy = tmp_path / "my-mill.toml"
    copy.write_text(src.read_text())
    sc = load_scene(copy)
    assert sc.data["fidelity"] == "warm-fast"
    assert Path(sc.data["simulation"]["initial_state"]) == (src.parent / "vertical-mill-steady-1400.npz").resolve()


def test_preset_purpose_and_accuracy_reach_the_resolved_scene(tmp_path):
    d = load_scene("vertical-mill", fidelity="smoke").data
    assert d["fidelity_purpose"] == "wiring-check" and "not for numbers" in d["fidelity_accuracy"]
    assert load_scene("vertical-mill").data["fidelity_purpose"] == "numbers"
    assert load_scene(write(tmp_path, MIN)).data["fidelity_purpose"] is None       # no preset asked for
    bad = write(tmp_path, MIN.replace('[fidelity.quick]\n', '[fidelity.quick]\npurpose = "guess"\n'))
    with pytest.raises(SceneError, match=r"fidelity.quick.purpose: must be one of reference, numbers, trends, "
                                         r"wiring-check, got 'guess'"):
        load_scene(bad, fidelity="quick")
    ok = write(tmp_path, MIN.replace('[fidelity.quick]\n', '[fidelity.quick]\npurpose = "trends"\n'
                                                           'accuracy = "10 % low"\n'), "ok.toml")
    d = load_scene(ok, fidelity="quick").data
    assert (d["fidelity_purpose"], d["fidelity_accuracy"], d["simulation"]["duration"]) == ("trends", "10 % low", 1e-3)
