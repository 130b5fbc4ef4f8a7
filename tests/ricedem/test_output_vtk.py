"""ParaView frames (ricedem/output/vtk.py): binary zlib-compressed VTU files written by meshio and
.pvd series in simulated time, read back by a plain XML parse (with the VTK block-compression
header decoded by hand), by meshio and (marked peer) by ParaView's own reader in pvpython."""
import base64
import json
import shutil
import subprocess
import textwrap
import xml.etree.ElementTree as ET
import zlib

import meshio
import numpy as np
import pytest
from click.testing import CliRunner

from ricedem import Simulation, TriMesh
from ricedem.cli import main
from ricedem.output import VtkWriter, read_pvd
from ricedem.scene import load_scene
from ricedem.testing import RICE, STEEL, make_scene, sphere
from tests.ricedem.test_scene_load import MIN

PARTICLE_ARRAYS = ["radius", "body", "material", "template", "velocity", "speed", "omega"]
WEAR_ARRAYS = ["wear_work_J", "wear_work_pp_J", "wear_work_pw_J", "grain_wear_work_J"]
MESH_ARRAYS = ["wall", "wear_work_J", "wear_work_J_per_m2"]
BRAN = dict(RICE, name="bran")
DT, EVERY, DURATION = 1e-5, 0.002, 0.004


def _floor_mesh(tmp_path):
    v = [[-0.02, -0.02, 0.0], [0.02, -0.02, 0.0], [0.02, 0.02, 0.0], [-0.02, 0.02, 0.0]]
    p = tmp_path / "floor.stl"
    TriMesh(v, [[0, 1, 2], [0, 2, 3]], "floor").to_stl(p, binary=True)
    return {"type": "mesh", "name": "floor", "part": "floor", "material": "steel", "file": str(p)}


def _scene(tmp_path, wear=True):
    """Six 3-sphere grains dropped on a mesh floor, a sphere of another material sliding on it and
    two spheres in a glancing collision (pair wear)."""
    tm = [{"name": "grain", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 3}]
    fac = [{"template": "grain", "material": "rice", "count": 6, "velocity": [0.0, 0.0, -1.0],
            "region": {"type": "cylinder", "center": [0.0, 0.0], "radius": 0.008, "z": [0.0035, 0.012]}}]
    z = 1.1e-3 - 2e-6
    spheres = [sphere([0.014, 0.0, z], vel=(0.3, 0.0, 0.0), material="bran"),
               sphere([-0.014, 0.0, z], vel=(0.5, 0.0, 0.0)), sphere([-0.014 + 2.15e-3, 0.8e-3, z])]
    eff = ["hertz_mindlin", "coulomb_friction", "gravity"] + (["wear"] if wear else [])
    return make_scene(spheres, [_floor_mesh(tmp_path)], effects=eff, templates=tm, factories=fac, dt=DT,
                      mats=[RICE, BRAN, STEEL])


def _run(tmp_path, wear=True):
    sim = Simulation(_scene(tmp_path, wear))
    w = VtkWriter(tmp_path / "run")
    w.meshes(sim)
    w.frame(sim)
    sim.run(DURATION, on_frame=w.frame, frame_every=EVERY)
    w.close()
    return sim, tmp_path / "run" / "vtk"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("vtk"))


def _decode_zlib_binary(text, dtype):
    """A VTK XML `format="binary"` array under vtkZLibDataCompressor (UInt32 header):
    base64(header: nblocks, block size, last block size, compressed sizes...) + base64(blocks)."""
    text = "".join(text.split())
    nb = int(np.frombuffer(base64.b64decode(text[:8])[:4], "<u4")[0])
    hlen = 4 * ((4 * (3 + nb) + 2) // 3)
    head = np.frombuffer(base64.b64decode(text[:hlen])[:4 * (3 + nb)], "<u4")
    blob = base64.b64decode(text[hlen:])
    out, pos = [], 0
    for size in head[3:]:
        out.append(zlib.decompress(blob[pos:pos + int(size)]))
        pos += int(size)
    raw = b"".join(out)
    assert len(raw) == (nb - 1) * head[1] + head[2] if nb else len(raw) == 0
    return np.frombuffer(raw, dtype)


def _sphere_values(sim):
    s = np.nonzero(sim.active[sim.sbody])[0]
    b = sim.sbody[s]
    return s, b


# ------------------------------------------------------------------ plain XML
def test_vtu_files_are_binary_zlib_unstructured_grids(run):
    sim, vtk = run
    s, b = _sphere_values(sim)
    root = ET.parse(vtk / "particles_00002.vtu").getroot()
    assert root.tag == "VTKFile" and root.get("type") == "UnstructuredGrid"
    assert root.get("compressor") == "vtkZLibDataCompressor" and root.get("byte_order") == "LittleEndian"
    piece = root.find("UnstructuredGrid/Piece")
    assert int(piece.get("NumberOfPoints")) == len(s) == sim.n_spheres_active == 6 * 3 + 3
    assert int(piece.get("NumberOfCells")) == len(s)
    names = [a.get("Name") for a in piece.find("PointData").iter("DataArray")]
    assert names == PARTICLE_ARRAYS + WEAR_ARRAYS
    for a in root.iter("DataArray"):
        assert a.get("format") == "binary"
    arrays = {a.get("Name"): a for a in root.iter("DataArray")}
    assert arrays["velocity"].get("NumberOfComponents") == "3"
    assert arrays["Points"].get("type") == "Float64"
    # the compressed blocks decoded by hand, without meshio or VTK
    r = _decode_zlib_binary(arrays["radius"].text, "<f8")
    assert np.array_equal(r, sim.srad[s])
    pts = _decode_zlib_binary(arrays["Points"].text, "<f8").reshape(-1, 3)
    assert np.array_equal(pts, sim.spos[s])
    types = _decode_zlib_binary(arrays["types"].text, "<i8")
    assert np.all(types == 1)                                    # VTK_VERTEX

    mroot = ET.parse(vtk / "meshes_00002.vtu").getroot()
    assert mroot.get("compressor") == "vtkZLibDataCompressor"
    mpiece = mroot.find("UnstructuredGrid/Piece")
    assert int(mpiece.get("NumberOfCells")) == sim.T == 2 and int(mpiece.get("NumberOfPoints")) == 6
    assert [a.get("Name") for a in mpiece.find("CellData").iter("DataArray")] == MESH_ARRAYS
    assert np.all(_decode_zlib_binary(mroot.find(".//DataArray[@Name='types']").text, "<i8") == 5)


def test_pvd_series_are_in_simulated_time(run):
    sim, vtk = run
    for name, prefix in (("particles.pvd", "particles"), ("meshes.pvd", "meshes")):
        root = ET.parse(vtk / name).getroot()
        assert root.tag == "VTKFile" and root.get("type") == "Collection"
        ds = root.findall("Collection/DataSet")
        assert [d.get("file") for d in ds] == [f"{prefix}_{k:05d}.vtu" for k in range(3)]
        t = [float(d.get("timestep")) for d in ds]
        assert t == pytest.approx([0.0, EVERY, DURATION], abs=1e-12)
        assert t[-1] == pytest.approx(sim.t, abs=1e-12)
        assert all((vtk / d.get("file")).exists() for d in ds)
    assert read_pvd(vtk / "particles.pvd")[1] == (pytest.approx(EVERY), "particles_00001.vtu")
    assert (vtk / "meshes.vtu").exists()
    assert not list(vtk.glob("*.part"))


# ------------------------------------------------------------------ values, read back by meshio
def test_meshio_reads_back_the_simulation_arrays(run):
    sim, vtk = run
    s, b = _sphere_values(sim)
    m = meshio.read(vtk / "particles_00002.vtu")
    assert np.array_equal(m.points, sim.spos[s])
    assert m.cells[0].type == "vertex" and len(m.cells[0].data) == len(s)
    pd = m.point_data
    assert np.array_equal(pd["radius"], sim.srad[s])
    assert np.array_equal(pd["body"], sim.body_id[b])
    assert np.array_equal(pd["material"], sim.smat[s]) and set(pd["material"]) == {0, 1}
    assert np.array_equal(pd["template"], sim.btemplate[b])
    assert np.array_equal(pd["velocity"], sim.bvel[b]) and np.array_equal(pd["omega"], sim.bomega[b])
    assert np.allclose(pd["speed"], np.linalg.norm(sim.bvel[b], axis=1), rtol=1e-15, atol=0)
    pp, pw = sim.spheres.wear_work_pp, sim.spheres.wear_work_pw.sum(axis=1)
    assert np.array_equal(pd["wear_work_pp_J"], pp[s]) and np.array_equal(pd["wear_work_pw_J"], pw[s])
    assert np.allclose(pd["wear_work_J"], pp[s] + pw[s], rtol=1e-15, atol=0)
    assert pd["wear_work_pw_J"].max() > 0 and pd["wear_work_pp_J"].max() > 0
    grain = sim.state.wear_work_pp + sim.state.wear_work_pw.sum(axis=1)      # the engine's per-body sums
    assert np.allclose(pd["grain_wear_work_J"], grain[b], rtol=1e-12, atol=0)

    mm = meshio.read(vtk / "meshes_00002.vtu")
    assert np.array_equal(mm.points, sim.tri_v.reshape(-1, 3))
    assert np.array_equal(mm.cells_dict["triangle"], np.arange(6).reshape(2, 3))
    assert np.array_equal(mm.cell_data["wall"][0], sim.tri_wall)
    assert np.array_equal(mm.cell_data["wear_work_J"][0], sim.tri_wear)
    area = TriMesh(mm.points, mm.cells_dict["triangle"]).areas
    assert np.allclose(mm.cell_data["wear_work_J_per_m2"][0], sim.tri_wear / area)
    first = meshio.read(vtk / "particles_00000.vtu")
    assert np.allclose(first.point_data["speed"][first.point_data["material"] == 1], 0.3)


def test_no_wear_effect_no_wear_arrays(tmp_path):
    sim, vtk = _run(tmp_path, wear=False)
    m = meshio.read(vtk / "particles_00001.vtu")
    assert sorted(m.point_data) == sorted(PARTICLE_ARRAYS)


# ------------------------------------------------------------------ the command line
def _toml(tmp_path, vtk_every=None):
    text = MIN + (f"\n[output]\nvtk_every = {vtk_every}\n" if vtk_every is not None else "")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


def test_scene_interval_is_the_default_and_zero_turns_frames_off(tmp_path):
    sc = _toml(tmp_path, 0.001)
    args = ["--duration", "0.0025", "--no-progress"]
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(tmp_path / "a")] + args)
    assert r.exit_code == 0, r.output
    series = read_pvd(tmp_path / "a" / "vtk" / "particles.pvd")
    assert [f for _, f in series] == [f"particles_{k:05d}.vtu" for k in range(4)]
    assert [t for t, _ in series] == pytest.approx([0.0, 0.001, 0.002, 0.0025], abs=1e-12)   # and the end
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(tmp_path / "b"), "--vtk-every", "0"] + args)
    assert r.exit_code == 0, r.output
    assert not (tmp_path / "b" / "vtk").exists()
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(tmp_path / "c"), "--vtk-every", "-1"] + args)
    assert r.exit_code == 2 and "--vtk-every" in r.output


def test_resume_continues_the_series(tmp_path):
    sc = _toml(tmp_path)
    out = str(tmp_path / "r")
    args = ["--out", out, "--no-progress", "--vtk-every", "0.002", "--checkpoint-every", "0.002"]
    r = CliRunner().invoke(main, ["simulate", sc, "--duration", "0.004"] + args)
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["simulate", sc, "--duration", "0.008", "--resume"] + args)
    assert r.exit_code == 0, r.output
    series = read_pvd(tmp_path / "r" / "vtk" / "particles.pvd")
    assert [t for t, _ in series] == pytest.approx([0.0, 0.002, 0.004, 0.006, 0.008], abs=1e-12)
    assert [f for _, f in series] == [f"particles_{k:05d}.vtu" for k in range(5)]
    # a fresh run into the same folder starts a new series
    r = CliRunner().invoke(main, ["simulate", sc, "--duration", "0.002"] + args)
    assert r.exit_code == 0, r.output
    assert len(read_pvd(tmp_path / "r" / "vtk" / "particles.pvd")) == 2
    assert sorted(p.name for p in (tmp_path / "r" / "vtk").glob("particles_*.vtu")) == \
        ["particles_00000.vtu", "particles_00001.vtu"]


def test_builtin_mill_writes_frames_by_default():
    for fid in (None, "warm-fast", "paper", "smoke"):
        assert load_scene("vertical-mill", fidelity=fid).data["output"]["vtk_every"] == 0.05


# ------------------------------------------------------------------ ParaView (peer)
PV_SCRIPT = textwrap.dedent("""
    import json, sys
    from paraview import servermanager
    from paraview.simple import PVDReader, XMLUnstructuredGridReader

    def grid(src, t=None):
        src.UpdatePipeline(t) if t is not None else src.UpdatePipeline()
        d = servermanager.Fetch(src)
        return d.GetBlock(0) if d.IsA("vtkMultiBlockDataSet") else d

    def names(attrs):
        return [attrs.GetArrayName(i) for i in range(attrs.GetNumberOfArrays())]

    out = {}
    for kind in ("particles", "meshes"):
        r = PVDReader(FileName=sys.argv[1] + "/" + kind + ".pvd")
        steps = list(r.TimestepValues)
        g = grid(r, steps[-1])
        out[kind] = {"times": steps, "points": g.GetNumberOfPoints(), "cells": g.GetNumberOfCells(),
                     "point_arrays": names(g.GetPointData()), "cell_arrays": names(g.GetCellData())}
        if kind == "particles":
            out[kind]["speed_range"] = list(g.GetPointData().GetArray("speed").GetRange())
            out[kind]["body_range"] = list(g.GetPointData().GetArray("body").GetRange())
    g = grid(XMLUnstructuredGridReader(FileName=[sys.argv[1] + "/particles_00000.vtu"]))
    out["first"] = {"points": g.GetNumberOfPoints(), "point_arrays": names(g.GetPointData())}
    print("PVJSON" + json.dumps(out))
""")


@pytest.mark.peer
def test_paraview_opens_the_frames(run, tmp_path):
    pv = shutil.which("pvpython")
    if pv is None:
        pytest.skip("pvpython (Debian: apt-get install paraview python3-paraview) is not on PATH")
    sim, vtk = run
    s, b = _sphere_values(sim)
    script = tmp_path / "read.py"
    script.write_text(PV_SCRIPT)
    res = subprocess.run([pv, str(script), str(vtk)], capture_output=True, text=True, timeout=300)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PVJSON")]
    assert res.returncode == 0 and line, res.stdout + res.stderr
    got = json.loads(line[0][len("PVJSON"):])
    p = got["particles"]
    assert p["times"] == pytest.approx([0.0, EVERY, DURATION], abs=1e-12)
    assert p["points"] == len(s) and p["cells"] == len(s)
    assert p["point_arrays"] == PARTICLE_ARRAYS + WEAR_ARRAYS
    speed = np.linalg.norm(sim.bvel[b], axis=1)
    assert p["speed_range"] == pytest.approx([speed.min(), speed.max()], rel=1e-12)
    assert p["body_range"] == [sim.body_id[b].min(), sim.body_id[b].max()]
    m = got["meshes"]
    assert m["times"] == pytest.approx(p["times"]) and m["cells"] == sim.T and m["points"] == 3 * sim.T
    assert m["cell_arrays"] == MESH_ARRAYS
    assert got["first"]["points"] == len(s) and got["first"]["point_arrays"] == p["point_arrays"]
