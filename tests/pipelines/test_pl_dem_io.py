import json

import pytest

from pipelines import dem
from pipelines import synthetic as S
from pipelines.errors import InputError


def test_run_and_sweep_load(tmp_path):
    sw = S.write_dem_sweep(tmp_path / "sw")
    ds = dem.load_dem([sw])
    assert ds.rpms.tolist() == [700.0, 1050.0, 1400.0]
    f = ds.fit()
    assert f.p1 == pytest.approx(S.SEED_P1, rel=1e-6) and f.r2 == pytest.approx(1.0)
    v, sd, how = ds.rate_at(1200.0)
    assert v == pytest.approx(S.seed_rate(1200.0), rel=1e-6) and "Eq. (7)" in how
    v, _, how = ds.rate_at(1400.0)
    assert v == pytest.approx(S.seed_rate(1400.0)) and "run at 1400" in how
    run = ds.nearest(1400)
    assert run.rate_err["total"] > 0 and run.impact_counts() == (0.0, 200000, "contacts")


@pytest.mark.parametrize("breakage, message", [
    ("empty", "not a ricedem run folder"),
    ("version", "format_version 2 is not supported"),
    ("noversion", "no format_version"),
    ("missing", "missing grain_wear.csv"),
    ("column", "missing column(s) volume_rate_m3_s"),
    ("json", "not valid JSON"),
    ("norate", "no abrasion_rate_g_s.total"),
    ("unstable", "the run did not finish (status unstable: blew up)"),
])
def test_bad_dem_folders(tmp_path, breakage, message):
    d = tmp_path / "run"
    if breakage == "empty":
        d.mkdir()
        (d / "notes.txt").write_text("hello")
    else:
        S.write_dem_run(d)
        s = json.loads((d / "summary.json").read_text())
        if breakage == "version":
            s["format_version"] = 2
        elif breakage == "noversion":
            del s["format_version"]
        elif breakage == "norate":
            del s["abrasion_rate_g_s"]
        elif breakage == "unstable":
            s.update(status="unstable", error="blew up\nat step 7")
        (d / "summary.json").write_text(json.dumps(s))
        if breakage == "missing":
            (d / "grain_wear.csv").unlink()
        elif breakage == "column":
            (d / "grain_wear.csv").write_text("grain,rate\n0,1\n")
        elif breakage == "json":
            (d / "summary.json").write_text("{oops")
    with pytest.raises(InputError) as exc:
        dem.check_dem_dirs([d])
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_sweep_with_missing_run(tmp_path):
    sw = S.write_dem_sweep(tmp_path / "sw")
    import shutil
    shutil.rmtree(sw / "rpm700")
    with pytest.raises(InputError, match="lists 3 speeds but 2 run folders"):
        dem.check_dem_dirs([sw])


def test_cache_key_has_version_and_scene(tmp_path):
    p = dem.cache_dir_for(tmp_path)
    assert p.parent == tmp_path / "dem"
    assert p.name.startswith(f"vertical-mill-warm-fast-v{dem.ricemill_version()}-")
    assert dem.cache_dir_for(tmp_path, fidelity=None).name.startswith("vertical-mill-v")


@pytest.mark.parametrize("compile_s, said", [(36.2, ", 36 s of it compiling kernels on"), (1.5, None),
                                             (None, None)])
def test_a_runs_cost_names_its_compilation(tmp_path, compile_s, said):
    folder = S.write_dem_run(tmp_path / "r")
    p = folder / "summary.json"
    s = json.loads(p.read_text())
    s["wall_s"] = 147.4
    if compile_s is not None:
        s["compile_s"] = compile_s
    p.write_text(json.dumps(s))
    line = dem.load_dem([folder]).nearest(1400).describe()
    if said:
        assert f"cost 147 s wall (2.5 min){said}" in line, line
    else:
        assert "compiling" not in line and "cost 147 s wall (2.5 min) on" in line, line
