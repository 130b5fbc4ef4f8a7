"""The mill observer end to end on a synthetic simulation: files and columns
as docs/contracts.md names them, steady-state detection, checkpoint/resume."""
import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest

from ricedem.mill.observe import MillObserver, make_observer, mill_dimensions, shaft_motion
from ricedem.scene import load_scene

DT = 1e-4


class FakeSim:
    """Just what the observer reads: walls, state, templates, t, dt."""

    def __init__(self, n=4):
        parts = ["shaft", "screw", "ribs", "screen", "housing", "hopper"]
        self.walls = [SimpleNamespace(index=i, name=p, part=p) for i, p in enumerate(parts)]
        self.state = SimpleNamespace(pos=np.array([[0.012, 0, 0.055], [0.0, 0.015, 0.075],
                                                   [0.03, 0, 0.01], [0.012, 0.0, 0.125]])[:n],
                                     vel=np.zeros((n, 3)), active=np.ones(n, bool),
                                     wear_work_pp=np.zeros(n), wear_work_pw=np.zeros((n, 6)))
        self.templates = [SimpleNamespace(volume=13.0e-9)]
        self.materials = [{"name": "rice", "density": 1550.0}]
        self.t, self.dt, self.step_count = 0.0, DT, 0

    def contacts(self, scale=1.0):
        # grain 0 - grain 1 in region 1, grain 0 - rib (wall 2) region 1, grain 1 - screen region 3
        return SimpleNamespace(body_i=np.array([0, 0, 1]), body_j=np.array([1, -1, -1]),
                               wall=np.array([-1, 2, 3]),
                               point=np.array([[0.012, 0, 0.051], [0.0135, 0, 0.055], [0, 0.0175, 0.075]]),
                               fn=scale * np.array([2.0, 1.0, 0.5]), vt=np.array([0.5, 2.0, 1.0]),
                               vn=np.array([0.1, 0.2, 0.3]))


def speed_profile(t, start=0.1):
    """Mean speed: zero before the start, then 1 - exp(-(t-start)/0.05)."""
    return 0.0 if t < start else 1.0 - np.exp(-(t - start) / 0.05)


def run_fake(obs, sim, t_end, t0=0.0):
    for step in range(int(round(t0 / DT)), int(round(t_end / DT))):
        sim.step_count = step + 1
        sim.t = sim.step_count * DT
        v = speed_profile(sim.t)
        sim.state.vel[:] = [v, 0, 0]
        if sim.step_count % 5 == 0:
            obs.on_sample(sim, sim.contacts(scale=1.0 if sim.t < 0.3 else 2.0))


@pytest.fixture()
def scene_data():
    d = load_scene("vertical-mill").data
    for w in d["walls"]:
        if w.get("motion"):
            w["motion"]["start"] = 0.1
    return d


PARAMS = {"steady_window": 0.05, "steady_rel_tol": 0.05, "n_blocks": 4, "timeseries_every": 0.001}


def test_dimensions_and_motion_from_the_builtin_scene(scene_data):
    d = mill_dimensions(scene_data)
    assert d.rib_z0 == 0.05 and d.screen_side == 0.0148 and d.hopper_diameter == 0.082
    assert shaft_motion(scene_data) == (0.1, 1400.0)
    bad = json.loads(json.dumps(scene_data))
    bad["walls"][2]["params"]["rib_z0"] = 0.06
    with pytest.raises(ValueError, match="rib_z0"):
        mill_dimensions(bad)


def test_observer_writes_contract_files(tmp_path, scene_data):
    sim = FakeSim()
    obs = MillObserver(sim, scene_data, PARAMS, tmp_path, sample_every=5)
    run_fake(obs, sim, 0.6)
    summ = obs.finish()
    # steady state: 1 - exp(-(t-0.1)/0.05) flat within 5 % over 0.1 s from about t = 0.25
    assert 0.2 < summ["steady_state_s"] < 0.32 and summ["steady_state_reached"]
    heads = {}
    for name in ("regions.csv", "porosity.csv", "timeseries.csv", "velocity_pdf.csv", "grain_wear.csv"):
        with open(tmp_path / name) as fh:
            heads[name] = next(csv.reader(fh))
    assert heads["regions.csv"] == ["region", "contact_type", "contact_number", "mean_normal_force_N",
                                    "mean_sliding_distance_m", "abrasion_rate_g_s",
                                    "lifetime_sliding_distance_m", "contact_lifetime_s"]
    assert heads["porosity.csv"] == ["region", "porosity"]
    assert heads["timeseries.csv"][:3] == ["t", "mean_speed_m_s", "n_contacts"]
    assert heads["velocity_pdf.csv"] == ["v_m_s", "density", "impact_density"]
    assert heads["grain_wear.csv"] == ["grain", "volume_rate_m3_s"]
    with open(tmp_path / "regions.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 24 and [r["region"] for r in rows[:3]] == ["1", "1", "1"]
    assert [r["contact_type"] for r in rows[:3]] == ["pp", "pr", "ps"]
    # averaging starts after the steady state; the forces doubled at t = 0.3, so the
    # rate is a mix of the 1x and 2x levels weighted by the time spent in each
    g = 1550e3 * 0.04 / 50e6
    t_ss = summ["averaging"]["t_from_s"]
    frac2 = (0.6 - 0.3) / (0.6 - t_ss + 5 * DT)
    one = g * (2 * 2.0 * 0.5 + 1.0 * 2.0 + 0.5 * 1.0)
    assert summ["abrasion_rate_g_s"]["total"] == pytest.approx(one * (1 + frac2), rel=0.03)
    assert set(summ["abrasion_rate_g_s"]) == {"total", "pp", "pr", "ps"}
    assert summ["abrasion_rate_err_g_s"]["total"] > 0
    with open(tmp_path / "grain_wear.csv") as fh:
        gw = [float(r["volume_rate_m3_s"]) for r in csv.DictReader(fh)]
    assert len(gw) == 4 and gw[2] == 0.0 and gw[3] == 0.0
    assert sum(gw) * 1550e3 == pytest.approx(summ["abrasion_rate_g_s"]["total"], rel=1e-9)
    # porosity: grain 0 in region 1, grain 1 in region 3, grain 3 in region 8
    por = json.loads((tmp_path / "mill_summary.json").read_text())["porosity"]
    v = obs.stats.region_volume
    assert por[0] == pytest.approx(1 - 13e-9 / v[0]) and por[1] == pytest.approx(1.0)


def test_resume_continues_statistics(tmp_path, scene_data):
    sim = FakeSim()
    ref = MillObserver(sim, scene_data, PARAMS, tmp_path / "ref", sample_every=5)
    run_fake(ref, sim, 0.6)
    full = ref.finish()

    sim = FakeSim()
    out = tmp_path / "resumed"
    obs = MillObserver(sim, scene_data, PARAMS, out, sample_every=5)
    run_fake(obs, sim, 0.4)
    obs.save_state(sim)                     # the engine checkpoints at t = 0.4 ...
    sim2 = FakeSim()
    sim2.t, sim2.step_count = 0.4, 4000     # ... and the run resumes from there
    obs2 = make_observer(sim2, SimpleNamespace(data=scene_data), PARAMS, out, sample_every=5)
    assert obs2.resumed_from == pytest.approx(0.4)
    run_fake(obs2, sim2, 0.6, t0=0.4)
    res = obs2.finish()
    assert res["abrasion_rate_g_s"]["total"] == pytest.approx(full["abrasion_rate_g_s"]["total"], rel=1e-9)
    assert res["steady_state_s"] == pytest.approx(full["steady_state_s"])


def test_observer_needs_wear_effect(tmp_path, scene_data):
    sim = FakeSim()
    obs = MillObserver(sim, scene_data, PARAMS, tmp_path)
    with pytest.raises(ValueError, match='"wear"'):
        obs.on_sample(sim, None)
    with pytest.raises(ValueError, match="unknown params"):
        MillObserver(sim, scene_data, {"windw": 1}, tmp_path)
