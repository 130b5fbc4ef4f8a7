"""The report in a real browser (headless Chromium): renders, figures load, no overflow at 1366 px."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _checker():
    spec = importlib.util.spec_from_file_location("check_report_browser",
                                                  ROOT / "benchmarks" / "check_report_browser.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.browser
def test_report_in_chromium(tmp_path):
    mod = _checker()
    if mod.chromium() is None:
        pytest.skip("chromium not installed (apt-get install -y chromium)")
    report = mod.build_synthetic(tmp_path)
    ok, rows = mod.check(report, 1366, tmp_path / "shot.png")
    assert ok, rows
    assert (tmp_path / "shot.png").stat().st_size > 10_000


def test_static_check_catches_external_references():
    mod = _checker()
    assert mod.static_check('<img src="data:image/png;base64,AAAA">') == []
    assert mod.static_check('<img src="http://x/y.png">')
    assert mod.static_check('<link rel="stylesheet" href="s.css">')
