"""`ricedem sensitivity`: the variants' files, the table against the baseline, the tornado."""
import json
import math

import pytest
from click.testing import CliRunner

from ricedem.cli import main
from ricedem.engine.state_file import read_state
from ricedem.mill import sensitivity as S
from ricedem.scene import load_scene


def test_gate_variant_adds_the_plate_to_the_shipped_scene(tmp_path):
    scene, sets = S.prepare(S.BY_KEY["outlet-gate"], tmp_path)
    sc = load_scene(scene, fidelity="warm-fast")
    names = [w["name"] for w in sc.data["walls"]]
    assert names[-1] == "gate" and names[:-1] == [w["name"] for w in load_scene("vertical-mill").data["walls"]]
    gate = sc.data["walls"][-1]
    assert gate["part"] == "housing" and gate["params"]["gate_gap"] == 0.003
    assert sets == ["simulation.initial_state_fit=relocate"]


def test_charge_variant_keeps_a_random_subset_of_the_shipped_state(tmp_path):
    scene, sets = S.prepare(S.BY_KEY["charge-120g"], tmp_path)
    assert scene is None and sets[:2] == ["simulation.initial_state_fit=relocate", "factories.0.count=5341"]
    path = json.loads(sets[2].split("=", 1)[1])
    d = read_state(path)
    full = read_state(S.BUILTIN_DIR / S.STATE)
    assert len(d["bpos"]) == 5341 and d["meta"]["n_bodies"] == 5341
    # every kept grain is one of the shipped grains, unchanged, each once
    rows = {tuple(r) for r in full["bpos"].tolist()}
    assert all(tuple(r) in rows for r in d["bpos"].tolist())
    assert len({tuple(r) for r in d["bpos"].tolist()}) == 5341
    sc = load_scene("vertical-mill", overrides=dict(s.split("=", 1) for s in sets), fidelity="warm-fast")
    assert sc.data["factories"][0]["count"] == 5341
    assert 120.0 == pytest.approx(5341 * S.GRAIN_MG / 1e3, abs=0.01)


def _rates(ar700, e700, ar1400, e1400):
    p1 = (ar1400 - ar700) / 700.0
    return S.Rates([700.0, 1400.0], [ar700, ar1400], [e700, e1400],
                   [{"pp": 0.6 * a, "pr": 0.05 * a, "ps": 0.35 * a} for a in (ar700, ar1400)],
                   p1, math.hypot(e700, e1400) / 700.0, 300.0, [True, True])


def test_table_changes_and_their_errors():
    rates = {"baseline": _rates(0.04, 0.001, 0.11, 0.002), "ribs-swapped": _rates(0.05, 0.001, 0.121, 0.002)}
    rows = S.table(rates)
    assert [r["key"] for r in rows] == ["baseline", "ribs-swapped"]
    b, v = rows
    assert b["change_1400"] == 0.0 and b["change_p1"] == 0.0
    assert v["change_700"] == pytest.approx(0.25)
    assert v["change_1400"] == pytest.approx(0.1)
    # error of x/b - 1: sqrt((ex/b)^2 + (x eb / b^2)^2)
    assert v["change_1400_err"] == pytest.approx(math.hypot(0.002 / 0.11, 0.121 * 0.002 / 0.11 ** 2))
    assert v["change_p1"] == pytest.approx((0.071 / 700) / (0.07 / 700) - 1)
    assert v["pp_1400_g_s"] == pytest.approx(0.6 * 0.121)
    assert S.span(rows, 1400.0) == (0.11, 0.121)


def test_span_leaves_out_the_numerics():
    rates = {"baseline": _rates(0.04, 0.001, 0.11, 0.002), "dt-half": _rates(0.04, 0.001, 0.5, 0.002),
             "inlet-10mm": _rates(0.04, 0.001, 0.09, 0.002)}
    assert S.span(S.table(rates), 1400.0) == (0.09, 0.11)


def _fake_sweep(folder, ar700, ar1400):
    folder.mkdir(parents=True)
    for r, a in ((700, ar700), (1400, ar1400)):
        (folder / f"rpm{r}").mkdir()
        (folder / f"rpm{r}" / "summary.json").write_text(json.dumps({"wall_s": 100.0}))
    (folder / "sweep.json").write_text(json.dumps({
        "rpm": [700.0, 1400.0], "abrasion_rate_g_s": [ar700, ar1400], "abrasion_rate_err_g_s": [0.001, 0.002],
        "by_type_g_s": [{"pp": a, "pr": 0.0, "ps": 0.0} for a in (ar700, ar1400)],
        "p1": (ar1400 - ar700) / 700, "p1_err": 3e-6, "steady_state_reached": [True, True]}))


def test_table_only_writes_csv_json_and_tornado(tmp_path):
    _fake_sweep(tmp_path / "baseline", 0.042, 0.112)
    _fake_sweep(tmp_path / "inlet-30mm", 0.045, 0.17)
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path), "--table-only"])
    assert res.exit_code == 0, res.output
    assert "inlet-30mm" in res.output and "+51.8" in res.output
    d = json.loads((tmp_path / "sensitivity.json").read_text())
    assert d["range_top_rpm_g_s"] == [0.112, 0.17]
    assert d["seed_eq7_inside_range"] is False and d["seed_experiment_inside_range"] is True
    assert d["rows"][1]["cpu_s"] == 200.0
    assert (tmp_path / "tornado.png").stat().st_size > 5000
    assert (tmp_path / "sensitivity.csv").read_text().startswith("key,choice,variant")


def test_unknown_variant_and_empty_folder_are_errors(tmp_path):
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path), "--variant", "nope"])
    assert res.exit_code == 2 and "unknown variant(s) nope" in res.output
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path), "--table-only"])
    assert res.exit_code == 2 and "no finished variant sweeps" in res.output


def test_markdown_table(tmp_path):
    _fake_sweep(tmp_path / "baseline", 0.042, 0.112)
    _fake_sweep(tmp_path / "damping-shared", 0.040, 0.1064)
    res = CliRunner().invoke(main, ["sensitivity", "--out", str(tmp_path), "--table-only", "--markdown"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert lines[0].startswith("| choice | variant | Ar 700 rpm (g/s) |") and len(lines) == 4
    assert "| baseline |" in lines[2] and "reference" in lines[2]
    assert lines[3].startswith("| multi-sphere damping |") and "-5.0 +- " in lines[3] and "| 3 min |" in lines[3]


def test_inside_the_range_counts_the_ends_errors(tmp_path):
    _fake_sweep(tmp_path / "baseline", 0.042, 0.112)
    _fake_sweep(tmp_path / "outlet-gate", 0.046, 0.1590)       # 0.159 +- 0.002: reaches 0.16
    S.collect(tmp_path)
    d = json.loads((tmp_path / "sensitivity.json").read_text())
    assert d["range_top_rpm_err_g_s"] == [0.002, 0.002]
    assert d["seed_experiment_inside_range"] is True and d["seed_eq7_inside_range"] is False
