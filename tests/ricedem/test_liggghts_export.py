"""`ricedem export liggghts`: the deck text for small scenes (no LIGGGHTS needed)."""
import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from ricedem.cli import main
from ricedem.geometry import TriMesh
from ricedem.liggghts import ExportError, export_scene
from ricedem.liggghts import crosscheck
from ricedem.liggghts.export import cylinder_mesh, liggghts_seed, plane_mesh
from ricedem.mill.geometry import build_part
from ricedem.scene import load_scene


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The cross-check scene with 20 grains, exported once."""
    work = tmp_path_factory.mktemp("xc")
    scene = crosscheck.write_scene(work, n=20, steps=300)
    out = work / "lig"
    meta = export_scene(load_scene(scene), out)
    return scene, out, meta, (out / "in.ricemill").read_text()


def _fix_values(deck, name):
    m = re.search(rf"^fix \S+ all property/global {name} (.*)$", deck, re.M)
    assert m, f"no property/global {name}"
    return [float(x) for x in m.group(1).split()]


def test_pair_style_timestep_and_materials(small):
    _, _, meta, deck = small
    assert "pair_style gran model hertz tangential history rolling_friction cdt" in deck
    assert re.search(r"^timestep 1\.5e-05$", deck, re.M)
    # E = 2 G (1 + nu): rice 2.5 MPa, steel 1.82 GPa; grains type 1, walls type 2
    assert _fix_values(deck, "youngsModulus peratomtype") == pytest.approx([2.5e6, 1.82e9])
    assert _fix_values(deck, "poissonsRatio peratomtype") == pytest.approx([0.25, 0.3])
    e = _fix_values(deck, "coefficientRestitution peratomtypepair")
    assert e[0] == 2 and e[1:4] == pytest.approx([0.68, 0.68, 0.68])
    mu = _fix_values(deck, "coefficientFriction peratomtypepair")
    assert mu[1:4] == pytest.approx([0.15, 0.1, 0.1])
    # EDEM type A -> cdt: pp doubled (R* = R/2 between equal spheres), pw unchanged
    mur = _fix_values(deck, "coefficientRollingFriction peratomtypepair")
    assert mur[1:4] == pytest.approx([0.02, 0.01, 0.01])
    assert "soft_particles  yes" in deck and "hard_particles  yes" in deck
    assert "fix gravi all gravity 9.81 vector 0.0 0.0 -1.0" in deck


def test_meshes_motion_and_walls(small):
    _, out, meta, deck = small
    for name in ("shaft", "ribs", "screen"):
        assert f"fix mesh_{name} all mesh/surface file meshes/{name}.stl type 2" in deck
        m = TriMesh.from_stl(out / "meshes" / f"{name}.stl")
        ref = build_part(name, rib_length=0.024, shaft_height=0.076).welded()
        assert m.n_faces == ref.n_faces
        assert np.allclose(np.sort(m.vertices, axis=0), np.sort(ref.vertices, axis=0), atol=1e-12)
    assert re.search(r"^fix meshwalls all wall/gran model hertz tangential history rolling_friction cdt "
                     r"mesh n_meshes 3 meshes mesh_shaft mesh_ribs mesh_screen$", deck, re.M)
    period = 60.0 / 1400.0
    for name in ("shaft", "ribs"):
        m = re.search(rf"^fix move_{name} all move/mesh mesh mesh_{name} rotate origin 0.0 0.0 0.0 "
                      rf"axis 0.0 0.0 1.0 period (\S+)", deck, re.M)
        assert m and float(m.group(1)) == pytest.approx(period, rel=1e-12)
    assert "move_screen" not in deck
    # floor and lid: static axis-aligned planes of no statistic -> primitives
    assert re.search(r"^fix wall_floor all wall/gran .* primitive type 2 zplane 0\.05", deck, re.M)
    assert re.search(r"^fix wall_lid all wall/gran .* primitive type 2 zplane 0\.074", deck, re.M)
    # every mesh lies inside the box (LIGGGHTS stops otherwise)
    lo, hi = np.array(meta["box"]["min"]), np.array(meta["box"]["max"])
    for name in ("shaft", "ribs", "screen"):
        v = TriMesh.from_stl(out / "meshes" / f"{name}.stl").vertices
        assert np.all(v >= lo) and np.all(v <= hi)
    assert meta["mesh_order"] == [0, 1, 2]
    assert [w["contact_type"] for w in meta["walls"]] == ["pr", "pr", "ps", "other", "other"]
    assert deck.rstrip().endswith("run 300")


def test_particles_dumps_and_meta(small):
    scene, out, meta, deck = small
    data = (out / "particles.data").read_text()
    assert "20 atoms" in data and "2 atom types" in data
    rows = data.split("Atoms")[1].split("Velocities")[0].split("\n")
    rows = [r.split() for r in rows if r.strip()]
    start = np.loadtxt(scene.parent / "start.csv", delimiter=",", skiprows=1, usecols=(3, 4, 5))
    xyz = np.array([[float(x) for x in r[4:7]] for r in rows])
    assert np.allclose(xyz, start, rtol=0, atol=1e-15)
    assert all(float(r[2]) == pytest.approx(2.2e-3) and float(r[3]) == 1550.0 for r in rows)
    assert "compute cpp all pair/gran/local pos vel id force delta" in deck
    assert "compute cpw all wall/gran/local pos vel id force delta" in deck
    assert re.search(r"^dump dpp all local \$\{dump_every\} dump\.pair c_cpp\[1\] .* c_cpp\[19\]$", deck, re.M)
    assert re.search(r"^dump datoms all custom \$\{dump_every\} dump\.atoms id type radius mass x y z "
                     r"vx vy vz omegax omegay omegaz$", deck, re.M)
    assert re.search(r"^variable dump_every index 20 ", deck, re.M)
    st = meta["statistics"]
    assert st["regions"]["z0"] == pytest.approx(0.05) and st["regions"]["dz"] == pytest.approx(0.0025)
    assert st["regions"]["sides"] == 8 and st["rpm"] == 1400.0
    assert len(st["region_volume_m3"]) == 8 and all(v > 0 for v in st["region_volume_m3"])
    assert meta["n_particles"] == 20 and meta["dt"] == 1.5e-5
    assert json.loads((out / "ricemill_export.json").read_text())["format_version"] == 1
    assert "mpirun -np N liggghts -in in.ricemill" in (out / "README.md").read_text()


def test_rpm_and_rolling_variants(tmp_path):
    scene = crosscheck.write_scene(tmp_path, n=5, steps=100, rolling="rolling_friction_cdt")
    export_scene(load_scene(scene), tmp_path / "a", rpm=700)
    deck = (tmp_path / "a" / "in.ricemill").read_text()
    m = re.search(r"move_shaft .* period (\S+)", deck)
    assert float(m.group(1)) == pytest.approx(60 / 700)
    # ricedem's own cdt term: exported unchanged
    assert _fix_values(deck, "coefficientRollingFriction peratomtypepair")[1:4] == pytest.approx([0.01] * 3)
    export_scene(load_scene(scene), tmp_path / "b", rolling="epsd2", rpm=-700)
    deck = (tmp_path / "b" / "in.ricemill").read_text()
    assert "rolling_friction epsd2" in deck
    assert re.search(r"move_shaft .* axis -0\.0 -0\.0 -1\.0 period (\S+)", deck)


def test_clumps_exported_as_equal_volume_spheres(tmp_path):
    sc = load_scene("vertical-mill", overrides={"simulation.duration": "0.01"}, fidelity="paper")
    meta = export_scene(sc, tmp_path)
    deck = (tmp_path / "in.ricemill").read_text()
    from ricedem.particles import ellipsoid_template
    t = ellipsoid_template("rice", 6.6e-3, 2.2e-3, 5)
    r = (3 * t.volume / (4 * math.pi)) ** (1 / 3)
    m = re.search(r"particletemplate/sphere \d+ atom_type 1 density constant 1550.0 radius constant (\S+)", deck)
    assert float(m.group(1)) == pytest.approx(r, rel=1e-12)
    assert meta["clumps_as_spheres"]["rice"]["n_spheres"] == 5
    assert any("equal volume" in n for n in meta["notes"])
    assert "insert/rate/region" in deck and "nparticles 6000 particlerate 20000.0" in deck
    for s in re.findall(r"seed (\d+)", deck) + re.findall(r"particle(?:template/sphere|distribution/discrete) (\d+)", deck):
        assert int(s) > 10000 and all(int(s) % p for p in range(2, int(math.isqrt(int(s))) + 1))
    # the shaft starts at 0.6 s, after the exported 0.01 s: no motion run, one run of all steps
    assert re.findall(r"^run (\d+)$", deck, re.M) == ["667"]


def test_plane_and_cylinder_meshes():
    m = plane_mesh([0, 0, 0.01], [0, 1, 1], [-1, -1, -1], [1, 1, 1])
    assert np.allclose(m.normals, np.array([0, 1, 1]) / np.sqrt(2))
    assert np.allclose((m.vertices - [0, 0, 0.01]) @ [0, 1, 1], 0, atol=1e-12)
    assert np.all(np.abs(m.vertices) < 1)
    assert m.areas.sum() == pytest.approx(2 * 1.99 * np.sqrt(2), rel=1e-5)   # x: 2, (y, z): 1.99 sqrt 2
    c = cylinder_mesh([0, 0, 0], [0, 0, 1], 0.02, 0.0, 0.1, segments=64, inside=True, max_height=0.03)
    r = np.hypot(c.vertices[:, 0], c.vertices[:, 1])
    assert np.allclose(r, 0.02) and c.n_faces == 64 * 2 * 4
    # inside: normals point to the axis
    centres = c.vertices[c.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", c.normals[:, :2], centres[:, :2]) < 0)
    assert liggghts_seed(0) == 10007 and liggghts_seed(4) == 10037


def test_statistics_walls_become_meshes(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text("""
[simulation]
dt = 1e-5
duration = 1e-3
effects = ["hertz_mindlin", "coulomb_friction", "gravity"]
[[materials]]
name = "rice"
density = 1550.0
shear_modulus = 1.0e6
poisson = 0.25
[[interactions]]
pair = ["rice", "rice"]
restitution = 0.68
static_friction = 0.15
[[particles]]
material = "rice"
radius = 1.1e-3
position = [0.0, 0.0, 0.01]
[[walls]]
type = "plane"
material = "rice"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[[walls]]
type = "plane"
name = "tilted"
material = "rice"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.3, 1.0]
[[walls]]
type = "cylinder"
name = "screen"
material = "rice"
radius = 0.02
[[walls]]
type = "cylinder"
name = "drum"
material = "rice"
radius = 0.03
""")
    meta = export_scene(load_scene(toml), tmp_path / "o")
    deck = (tmp_path / "o" / "in.ricemill").read_text()
    kinds = {w["name"]: w["liggghts"] for w in meta["walls"]}
    assert kinds == {"plane0": "primitive", "tilted": "mesh", "screen": "mesh", "drum": "primitive"}
    assert "primitive type 2 zplane 0.0" in deck and "primitive type 2 zcylinder 0.03 0.0 0.0" in deck
    # the rice wall has its own atom type (2): rice-rice walls keep their own coefficients
    assert "rolling_friction" not in deck and "coefficientRollingFriction" not in deck
    assert "1 = rice (grains), 2 = rice (walls)" in deck
    assert (tmp_path / "o" / "meshes" / "tilted.stl").exists()
    assert meta["statistics"] is None
    data = (tmp_path / "o" / "particles.data").read_text()
    assert "1 atoms" in data


def test_errors_name_the_key(tmp_path):
    scene = crosscheck.write_scene(tmp_path, n=3, steps=10)
    sc = load_scene(scene, overrides={"simulation.effects": '["hertz", "gravity"]'})
    with pytest.raises(ExportError, match=r"simulation\.effects: .*hertz_mindlin"):
        export_scene(sc, tmp_path / "x")
    with pytest.raises(ExportError, match="--rolling"):
        export_scene(load_scene(scene), tmp_path / "x", rolling="sds")
    sc = load_scene(scene, overrides={"simulation.effects": '["hertz_mindlin", "shared_damping"]'})
    with pytest.raises(ExportError, match=r"simulation\.effects: \"shared_damping\" has no LIGGGHTS counterpart"):
        export_scene(sc, tmp_path / "x")
    assert not (tmp_path / "x" / "in.ricemill").exists()


def test_cli_export(tmp_path):
    scene = crosscheck.write_scene(tmp_path, n=4, steps=50)
    r = CliRunner().invoke(main, ["export", "liggghts", str(scene), "--out", str(tmp_path / "o"),
                                  "--set", "simulation.dt=1e-5", "--rpm", "1050"])
    assert r.exit_code == 0, r.output
    deck = (tmp_path / "o" / "in.ricemill").read_text()
    assert "timestep 1e-05" in deck and f"period {60 / 1050!r}" in deck
    assert "run 75" in deck                       # duration 50 x 1.5e-5 s at dt 1e-5
    r = CliRunner().invoke(main, ["export", "liggghts", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "p")])
    assert r.exit_code == 2
    assert "nope.toml" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["export", "liggghts", str(scene), "--out", str(tmp_path / "q"),
                                  "--set", "walls.shaft.motion.rpm"])
    assert r.exit_code == 2 and "KEY.PATH=VALUE" in r.output


def test_no_attraction_is_limitforce_after_the_wall_args(tmp_path):
    scene = crosscheck.write_scene(tmp_path, n=3, steps=10)
    meta = export_scene(load_scene(scene, overrides={"simulation.normal_attraction": "false"}), tmp_path / "o")
    deck = (tmp_path / "o" / "in.ricemill").read_text()
    assert "pair_style gran model hertz tangential history rolling_friction cdt limitForce on" in deck
    # LIGGGHTS wants model keywords after the wall style's own arguments
    assert re.search(r"^fix meshwalls .* meshes mesh_shaft mesh_ribs mesh_screen limitForce on$", deck, re.M)
    assert re.search(r"^fix wall_floor .* zplane 0\.05 limitForce on ", deck, re.M)
    assert any("limitForce on" in n for n in meta["notes"])


def test_factory_insertion_keyword_order(tmp_path):
    """LIGGGHTS 3.8 parses fix insert's keywords in order: the general ones (start before
    ntry_mc) before the style's own (particles_in_region, region); checked against the binary."""
    toml = tmp_path / "f.toml"
    toml.write_text("""
[simulation]
dt = 1e-5
duration = 2e-3
effects = ["hertz_mindlin", "coulomb_friction", "gravity"]
[[materials]]
name = "rice"
density = 1550.0
shear_modulus = 1.0e6
poisson = 0.25
[[interactions]]
pair = ["rice", "rice"]
restitution = 0.68
static_friction = 0.15
[[templates]]
name = "g"
type = "sphere"
radius = 1.1e-3
[[factories]]
template = "g"
material = "rice"
count = 50
start = 1e-3
region = { type = "box", min = [-0.01, -0.01, 0.002], max = [0.01, 0.01, 0.02] }
[[walls]]
type = "plane"
material = "rice"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
""")
    export_scene(load_scene(toml), tmp_path / "o")
    deck = (tmp_path / "o" / "in.ricemill").read_text()
    assert re.search(r"^region fac0 block -0\.01 0\.01 -0\.01 0\.01 0\.002 0\.02 units box$", deck, re.M)
    assert re.search(r"^fix ins0 all insert/pack seed \d+ distributiontemplate pdd0 vel constant 0\.0 0\.0 0\.0 "
                     r"insert_every once overlapcheck yes all_in yes start 100 ntry_mc 100000 "
                     r"particles_in_region 50 region fac0$", deck, re.M)
    assert "particletemplate/sphere" in deck and "radius constant 0.0011" in deck
    assert "0 atoms" in (tmp_path / "o" / "particles.data").read_text()


def test_register_never_breaks_the_cli():
    import click

    from ricedem.liggghts.cli import register

    @click.group()
    def g():
        pass

    @g.command("export")
    def _export():
        pass

    with pytest.warns(UserWarning, match="export is a command"):
        register(g)
    assert isinstance(g.commands["analyze"], click.Group) and "liggghts" in g.commands["analyze"].commands
