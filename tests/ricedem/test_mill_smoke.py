"""A short real run of the mill scene through `simulate_scene` (the function
behind `ricedem simulate`): files, keys, grains kept inside, and
checkpoint/resume giving the same statistics as an uninterrupted run."""
import csv
import json

import numpy as np
import pytest

from ricedem.run import simulate_scene
from ricedem.scene import load_scene

# ~100 grains dropped from just above the shaft top into the turning rotor
SMOKE = {
    "factories.0.count": "100",
    "factories.0.rate": "1e6",
    "factories.0.region": '{ type = "cylinder", center = [0.0, 0.0], radius = 0.017, z = [0.142, 0.175] }',
    "factories.0.velocity": "[0.0, 0.0, -1.0]",
    "simulation.dt": "3e-5",
    "walls.shaft.motion.start": "0.0",
    "walls.screw.motion.start": "0.0",
    "walls.ribs.motion.start": "0.0",
    "observers.0.sample_every": "5",
    "observers.0.params.steady_window": "0.01",
    "observers.0.params.timeseries_every": "0.0015",
    "observers.0.params.n_blocks": "4",
}


def _scene(**extra):
    return load_scene("vertical-mill", overrides={**SMOKE, **extra}, fidelity="paper")


def _run(out, duration, resume=False, ck=0.0):
    return simulate_scene(_scene(), out, duration=duration, progress=False, threads=1,
                          resume=resume, checkpoint_every=ck)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    summ = _run(out, 0.09)
    return out, summ


def test_smoke_run_writes_contract_files(smoke):
    out, summ = smoke
    for key in ("scene", "rpm", "dt", "steps", "simulated_s", "wall_s", "particle_steps_per_s",
                "n_particles", "n_spheres", "abrasion_rate_g_s", "steady_state_s",
                "format_version", "ricemill_version"):
        assert key in summ, key
    assert summ["format_version"] == 1
    assert set(summ["abrasion_rate_g_s"]) == {"total", "pp", "pr", "ps"}
    a = summ["abrasion_rate_g_s"]
    assert a["total"] == pytest.approx(a["pp"] + a["pr"] + a["ps"], rel=1e-9)
    assert a["total"] > 0            # grains reached the turning rotor
    assert a["pr"] > 0 and a["ps"] > 0
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["abrasion_rate_g_s"] == a
    for name, cols in (("regions.csv", "region,contact_type,contact_number,mean_normal_force_N,"
                                       "mean_sliding_distance_m,abrasion_rate_g_s"),
                       ("porosity.csv", "region,porosity"), ("velocity_pdf.csv", "v_m_s,density"),
                       ("grain_wear.csv", "grain,volume_rate_m3_s")):
        with open(out / name) as fh:
            assert fh.readline().strip().startswith(cols), name     # the contracted columns first
    assert on_disk["n_impacts_sampled"] > 0 and 0 <= on_disk["impact_share_above_breakage"] <= 1
    assert on_disk["residence"]["n_passes"] >= 0 and (out / "residence_times.csv").is_file()
    with open(out / "regions.csv") as fh:
        life = [float(r["lifetime_sliding_distance_m"]) for r in csv.DictReader(fh)
                if r["contact_type"] == "pp" and r["lifetime_sliding_distance_m"]]
    assert life and all(x > 0 for x in life)
    with open(out / "timeseries.csv") as fh:
        assert fh.readline().startswith("t,mean_speed_m_s,n_contacts")
    with open(out / "grain_wear.csv") as fh:
        gw = np.array([float(r["volume_rate_m3_s"]) for r in csv.DictReader(fh)])
    assert len(gw) == 100
    assert gw.sum() * 1550e3 == pytest.approx(a["total"], rel=1e-9)


def test_smoke_grains_stay_in_the_mill(smoke):
    out, summ = smoke
    assert summ["n_particles"] == 100
    with open(out / "particles_final.csv") as fh:
        rows = list(csv.DictReader(fh))
    p = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
    assert len(p) == 100
    assert np.all(np.hypot(p[:, 0], p[:, 1]) < 0.041) and np.all((p[:, 2] > 0) & (p[:, 2] < 0.19))


@pytest.mark.filterwarnings("ignore:mill observer. no steady state")  # 44 ms of filling: not steady, by design
def test_smoke_resume_matches_uninterrupted(smoke, tmp_path):
    _, full = smoke
    out = tmp_path / "resume"
    _run(out, 0.045, ck=0.015)
    res = _run(out, 0.09, resume=True, ck=0.015)
    assert res["resumed_from_s"] == pytest.approx(0.045)
    assert res["steps"] == full["steps"]
    assert res["abrasion_rate_g_s"]["total"] == pytest.approx(full["abrasion_rate_g_s"]["total"], rel=1e-6)
    assert res["steady_state_s"] == pytest.approx(full["steady_state_s"])


def test_smoke_wear_profile_and_convergence(smoke):
    """wear_profile.csv: the sampled chamber wear per sphere of the clump sums to the run's rates
    (pp counted on both grains); grain_wear_convergence.csv and the circulation block exist."""
    out, summ = smoke
    with open(out / "wear_profile.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["slot"]) for r in rows] == [0, 1, 2, 3, 4]
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "slot"}
    g = 1550.0 * 1e3
    a = summ["abrasion_rate_g_s"]
    for t in ("pp", "pr", "ps"):
        assert col[f"{t}_m3_s"].sum() * g == pytest.approx(a[t], rel=1e-9), t
    assert col["share"].sum() == pytest.approx(1.0)
    assert col["segment_lo_rel"][0] == pytest.approx(-1) and col["segment_hi_rel"][-1] == pytest.approx(1)
    # the engine's exact per-sphere integrals see the same screen wear (whole mill; sampled every 5 steps)
    assert col["exact_whole_mill_ps_m3_s"].sum() * g == pytest.approx(a["ps"], rel=0.25)
    wp = summ["wear_profile"]
    assert wp["n_slots"] == 5 and sum(wp["share"]["all"]) == pytest.approx(1.0)
    with open(out / "grain_wear_convergence.csv") as fh:
        assert fh.readline().strip() == "window_s,cv_measured,zero_share_measured,cv_model"
    circ = summ["grain_wear_circulation"]
    assert circ["n_grains"] == 100 and 0 < circ["chamber_fraction"] < 1


def test_resume_refuses_a_planted_pickle_and_damaged_state(tmp_path):
    """A shared run folder must not run code: a pickle that would create a file when loaded is
    refused in one line without being loaded; truncated state files are refused naming the file."""
    import pickle

    from ricedem.scene import SceneError
    out = tmp_path / "run"
    _run(out, 0.03, ck=0.015)
    canary = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(canary), "w"))

    (out / "mill_observer_state.npz").unlink()
    (out / "mill_observer_state.pkl").write_bytes(pickle.dumps({"stats": Evil()}))
    with pytest.raises(SceneError, match=r"mill_observer_state.pkl: a pickled observer state is not loaded"):
        _run(out, 0.06, resume=True, ck=0.015)
    assert not canary.exists()
    # a truncated observer state and a truncated checkpoint: one line naming the file
    (out / "mill_observer_state.pkl").unlink()
    _run(out, 0.03, ck=0.015)
    st = out / "mill_observer_state.npz"
    st.write_bytes(st.read_bytes()[:200])
    with pytest.raises(SceneError, match=r"mill_observer_state.npz: not a readable mill observer state"):
        _run(out, 0.06, resume=True, ck=0.015)
    ck = out / "checkpoint.npz"
    ck.write_bytes(ck.read_bytes()[:300])
    with pytest.raises(SceneError, match=r"checkpoint.npz: not a readable checkpoint \(truncated"):
        _run(out, 0.06, resume=True, ck=0.015)


def test_observer_state_check_catches_an_edit(tmp_path):
    import numpy as np

    from ricedem.mill import state
    out = tmp_path / "run"
    _run(out, 0.03, ck=0.015)
    p = out / state.STATE_FILE
    with np.load(p, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    d["t"] = d["t"] + 1.0
    np.savez(p, **d)
    with pytest.raises(state.StateFileError, match="contents do not match their check"):
        state.load(p)


def test_sigkill_mid_run_then_resume_is_bit_for_bit(tmp_path):
    """`ricedem simulate` killed with SIGKILL after a checkpoint, then --resume'd, ends with the same
    files as an uninterrupted run: the particles and every statistic, bit for bit (one thread)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    sets = [a for k, v in {**SMOKE, "simulation.checkpoint_every": "0.015"}.items() for a in ("--set", f"{k}={v}")]
    base = [sys.executable, "-c", "import sys; from ricedem.cli import main; sys.exit(main())", "simulate", "vertical-mill", "--fidelity", "paper",
            "--duration", "0.075", "--threads", "1", "--no-progress", *sets]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    subprocess.run(base + ["--out", str(whole)], check=True, capture_output=True, timeout=600)
    proc = subprocess.Popen(base + ["--out", str(cut)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not (cut / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before a checkpoint could be interrupted"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (cut / "summary.json").exists()
    subprocess.run(base + ["--out", str(cut), "--resume"], check=True, capture_output=True, timeout=600)
    for name in ("particles_final.csv", "regions.csv", "grain_wear.csv", "wear_profile.csv", "porosity.csv"):
        assert (cut / name).read_bytes() == (whole / name).read_bytes(), name
    a = json.loads((whole / "summary.json").read_text())
    b = json.loads((cut / "summary.json").read_text())
    assert b["resumed_from_s"] is not None and a["abrasion_rate_g_s"] == b["abrasion_rate_g_s"]


def test_smoke_screen_pressure_map_integrates_to_the_screen_force(smoke):
    """screen_pressure.csv: the forces of all bins add up to the particle-screen normal force of
    regions.csv (contact number x mean normal force, summed over regions) to round-off."""
    out, summ = smoke
    with open(out / "screen_pressure.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8 * 6 * 16
    force = sum(float(r["mean_normal_force_N"]) for r in rows)
    with open(out / "regions.csv") as fh:
        reg = [r for r in csv.DictReader(fh) if r["contact_type"] == "ps" and r["contact_number"]]
    total = sum(float(r["contact_number"]) * float(r["mean_normal_force_N"]) for r in reg)
    assert force == pytest.approx(total, rel=1e-9) and force > 0
    area = sum(float(r["area_m2"]) for r in rows)
    assert area == pytest.approx(8 * 0.0148 * 0.080, rel=1e-9)            # the whole screen
    sp = summ["screen_pressure"]
    assert sp["total_normal_force_N"] == pytest.approx(sp["regions_total_normal_force_N"], rel=1e-9)
    assert (out / "screen_pressure.png").stat().st_size > 1000


def test_smoke_shaft_torque_and_power(smoke):
    """The grains resist the rotor: negative torque about +z for rpm > 0, positive power,
    the parts adding up to the total, power = -torque x omega."""
    _, summ = smoke
    tq, pw = summ["shaft_torque_N_m"], summ["shaft_power_W"]
    assert set(tq) == {"shaft", "screw", "ribs", "total"} and set(summ["shaft_torque_err_N_m"]) == set(tq)
    assert tq["total"] == pytest.approx(tq["shaft"] + tq["screw"] + tq["ribs"], rel=1e-9)
    assert tq["total"] < 0 < pw["total"]
    omega = summ["rpm"] * 2 * np.pi / 60
    assert pw["total"] == pytest.approx(-tq["total"] * omega, rel=1e-12)
