"""`ricedem sweep`: argument parsing and the Eq. (7) fit on written summaries."""
import json

import numpy as np
import pytest
from click.testing import CliRunner

from ricedem.mill.cli_sweep import sweep
from ricedem.mill.sweep import SEED_P1, SEED_P2, fit_sweep


def fake_summary(total, err):
    return {"abrasion_rate_g_s": {"total": total, "pp": total / 2, "pr": total / 4, "ps": total / 4},
            "abrasion_rate_err_g_s": {"total": err}, "steady_state_s": 1.0}


def test_fit_sweep_against_hand_values():
    rpm = [700, 1050, 1400]
    tot = [0.05, 0.10, 0.20]
    res = fit_sweep(rpm, [fake_summary(t, 0.01) for t in tot])
    # equal weights: slope = sum((x-xm)(y-ym))/sum((x-xm)^2) = (-350*-0.0667 + 350*0.0833)/(2*350^2)
    assert res["p1"] == pytest.approx((0.20 - 0.05) / 700)
    assert res["p2"] == pytest.approx(np.mean(tot) - res["p1"] * 1050)
    assert res["rises_with_speed"] is True
    assert res["fit_error_source"] == "sigma"
    # sigma-based error of the slope: sigma / sqrt(Sxx) = 0.01 / sqrt(2 * 350^2)
    assert res["p1_err"] == pytest.approx(0.01 / np.sqrt(2 * 350 ** 2))
    seed = [SEED_P1 * r + SEED_P2 for r in rpm]
    assert res["seed"]["abrasion_rate_g_s"] == pytest.approx(seed)
    assert res["seed"]["difference_in_sigma"][2] == pytest.approx((0.20 - seed[2]) / 0.01)
    assert res["seed"]["experiment_1400_g_s"] == pytest.approx(0.16)


def test_sweep_cli_refit_reads_runs(tmp_path):
    for r, t in ((700, 0.04), (1050, 0.12), (1400, 0.19)):
        d = tmp_path / f"rpm{r}"
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({**fake_summary(t, 0.005), "steady_state_reached": r > 700}))
    res = CliRunner().invoke(sweep, ["--rpm", "700", "1050", "1400", "--out", str(tmp_path), "--refit"])
    assert res.exit_code == 0, res.output
    out = json.loads((tmp_path / "sweep.json").read_text())
    assert out["rpm"] == [700, 1050, 1400]
    assert out["steady_state_reached"] == [False, True, True]
    lines = [ln for ln in res.output.splitlines() if " rpm  Ar = " in ln]
    assert "NO STEADY STATE" in lines[0] and "raise --duration" in lines[0]
    assert not any("NO STEADY STATE" in ln for ln in lines[1:])
    assert set(out) >= {"rpm", "abrasion_rate_g_s", "p1", "p2", "r2"}
    assert 0.9 < out["r2"] <= 1.0


def test_sweep_cli_errors_name_the_file(tmp_path):
    res = CliRunner().invoke(sweep, ["--rpm", "700", "--out", str(tmp_path), "--refit"])
    assert res.exit_code == 2
    assert "rpm700" in res.output and "summary.json" in res.output
    res = CliRunner().invoke(sweep, ["--out", str(tmp_path)])
    assert res.exit_code != 0 and "at least one speed" in res.output
