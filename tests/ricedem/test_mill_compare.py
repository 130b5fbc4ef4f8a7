"""The seed's findings scorecard on made-up sweeps whose answers are known."""
import json

import numpy as np
import pandas as pd
import pytest

from ricedem.mill.compare import SpeedRun, mill_table, scorecard, speed_table
from ricedem.mill.sweep import write_comparison

REG = np.arange(1, 9)


def _run(rpm, *, pp_force_slope=-0.01, pr_drop=0.2, ps_slopes=(-0.01, 0.0), err=0.001, flat_pr=True):
    rows, erows = [], []
    k = rpm / 1400
    for c in ("pp", "pr", "ps"):
        for r in REG:
            if c == "pp":
                f = k * (0.2 + pp_force_slope * r)
                n = 400 * (1.2 - 0.1 * r) * (1.3 - 0.3 * k if r <= 4 else 1.0)
            elif c == "pr":
                f = k * (0.4 + (pr_drop if r == 1 else pr_drop / 2 if r == 2 else 0.0))
                n = 30.0 if flat_pr else 10.0 * r
            else:
                f = k * (0.3 + (ps_slopes[0] * r if r <= 4 else ps_slopes[0] * 4 + ps_slopes[1] * (r - 4)))
                n = 100 * (1.1 - 0.02 * r)
            rows.append({"region": r, "contact_type": c, "contact_number": n, "mean_normal_force_N": f,
                         "mean_sliding_distance_m": 1e-6 * (2 - 0.1 * r), "abrasion_rate_g_s": 1e-3})
            erows.append({"region": r, "contact_type": c, "contact_number_err": 1.0, "mean_normal_force_N_err": err,
                          "mean_sliding_distance_m_err": 1e-9, "abrasion_rate_g_s_err": 1e-5})
    por = pd.DataFrame({"region": REG, "porosity": 0.45 + 0.05 * REG})
    ar = 2.1e-4 * rpm - 0.1
    summ = {"abrasion_rate_g_s": {"total": ar, "pp": 0.55 * ar, "pr": 0.15 * ar, "ps": 0.30 * ar},
            "abrasion_rate_err_g_s": {"total": 0.002, "pp": 0.001, "pr": 0.001, "ps": 0.001},
            "screen_pressure": {"lower_over_upper_half": 4.0, "corner_over_mid_face": 0.6}}
    return SpeedRun(rpm, pd.DataFrame(rows), pd.DataFrame(erows), por, summ)


def _card(runs, fit=None):
    return {r["claim"]: r for r in scorecard(speed_table(runs), mill_table(runs), fit)}


def test_a_sweep_built_to_the_seed_passes_and_the_corners_do_not():
    runs = [_run(r) for r in (700, 1050, 1400)]
    card = _card(runs, {"p1": 2.1e-4, "p1_err": 1e-6, "r2": 1.0})
    verdicts = {k: v["verdict"] for k, v in card.items()}
    assert verdicts["pp normal force per contact falls from region 1 to 8"] == "holds"
    assert verdicts["pp normal force per contact rises from the lowest to the highest speed"] == "holds"
    assert verdicts["porosity rises linearly with height"] == "holds"
    assert verdicts["pr normal force falls sharply over regions 1-2, then levels off"] == "holds"
    assert verdicts["ps normal force falls in the lower half and is flat above"] == "holds"
    assert verdicts["pp contacts outnumber ps, which outnumber pr"] == "holds"
    assert verdicts["the pr contact number hardly changes over the regions"] == "holds"
    assert verdicts["the abrasion rate rises linearly with speed (Eq. 7)"] == "holds"
    assert verdicts["pp abrasion is a little higher than particle-geometry abrasion"] == "holds"
    assert verdicts["screen pressure is higher in the lower half"] == "holds"
    assert verdicts["the screen's corners carry more pressure than its faces"] == "does not hold"
    # a linear rate: the two ranges' slopes are equal, so the claim of a faster upper range fails
    assert verdicts["the rate rises faster from 1050 to 1400 rpm than from 700 to 1050 rpm"] == "not decided"
    assert all(set(v) == {"claim", "seed", "ours", "verdict", "decided_by"} for v in card.values())


def test_claims_that_fail_and_claims_the_noise_cannot_decide():
    card = _card([_run(r, pp_force_slope=+0.01, flat_pr=False) for r in (700, 1400)])
    assert card["pp normal force per contact falls from region 1 to 8"]["verdict"] == "does not hold"
    assert card["the pr contact number hardly changes over the regions"]["verdict"] == "does not hold"
    noisy = _card([_run(r, err=1.0) for r in (700, 1400)])
    assert noisy["pp normal force per contact falls from region 1 to 8"]["verdict"] == "not decided"


def test_one_speed_leaves_the_speed_claims_not_measurable():
    card = _card([_run(1400)])
    for claim in ("pp normal force per contact rises from the lowest to the highest speed",
                  "the abrasion rate rises linearly with speed (Eq. 7)",
                  "the rate rises faster from 1050 to 1400 rpm than from 700 to 1050 rpm"):
        assert card[claim]["verdict"] == "not measurable", claim
    assert card["pp normal force per contact falls from region 1 to 8"]["verdict"] == "holds"


def test_write_comparison_writes_tables_figures_and_scorecard(tmp_path):
    dirs = []
    for rpm in (700, 1400):
        r = _run(rpm)
        d = tmp_path / f"rpm{rpm}"
        d.mkdir()
        r.regions.to_csv(d / "regions.csv", index=False)
        r.regions_err.to_csv(d / "regions_err.csv", index=False)
        r.porosity.to_csv(d / "porosity.csv", index=False)
        (d / "summary.json").write_text(json.dumps(r.summary))
        dirs.append(d)
    res = write_comparison(tmp_path, dirs, [700, 1400], {"p1": 2e-4, "p1_err": 1e-5, "r2": 1.0})
    tab = pd.read_csv(tmp_path / "sweep_regions.csv")
    assert len(tab) == 2 * 8 * 3 and set(tab.rpm) == {700, 1400}
    assert tab.loc[0, "mean_normal_force_N_err"] == pytest.approx(0.001)
    card = pd.read_csv(tmp_path / "scorecard.csv")
    assert len(card) == len(res["scorecard"]) >= 17
    for q in ("contact_number", "mean_normal_force_N", "mean_sliding_distance_m", "abrasion_rate_g_s"):
        assert (tmp_path / f"sweep_{q}.png").stat().st_size > 5000
    assert write_comparison(tmp_path, [tmp_path / "nothing"], [700], None)["scorecard"] == []
