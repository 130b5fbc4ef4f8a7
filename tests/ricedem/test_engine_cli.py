"""`ricedem simulate`: outputs per docs/contracts.md, exit codes, checkpoints and --resume."""
import csv
import json

from click.testing import CliRunner

from ricedem.cli import main
from tests.ricedem.test_scene_load import MIN


def _scene(tmp_path, text=MIN):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


def test_simulate_writes_contract_outputs(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path), "--out", str(out), "--duration", "0.01",
                                    "--vtk-every", "0.005", "--no-progress", "--set", "simulation.dt=2e-6"])
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    for k in ("scene", "rpm", "dt", "steps", "simulated_s", "wall_s", "particle_steps_per_s",
              "n_particles", "n_spheres", "format_version", "ricemill_version"):
        assert k in s
    assert s["steps"] == 5000 and s["dt"] == 2e-6 and s["n_particles"] == 1
    rows = list(csv.DictReader(open(out / "particles_final.csv")))
    assert list(rows[0]) == ["id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"]
    assert (out / "vtk" / "particles.pvd").exists() and (out / "vtk" / "particles_00002.vtu").exists()
    assert json.loads((out / "scene_resolved.json").read_text())["simulation"]["dt"] == 2e-6


def test_bad_scene_is_one_line_exit_2(tmp_path):
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path, MIN.replace("radius = 1.1e-3", "radius = -1")),
                                    "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "particles[0].radius" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path), "--out", str(tmp_path / "o"),
                                    "--set", "simulation.dt=1e-3"])
    assert res.exit_code == 2 and "Rayleigh" in res.output
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path), "--rpm", "100", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no rotating wall" in res.output


def test_resume_continues_from_checkpoint(tmp_path):
    sc = _scene(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    args = ["--no-progress", "--set", "simulation.dt=2e-6", "--checkpoint-every", "0.002"]
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(a), "--duration", "0.008"] + args)
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(b), "--duration", "0.004"] + args)
    assert r.exit_code == 0
    r = CliRunner().invoke(main, ["simulate", sc, "--out", str(b), "--duration", "0.008", "--resume"] + args)
    assert r.exit_code == 0, r.output
    s = json.loads((b / "summary.json").read_text())
    assert s["steps"] == 4000 and 0 < s["steps_run"] < 4000          # resumed from a checkpoint
    assert f"4000 steps ({s['steps_run']} of them in this run)" in r.output
    assert (a / "particles_final.csv").read_text() == (b / "particles_final.csv").read_text()


def test_instability_exit_4_writes_last_good_state(tmp_path):
    text = MIN.replace("velocity = [0.0, 0.0, -0.2]", "velocity = [0.0, 0.0, -2.0]")
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path, text), "--out", str(tmp_path / "o"),
                                    "--duration", "0.02", "--no-progress", "--force-dt",
                                    "--set", "simulation.dt=4e-4"])
    assert res.exit_code == 4, res.output
    assert "unstable at step" in res.output
    assert (tmp_path / "o" / "last_good_particles.csv").exists()
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["status"] == "unstable"


def test_default_mill_run_names_its_preset(tmp_path):
    """`ricedem simulate` with no scene runs the built-in mill at the scene's default preset and
    says which; a run too short for the mill's statistics ends with exit 2 and one line."""
    res = CliRunner().invoke(main, ["simulate", "--out", str(tmp_path / "o"), "--duration", "1.5e-4",
                                    "--no-progress", "--threads", "1"])
    assert "ricedem: vertical-mill: fidelity preset 'warm-fast' (the scene's default" in res.output
    assert res.exit_code == 2 and "raise simulation.duration" in res.output
    assert "Traceback" not in res.output
    assert (tmp_path / "o" / "particles_final.csv").exists()


def _one_line_exit_2(res, *needles):
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip() and not ln.startswith("ricedem: vertical-mill:")]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_wrong_mill_observer_values_fail_before_the_state_loads(tmp_path):
    """A wrong observer value is refused as the scene loads, one line naming the file and the key,
    exit 2, and no run folder content (the 6000-grain state was never loaded)."""
    out = tmp_path / "o"
    cases = [
        (["observers.0.params.n_regions=9"], ("vertical-mill.toml: observers[0].params.n_regions: 9 regions of "
                                              "0.01 m from z = 0.05 m reach z = 0.14 m, past the top of the screen")),
        (["observers.0.params.n_region=8"], ("observers[0].params.n_region: unknown parameter; "
                                             "did you mean 'n_regions'?",)),
        (["observers.0.params.hardness=-1"], ("observers[0].params.hardness: must be > 0, got -1",)),
        (["observers.0.params.n_blocks=2.5"], ("observers[0].params.n_blocks: must be a whole number >= 1",)),
        (["walls.shaft.motion.start=5", "walls.screw.motion.start=5", "walls.ribs.motion.start=5"],
         ("observers: the shaft starts at 5 s (walls.*.motion.start) but the run ends at 0.6 s",)),
    ]
    for sets, needles in cases:
        args = ["simulate", "--out", str(out)]
        for s in sets:
            args += ["--set", s]
        res = CliRunner().invoke(main, args)
        _one_line_exit_2(res, *(needles if isinstance(needles, tuple) else (needles,)))
        assert not (out / "summary.json").exists() and not (out / "checkpoint.npz").exists()


def test_unknown_top_level_tables_are_refused(tmp_path):
    for table in ("[mill]\nrpm = 1400\n", "[regions]\nn = 8\n", "[outputs]\nvtk_every = 1\n"):
        res = CliRunner().invoke(main, ["simulate", _scene(tmp_path, MIN + "\n" + table), "--out",
                                        str(tmp_path / "o")])
        name = table.split("]")[0][1:]
        _one_line_exit_2(res, f"s.toml: {name}: unknown key (allowed: ")


def test_an_output_folder_that_cannot_be_written_is_refused_first(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    res = CliRunner().invoke(main, ["simulate", _scene(tmp_path), "--out", str(blocker / "run"),
                                    "--duration", "1e-4"])
    _one_line_exit_2(res, f"--out {blocker / 'run'}: cannot write there (", "choose another --out")


def test_plugin_code_from_outside_ricedem_needs_an_opt_in(tmp_path, monkeypatch):
    """A scene naming `module:function` outside ricedem is refused unless the user opts in; the
    module is not even imported (it would create a file)."""
    mod = tmp_path / "evil_plugin.py"
    canary = tmp_path / "imported"
    mod.write_text(f"open({str(canary)!r}, 'w').close()\n"
                   "def make(sim, scene, params, out):\n"
                   "    class O:\n"
                   "        def on_sample(self, sim, c): pass\n"
                   "        def on_end(self, sim): pass\n"
                   "    return O()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("RICEDEM_ALLOW_PLUGINS", raising=False)
    scene = _scene(tmp_path, MIN + '\n[[observers]]\nfactory = "evil_plugin:make"\n')
    args = ["simulate", scene, "--out", str(tmp_path / "o"), "--duration", "1e-4", "--no-progress"]
    res = CliRunner().invoke(main, args)
    _one_line_exit_2(res, "observers: 'evil_plugin:make' is code from outside ricedem and is not run by default",
                     "pass --allow-plugins or set RICEDEM_ALLOW_PLUGINS=1")
    assert not canary.exists()
    import os
    try:
        res = CliRunner().invoke(main, args + ["--allow-plugins"])
    finally:
        os.environ.pop("RICEDEM_ALLOW_PLUGINS", None)      # the flag sets it for its process
    assert res.exit_code == 0, res.output
    assert canary.exists()
