"""`ricedem verify`: every analytical case within tolerance; exit codes; JSON output."""
import json

from click.testing import CliRunner

from ricedem.cli import main
from ricedem.verify import CASES, Row


def test_verify_all_cases_pass_json():
    res = CliRunner().invoke(main, ["verify", "--json"])
    assert res.exit_code == 0, res.output[-2000:]
    d = json.loads(res.output)
    assert d["pass"] is True
    cases = {r["case"].split(" ")[0] + " " + r["case"].split(" ")[1] for r in d["rows"]}
    for k in range(1, 9):
        assert f"C&O {k}" in cases                       # Chung & Ooi tests 1-8 all present
    t1 = [r for r in d["rows"] if r["case"].startswith("C&O 1 glass")]
    by_q = {r["quantity"]: r for r in t1}
    # the reference numbers for test 1 (glass, R = 10 mm, +/-10 m/s)
    assert abs(by_q["max overlap (m)"]["got"] - 274e-6) < 1e-6
    assert abs(by_q["max force (N)"]["got"] - 10.7e3) < 0.05e3
    assert abs(by_q["contact time (s)"]["got"] - 40e-6) < 1e-6


def test_verify_fails_with_exit_3(monkeypatch):
    monkeypatch.setitem(CASES, "broken", lambda: [Row("broken", "x", 1.0, 1.5, 0.01)])
    res = CliRunner().invoke(main, ["verify", "--case", "broken"])
    assert res.exit_code == 3
    assert "FAIL" in res.output and "0/1 within tolerance" in res.output


def test_verify_unknown_case_is_usage_error():
    res = CliRunner().invoke(main, ["verify", "--case", "nope"])
    assert res.exit_code == 2 and "known cases" in res.output
