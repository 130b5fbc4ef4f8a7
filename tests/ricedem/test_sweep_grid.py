"""`ricedem sweep --grid` over any scene value, on a process pool and on a real Dask cluster."""
import json
import os
import signal
import threading
import time

import pytest
from click.testing import CliRunner

from ricedem.mill.cli_sweep import sweep
from ricedem.mill.sweep import parse_grid, run_grid

SCENE = """
[simulation]
dt = 1e-5
duration = 2e-3
gravity = [0.0, 0.0, -9.81]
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
position = [0.0, 0.0, 1.2e-3]
velocity = [0.0, 0.0, -0.2]

[[walls]]
type = "plane"
material = "rice"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"""


@pytest.fixture()
def scene(tmp_path):
    p = tmp_path / "drop.toml"
    p.write_text(SCENE)
    return p


def test_parse_grid():
    g = parse_grid(["rpm=700,1050", "materials.rice.density=1000,2000"])
    assert g == {"rpm": [700.0, 1050.0], "materials.rice.density": ["1000", "2000"]}
    for bad in ("rpm", "rpm=", "=1,2"):
        with pytest.raises(ValueError, match="expected KEY=V1,V2"):
            parse_grid([bad])
    with pytest.raises(ValueError, match="given twice"):
        parse_grid(["rpm=1", "rpm=2"])


def test_grid_runs_land_and_rerun_skips_them(scene, tmp_path):
    out = tmp_path / "sw"
    res = run_grid({"materials.rice.density": ["1000", "2000"]}, out, scene=str(scene), jobs=2, log=None)
    assert [r["ok"] for r in res["runs"]] == [True, True] and not res["errors"]
    dirs = [out / "materials.rice.density=1000", out / "materials.rice.density=2000"]
    for d in dirs:
        s = json.loads((d / "summary.json").read_text())
        assert s["n_particles"] == 1
    assert json.loads((dirs[1] / "scene_resolved.json").read_text())["materials"][0]["density"] == 2000
    assert not list(out.glob("*.partial-*"))
    stamp = (dirs[0] / "summary.json").stat().st_mtime_ns
    (dirs[1] / "summary.json").unlink()          # as if that run had been lost
    res = run_grid({"materials.rice.density": ["1000", "2000"]}, out, scene=str(scene), jobs=1, log=None)
    assert all(r["ok"] for r in res["runs"])
    assert (dirs[0] / "summary.json").stat().st_mtime_ns == stamp   # finished run reused, not rerun
    assert (dirs[1] / "summary.json").exists()


def test_grid_cli_bad_usage(scene, tmp_path):
    r = CliRunner().invoke(sweep, [str(scene), "--grid", "rpm", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "expected KEY=V1,V2" in r.output
    r = CliRunner().invoke(sweep, [str(scene), "--rpm", "700", "--grid", "rpm=1,2", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "not both" in r.output


def test_a_failing_point_is_reported_and_the_others_land(scene, tmp_path):
    r = CliRunner().invoke(sweep, [str(scene), "--grid", "materials.rice.density=1550,-5", "--jobs", "2",
                                   "--out", str(tmp_path / "sw")])
    assert r.exit_code == 3, r.output
    res = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert [x["ok"] for x in res["runs"]] == [True, False]
    assert len(res["errors"]) == 1 and "density=-5" in res["errors"][0]


def test_sweep_on_a_local_dask_cluster_with_a_worker_killed(scene, tmp_path):
    # only this test needs Dask: the skip stays here, so the tests above run without it
    pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'ricemill[dask]')")
    from ricemill.jobs import dask_client

    out = tmp_path / "sw"
    grid = {"materials.rice.density": ["1000", "1300", "1600", "1900"]}
    with dask_client(2) as client:
        pids = [w.process.pid for w in client.cluster.workers.values()]

        killed = []

        def killer():  # kill one worker while runs are in flight
            deadline = time.time() + 60
            while time.time() < deadline:
                if any(p.name.startswith("materials") and ".partial-" in p.name for p in out.glob("*")):
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                    return
                time.sleep(0.05)

        t = threading.Thread(target=killer, daemon=True)
        t.start()
        # the sweep's own job function, through this client (the cluster whose worker dies)
        from ricemill.jobs import run_jobs

        from ricedem.mill import sweep as sw
        args = [({"materials.rice.density": v}, out / f"materials.rice.density={v}", str(scene), None, [], 1, None)
                for v in grid["materials.rice.density"]]
        done = {i: (r, e) for i, r, e in run_jobs(sw._job, args, client=client)}
        t.join(5)
    assert killed, "no worker was killed: the runs finished before the killer saw one in flight"
    assert sorted(done) == [0, 1, 2, 3]
    assert all(e is None for _, e in done.values())
    for v in grid["materials.rice.density"]:
        assert (out / f"materials.rice.density={v}" / "summary.json").exists()


def test_the_fastest_shaft_is_handed_to_the_pool_first():
    """Longest first: the run left alone on every core at the end of a sweep is the cheapest
    (the slowest shaft); grids without rpm keep their order, equal speeds theirs."""
    from ricedem.mill.sweep import submission_order
    pts = [{"rpm": 700.0}, {"rpm": 1050.0}, {"rpm": 1400.0}]
    assert submission_order(pts) == [2, 1, 0]
    pts = [{"rpm": 1400.0, "x": "a"}, {"rpm": 700.0, "x": "a"}, {"rpm": 1400.0, "x": "b"}]
    assert submission_order(pts) == [0, 2, 1]
    assert submission_order([{"materials.rice.density": "1000"}, {"materials.rice.density": "2000"}]) == [0, 1]


def test_results_keep_the_grid_order_whatever_the_submission_order(scene, tmp_path, monkeypatch):
    """The runs go to the pool in another order; sweep.json still lists each result at its grid
    point (the failing point, last in the grid and first submitted, is reported as the last)."""
    import ricedem.mill.sweep as sw
    monkeypatch.setattr(sw, "submission_order", lambda points: list(range(len(points)))[::-1])
    res = run_grid({"materials.rice.density": ["1000", "2000", "-5"]}, tmp_path / "sw", scene=str(scene),
                   jobs=1, log=None)
    assert [r["settings"]["materials.rice.density"] for r in res["runs"]] == ["1000", "2000", "-5"]
    assert [r["ok"] for r in res["runs"]] == [True, True, False]
    assert len(res["errors"]) == 1 and "density=-5" in res["errors"][0]
