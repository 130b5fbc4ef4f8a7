"""``ricemill validate`` end to end on generated folders, and its bad-input lines."""
import html
import json
import re
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipelines import dem as dem_mod
from pipelines import synthetic as S
from pipelines.cli import main


def invoke(*args):
    return CliRunner().invoke(main, ["validate", *map(str, args)])


def one_line_exit2(res, *needles):
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in res.output


def test_end_to_end_with_dem_sweep(folders):
    out = folders["tmp"] / "out"
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", folders["sweep"],
                 "--out", out, "--mass-after", "110.4", "--bootstrap", "300")
    assert res.exit_code == 0, res.output
    assert res.stdout.strip().splitlines()[-1].startswith("abrasion: ")
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "abrasion" and v["basis"] == "photos and DEM"
    assert "A1-shift" in v["rules_fired"]
    arch = v["evidence"]["archard"]
    assert arch["measured_g_s"]["value"] == pytest.approx(9.6 / 60)
    assert arch["ratio"]["value"] == pytest.approx(S.seed_rate(1400) / 0.16)
    assert arch["implied_K"]["value"] == pytest.approx(0.04 * 0.16 / S.seed_rate(1400))
    pred = v["evidence"]["prediction"]["dem"]
    assert pred["ks_distance"]["lo"] <= pred["ks_distance"]["value"] <= pred["ks_distance"]["hi"]
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    for want in ("fig04", "fig05", "fig06", "fig07", "fig08", "fig09", "fig10", "fig11", "fig13", "fig14",
                 "fig_predicted"):
        assert any(f.startswith(want) for f in figs), want
    html = (out / "report.html").read_text()
    assert html.count("<img ") == len(figs)
    # self-contained: no reference leaves the file
    refs = re.findall(r'(?:src|href)\s*=\s*["\']([^"\']+)', html)
    assert refs and all(r.startswith(("data:image/png;base64,", "data:image/jpeg;base64,")) for r in refs)
    assert "http://" not in html and "https://" not in html and "<script" not in html
    assert "R²" in html and "10 m/s" in html
    assert "The mill at each speed" in html
    assert "DEM findings on this sweep" in html
    assert "pp normal force per contact falls from region 1 to 8" in html


def test_fragmented_sample(folders):
    out = folders["tmp"] / "out"
    res = invoke("--before", folders["before"], "--after", folders["fragmented"], "--no-dem", "--out", out)
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "fragmentation" and v["basis"] == "photos only"
    assert "DEM evidence unavailable" in (out / "report.html").read_text()


def test_too_small_sample_is_inconclusive(folders):
    out = folders["tmp"] / "out"
    res = invoke("--before", folders["before"], "--after", folders["small"], "--no-dem", "--out", out)
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "inconclusive" and v["rules_fired"] == ["G1-sample-size"]


def test_failed_photos_listed(folders, whole):
    after = S.write_kernel_folder(folders["tmp"] / "after_bad", S.abraded(whole, 0.4), failed_images=1)
    out = folders["tmp"] / "out"
    res = invoke("--before", folders["before"], "--after", after, "--no-dem", "--out", out)
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "inconclusive" and "G2-failed-photos" in v["rules_fired"]


def test_bad_inputs_one_line_exit_2(folders, tmp_path):
    b, a = folders["before"], folders["abraded"]
    one_line_exit2(invoke("--before", tmp_path / "nope", "--after", a), "--before", "no such folder")
    one_line_exit2(invoke("--before", b, "--after", tmp_path), "--after", "no photos")
    one_line_exit2(invoke("--before", b, "--after", a, "--mass-after", "110", "--milling-degree", "8"),
                   "--mass-after", "--milling-degree")
    one_line_exit2(invoke("--before", b, "--after", a, "--mass-after", "130"), "--mass-after")
    one_line_exit2(invoke("--before", b, "--after", a, "--milling-degree", "120"), "--milling-degree")
    one_line_exit2(invoke("--before", b, "--after", a, "--sample-mass", "-1"), "--sample-mass")
    one_line_exit2(invoke("--before", b, "--after", a, "--dem", tmp_path / "nodem"), "--dem", "no such folder")
    notdem = tmp_path / "notdem"
    notdem.mkdir()
    one_line_exit2(invoke("--before", b, "--after", a, "--dem", notdem), "not a ricedem run folder")
    old = S.write_dem_run(tmp_path / "old", format_version=7)
    one_line_exit2(invoke("--before", b, "--after", a, "--dem", old), "format_version 7")
    one_line_exit2(invoke("--before", b, "--after", b), "same folder")
    one_line_exit2(invoke("--before", b, "--after", a, "--dem", folders["sweep"], "--no-dem"), "--no-dem")


def test_before_without_kernels(folders, tmp_path):
    import pandas as pd
    empty = S.write_kernel_folder(tmp_path / "empty", S.whole_kernels(5).iloc[:0])
    res = invoke("--before", empty, "--after", folders["abraded"], "--no-dem", "--out", tmp_path / "o")
    one_line_exit2(res, "--before", "no kernels measured")
    assert not (tmp_path / "o" / "report.html").exists()


def test_bad_input_fails_fast(folders, tmp_path):
    t = time.time()
    one_line_exit2(invoke("--before", folders["before"], "--after", folders["abraded"],
                          "--dem", tmp_path / "nodem"), "--dem")
    assert time.time() - t < 2.0


def _fake_ricedem(tmp_path, body):
    script = tmp_path / "fake_ricedem.py"
    script.write_text(body)
    return [sys.executable, str(script)]


def test_default_dem_run_is_cached(tmp_path, monkeypatch):
    calls = tmp_path / "calls.txt"
    cmd = _fake_ricedem(tmp_path, f"""
import sys
from pathlib import Path
from pipelines import synthetic as S
assert sys.argv[1:3] == ["simulate", "--out"] and sys.argv[4:] == ["--fidelity", "warm-fast", "--rpm", "1400"], sys.argv
with open({str(calls)!r}, "a") as f:
    f.write("x")
S.write_dem_run(Path(sys.argv[3]), 1400.0, n_grains=200)
""")
    monkeypatch.setattr(dem_mod, "ricedem_command", lambda: cmd)
    for i in range(2):
        ds, reason = dem_mod.run_default(tmp_path / "cache", log=lambda m: None, rpm=1400.0)
        assert ds is not None, reason
        assert ds.rpms.tolist() == [1400.0] and len(ds.runs[0].grain_wear) == 200
    assert calls.read_text() == "x"  # the second call reused the cache
    runs = list((tmp_path / "cache" / "dem").iterdir())
    assert len(runs) == 1 and runs[0] == dem_mod.cache_dir_for(tmp_path / "cache", rpm=1400.0)
    assert runs[0].name.startswith("vertical-mill-warm-fast-1400rpm-")


def test_default_dem_failure_falls_back_to_photos(folders, tmp_path, monkeypatch):
    cmd = _fake_ricedem(tmp_path, "import sys\nprint('Error: no such scene', file=sys.stderr)\nsys.exit(2)\n")
    monkeypatch.setattr(dem_mod, "ricedem_command", lambda: cmd)
    out = tmp_path / "o"
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--cache-dir",
                 tmp_path / "cache", "--out", out, "--bootstrap", "200")
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["basis"] == "photos only" and v["evidence"]["dem"]["available"] is False
    assert "no such scene" in v["evidence"]["dem"]["reason"]
    assert v["dominant_mechanism"] == "abrasion"


def test_default_dem_timeout(folders, tmp_path, monkeypatch):
    cmd = _fake_ricedem(tmp_path, "import time\nprint('starting', flush=True)\ntime.sleep(60)\n")
    monkeypatch.setattr(dem_mod, "ricedem_command", lambda: cmd)
    t = time.time()
    ds, reason = dem_mod.run_default(tmp_path / "cache", timeout_s=1.5, log=lambda m: None,
                                     log_file=tmp_path / "dem.log")
    assert ds is None and "ran past 1.5 s" in reason
    assert time.time() - t < 20
    assert "starting" in (tmp_path / "dem.log").read_text()


def test_after_without_kernels_is_inconclusive(folders, tmp_path):
    empty = S.write_kernel_folder(tmp_path / "empty", S.whole_kernels(5).iloc[:0])
    out = tmp_path / "o"
    res = invoke("--before", folders["before"], "--after", empty, "--no-dem", "--out", out)
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "inconclusive" and v["rules_fired"] == ["G1-sample-size"]
    assert (out / "report.html").is_file()


def test_dem_list_after_one_option(folders, tmp_path):
    good = S.write_dem_run(tmp_path / "r1400", 1400.0)
    notdem = tmp_path / "notdem"
    notdem.mkdir()
    # the folders after one --dem are all DEM folders: the second one is checked (and refused)
    one_line_exit2(invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", good, notdem),
                   f"--dem {notdem}", "not a ricedem run folder")
    one_line_exit2(invoke("--before", folders["before"], "--after", folders["abraded"], good),
                   "unexpected argument")


def test_defaults_point_at_sample_images(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_exit2(invoke(), "--before sample_images/before", "no such folder")


def test_photos_measured_through_ricepsd(tmp_path):
    synth = pytest.importorskip("ricepsd.synth")
    for sub, colour, L, n0 in (("before", "brown", (6.6, 0.35), 0), ("after", "white", (5.8, 0.35), 10)):
        photo = synth.make_photo(px_per_mm=10.0, size=(1600, 1200), n_kernels=120, colour=colour,
                                 length_mm=L, seed=n0)
        synth.write_photo(photo, tmp_path / sub / f"{sub}.png")
    out = tmp_path / "o"
    res = invoke("--before", tmp_path / "before", "--after", tmp_path / "after", "--no-dem", "--out", out,
                 "--bootstrap", "200")
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert (out / "before" / "kernels.csv").is_file() and (out / "after" / "images.csv").is_file()
    sz = v["evidence"]["sizes"]
    assert sz["n_before"] >= 100 and sz["n_after"] >= 100
    assert sz["median_shift"]["lo"] < -0.8 + 0.15 and sz["median_shift"]["hi"] > -0.8 - 0.15
    assert v["dominant_mechanism"] == "abrasion", v["reasons"]


def test_click_usage_errors_are_one_line(folders):
    one_line_exit2(invoke("--sample-mass", "abc"), "--sample-mass", "abc")
    one_line_exit2(invoke("--metric", "width"), "--metric")
    one_line_exit2(invoke("--frobnicate"), "--frobnicate")
    res = CliRunner().invoke(main, ["validate", "--help"])
    assert res.exit_code == 0 and "--milling-degree" in res.output


def _rules(v):
    return {r["id"]: r for r in v["rules"]}


@pytest.mark.parametrize("kw, needle", [
    (dict(fidelity="smoke", purpose="wiring-check"), "is a wiring check (fidelity 'smoke'"),
    (dict(fidelity="quick", purpose="trends"), "shows trends, not rates"),
    (dict(steady_reached=False), "did not reach steady state"),
    (dict(rpm=1050.0), "the only DEM speed is 1050 rpm and the experiment ran at 1400 rpm"),
])
def test_dem_that_cannot_stand_for_the_experiment_is_not_assessed(folders, tmp_path, kw, needle):
    rpm = kw.pop("rpm", 1400.0)
    run = S.write_dem_run(tmp_path / "run", rpm, profile_share=[1, 1, 1, 1, 1], spread_cv_60s=0.2, **kw)
    out = tmp_path / "o"
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", run, "--out", out,
                 "--bootstrap", "200")
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["dominant_mechanism"] == "abrasion"                      # the photos still decide
    assert v["basis"].startswith("photos only; DEM not assessed (") and needle in v["basis"], v["basis"]
    assert v["closure"].startswith("not assessed (")
    r = _rules(v)
    for rid in ("C1-archard-rate", "C2-shift-explained", "P2-tail-not-predicted", "F4-breakage-impacts",
                "A5-gentle-contacts"):
        assert r[rid]["available"] is False and not r[rid]["fired"], rid
        assert r[rid]["values"].get("implied_K") is None
        assert r[rid]["text"].startswith("not assessed (") and needle in r[rid]["text"], (rid, r[rid]["text"])
    assert v["evidence"]["archard"] is None
    page = html.unescape((out / "report.html").read_text())
    head = page.split("<h2>Rules")[0]
    assert "DEM findings not assessed: " in head and needle in head       # the first lines say so
    archard = page.split("<h2>Predicted")[0].split("Archard prediction against")[-1]
    assert "rate and implied K: not assessed (" in archard and "ratio DEM / measured" not in archard
    assert "No prediction: not assessed (" in page


def test_dem_geometry_is_the_default_and_all_three_are_reported(folders, tmp_path):
    run = S.write_dem_run(tmp_path / "run", 1400.0, profile_share=[0, 0, 0, 0, 1], spread_cv_60s=0.2)
    out = tmp_path / "o"
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", run, "--out", out,
                 "--bootstrap", "200")
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert v["basis"] == "photos and DEM"
    pred = v["evidence"]["prediction"]
    assert pred["geometry"] == "dem" and "gamma distribution" in pred["grain_volume_method"]
    assert pred["spread_cv"] == pytest.approx(0.2, rel=1e-9)
    by = pred["by_geometry"]
    assert set(by) == {"dem", "uniform", "tips"}
    shift = {g: by[g]["dem"]["median_shift"]["value"] for g in by}
    assert shift["tips"] < shift["dem"] < shift["uniform"] < 0          # one end wears: between the bounds
    assert by["dem"]["dem"]["median_width_shift_mm"] == pytest.approx(0.0, abs=1e-9)   # end wear: no width loss
    page = (out / "report.html").read_text()
    for g in ("dem", "uniform", "tips"):
        assert f"<td>{g}</td>" in page, g
    assert "fig_wear_profile.png" in v["figures"]
    # --wear-geometry uniform is honoured and dem stays beside it
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", run, "--out", out,
                 "--bootstrap", "200", "--wear-geometry", "uniform")
    v = json.loads((out / "verdict.json").read_text())
    assert v["evidence"]["prediction"]["geometry"] == "uniform"
    assert set(v["evidence"]["prediction"]["by_geometry"]) == {"dem", "uniform", "tips"}


def test_dem_geometry_without_a_profile_is_refused_in_words(folders, tmp_path):
    run = S.write_dem_run(tmp_path / "run", 1400.0)
    out = tmp_path / "o"
    res = invoke("--before", folders["before"], "--after", folders["abraded"], "--dem", run, "--out", out,
                 "--bootstrap", "200", "--wear-geometry", "dem")
    assert res.exit_code == 0, res.output
    v = json.loads((out / "verdict.json").read_text())
    assert "needs the DEM's wear profile" in _rules(v)["C2-shift-explained"]["text"]
