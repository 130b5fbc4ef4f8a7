"""The README's main job on the shipped sample photos with the real DEM: a short version with the
`smoke` wiring check in the default run, and the whole default run (slow: minutes)."""
import json
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipelines.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _validate(tmp_path, monkeypatch, *args):
    monkeypatch.chdir(ROOT)
    assert (ROOT / "sample_images" / "before").is_dir(), "the shipped sample_images are missing"
    res = CliRunner().invoke(main, ["validate", "--out", str(tmp_path / "report"),
                                    "--cache-dir", str(tmp_path / "cache"), *args])
    assert res.exit_code == 0, res.output
    return json.loads((tmp_path / "report" / "verdict.json").read_text())


def test_main_job_with_the_smoke_wiring_check(tmp_path, monkeypatch):
    """The real `ricedem simulate` (400 grains, 0.5 s) behind the README's command: the verdict comes
    from the photos, and the DEM is named and not assessed, never a finding."""
    v = _validate(tmp_path, monkeypatch, "--fidelity", "smoke", "--bootstrap", "200", "--dem-timeout", "600")
    assert v["dominant_mechanism"] == "abrasion", v["reasons"]
    assert v["basis"].startswith("photos only; DEM not assessed (") and "wiring check" in v["basis"]
    dem = v["evidence"]["dem"]
    assert dem["available"] and dem["assessed"] is False
    assert dem["describe"][0].startswith("fidelity 'smoke' (wiring-check")
    assert v["evidence"]["archard"] is None and v["evidence"]["prediction"]["available"] is False


@pytest.mark.slow
def test_default_run_with_the_real_dem(tmp_path, monkeypatch):
    t = time.time()
    v = _validate(tmp_path, monkeypatch, "--dem-timeout", "900")
    first = time.time() - t
    assert v["basis"] == "photos and DEM", v["evidence"]["dem"]
    assert v["dominant_mechanism"] == "abrasion", v["reasons"]
    dem = v["evidence"]["dem"]
    assert dem["describe"][0].startswith("fidelity 'warm-fast' (numbers")
    pred = v["evidence"]["prediction"]
    assert pred["geometry"] == "dem" and set(pred["by_geometry"]) == {"dem", "uniform", "tips"}
    assert 0 < pred["spread_cv"] < 1
    assert v["evidence"]["archard"]["ratio"]["value"] > 0
    assert first < 300, f"default run took {first:.0f} s (the issue asks for 5 minutes)"
    t = time.time()
    res = CliRunner().invoke(main, ["validate", "--out", str(tmp_path / "report2"),
                                    "--cache-dir", str(tmp_path / "cache")])
    assert res.exit_code == 0 and time.time() - t < 60  # the cached run is reused
