"""Cross-check against LIGGGHTS-PUBLIC (Debian `liggghts`): the same small mill chamber in both
engines, contact statistics and abrasion compared.  Marked `peer`: run with `pytest -m peer`;
skipped, with the reason shown, where LIGGGHTS is not installed.

The two runs start from the same positions but a granular flow is chaotic, so they agree in
their statistics, not grain by grain; the tolerances are set from the spread seen between the
engines (docs/liggghts.md) with room for run-to-run scatter.
"""
import json

import pytest

from ricedem.liggghts import analyze_dir, crosscheck, find_liggghts

pytestmark = pytest.mark.peer

LIGGGHTS = find_liggghts()
needs_liggghts = pytest.mark.skipif(LIGGGHTS is None, reason="LIGGGHTS not installed "
                                    "(apt-get install -y liggghts); cross-check skipped")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    work = tmp_path_factory.mktemp("peer")
    scene = crosscheck.write_scene(work / "scene", n=300, steps=3000)
    rd = crosscheck.run_ricedem(scene, work / "ricedem")
    lg = crosscheck.run_liggghts(scene, work / "liggghts", nproc=1, binary=LIGGGHTS)
    return work, rd, lg, crosscheck.compare(work / "ricedem", work / "liggghts")


def _rel(pair):
    a, b = pair
    return abs(b - a) / abs(a)


@needs_liggghts
def test_both_engines_ran_the_same_scene(runs):
    work, rd, lg, _ = runs
    assert lg["engine"] == "liggghts" and lg["status"] == "ok"
    assert lg["n_particles"] == rd["n_particles"] == 300      # nothing lost through a wall
    assert lg["steps"] == rd["steps"] == 3000 and lg["dt"] == rd["dt"]
    for f in ("regions.csv", "porosity.csv", "velocity_pdf.csv", "timeseries.csv", "summary.json"):
        assert (work / "liggghts" / f).exists()


@needs_liggghts
def test_contact_statistics_agree(runs):
    _, _, _, c = runs
    # particle-particle and particle-rotor (shaft + ribs) contacts: number, force, sliding
    assert _rel(c["contacts_pp"]) < 0.15, c["contacts_pp"]
    assert _rel(c["mean_fn_pp_N"]) < 0.20, c["mean_fn_pp_N"]
    assert _rel(c["mean_slide_pp_m"]) < 0.20, c["mean_slide_pp_m"]
    assert _rel(c["contacts_pr"]) < 0.35, c["contacts_pr"]
    assert _rel(c["mean_fn_pr_N"]) < 0.30, c["mean_fn_pr_N"]
    assert _rel(c["porosity_mean"]) < 0.03, c["porosity_mean"]
    assert _rel(c["mean_speed_steady_m_s"]) < 0.15, c["mean_speed_steady_m_s"]


@needs_liggghts
def test_abrasion_rates_agree(runs):
    _, _, _, c = runs
    assert _rel(c["abrasion_pp_g_s"]) < 0.30, c["abrasion_pp_g_s"]
    assert _rel(c["abrasion_pr_g_s"]) < 0.40, c["abrasion_pr_g_s"]
    assert _rel(c["abrasion_total_g_s"]) < 0.30, c["abrasion_total_g_s"]


@needs_liggghts
def test_screen_contacts_exist_at_the_wall_surface(runs):
    """With LIGGGHTS' own contact point (on the screen) the grains do press on the screen; with
    ricedem's point (half the overlap beyond it) those contacts fall outside the screen polygon
    of the regions (docs/liggghts.md, 'ps')."""
    work, _, lg, _ = runs
    surf = analyze_dir(work / "liggghts", work / "surface", contact_point="surface")
    assert surf["abrasion_rate_g_s"]["ps"] > 0.0
    assert surf["abrasion_rate_g_s"]["pp"] == lg["abrasion_rate_g_s"]["pp"]
    assert json.loads((work / "surface" / "summary.json").read_text())["contact_point"] == "surface"
