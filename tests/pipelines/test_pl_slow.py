"""The whole default run with the real DEM (slow: minutes)."""
import json
import subprocess
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipelines import dem as dem_mod
from pipelines.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _has_simulate() -> bool:
    try:
        r = subprocess.run(dem_mod.ricedem_command() + ["simulate", "--help"], capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


@pytest.mark.slow
def test_default_run_with_the_real_dem(tmp_path, monkeypatch):
    if not _has_simulate():
        pytest.skip("`ricedem simulate` is not available yet")
    if not (ROOT / "sample_images" / "before").is_dir():
        pytest.skip("no shipped sample_images")
    monkeypatch.chdir(ROOT)
    t = time.time()
    res = CliRunner().invoke(main, ["validate", "--out", str(tmp_path / "report"),
                                    "--cache-dir", str(tmp_path / "cache"), "--dem-timeout", "600"])
    first = time.time() - t
    assert res.exit_code == 0, res.output
    v = json.loads((tmp_path / "report" / "verdict.json").read_text())
    assert v["basis"] == "photos and DEM", v["evidence"]["dem"]
    assert v["evidence"]["archard"]["ratio"]["value"] > 0
    assert first < 300, f"default run took {first:.0f} s (the issue asks for 5 minutes)"
    t = time.time()
    res = CliRunner().invoke(main, ["validate", "--out", str(tmp_path / "report2"),
                                    "--cache-dir", str(tmp_path / "cache")])
    assert res.exit_code == 0 and time.time() - t < 60  # the cached run is reused
