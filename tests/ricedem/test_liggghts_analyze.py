"""`ricedem analyze liggghts`: dumps written by the test itself (no LIGGGHTS needed) go through
the project's statistics; every number is checked against a hand computation."""
import csv
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from ricedem.cli import main
from ricedem.liggghts import AnalyzeError, analyze_dir, export_scene, read_dump_frames
from ricedem.liggghts import crosscheck
from ricedem.liggghts.analyze import pair_contacts, wall_contacts
from ricedem.scene import load_scene

R = 1.1e-3
DT = 1.5e-5
DELTA = 1e-5
K_H_RHO = 0.04 / 50e6 * 1550.0 * 1e3      # (K/H) * rho in g/s per (N m/s)
APOTHEM = 0.0148 / (2 * math.tan(math.pi / 8))


def _frame(step, kind, cols, rows):
    head = "ATOMS" if kind == "atoms" else "ENTRIES"
    count = "ATOMS" if kind == "atoms" else "ENTRIES"
    s = [f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF {count}\n{len(rows)}\n",
         "ITEM: BOX BOUNDS ff ff ff\n-0.022 0.022\n-0.022 0.022\n0.045 0.08\n",
         f"ITEM: {head} {' '.join(cols)}\n"]
    s += [" ".join(repr(float(x)) if not float(x).is_integer() else str(int(x)) for x in r) + "\n" for r in rows]
    return "".join(s)


def _scene_state():
    """4 grains: a pp contact (1-2) in region 1, grain 3 on a rib (region 2), grain 4 on the screen
    flat at +x (region 5); constant in time."""
    x1 = np.array([0.012, 0.0, 0.0512])
    x2 = x1 + np.array([2 * R - DELTA, 0, 0])
    x3 = np.array([0.0, 0.0125, 0.0535])
    x4 = np.array([APOTHEM - 1e-7 - (R - DELTA), 0.0, 0.0605])
    pos = np.array([x1, x2, x3, x4])
    vel = np.array([[0, 0.1, 0], [0, 0, 0], [0, 0, 0], [0, 0, -0.2]])
    om = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 10.0], [0, 0, 0]])
    atoms = [[k + 1, 1, R, 1e-6, *pos[k], *vel[k], *om[k]] for k in range(4)]
    pair = [[*x1, *x2, *vel[0], *vel[1], 1, 2, 0, -0.02, 0, 0, DELTA]]
    n3 = np.array([1.0, 0, 0])
    c3 = x3 + (R - DELTA) * n3
    c4 = x4 + (R - DELTA) * n3
    wall = [[*c3, *x3, 0, 1.5, 0, *vel[2], 1, 7, 3, *(-0.05 * n3), DELTA],
            [*c4, *x4, 0, 0, 0, *vel[3], 2, 3, 4, *(-0.04 * n3), DELTA]]
    return atoms, pair, wall


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    work = tmp_path_factory.mktemp("an")
    scene = crosscheck.write_scene(work, n=4, steps=400)
    out = work / "lig"
    meta = export_scene(load_scene(scene), out)
    atoms, pair, wall = _scene_state()
    steps = range(0, 401, meta["dump_every"])
    (out / "dump.atoms").write_text("".join(_frame(s, "atoms", meta["atom_columns"], atoms) for s in steps))
    pc = [f"c_cpp[{k}]" for k in range(1, 20)]
    wc = [f"c_cpw[{k}]" for k in range(1, 20)]
    (out / "dump.pair").write_text("".join(_frame(s, "local", pc, pair) for s in steps))
    (out / "dump.wall").write_text("".join(_frame(s, "local", wc, wall) for s in steps))
    (out / "log.liggghts").write_text("Loop time of 0.5 on 1 procs for 400 steps with 4 atoms\n")
    return out, meta


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_dump_reader_frames(tmp_path):
    p = tmp_path / "d"
    p.write_text(_frame(0, "local", ["a", "b"], []) + _frame(20, "local", ["a", "b"], [[1, 2.5], [3, 4]]))
    fr = list(read_dump_frames(p))
    assert [f[0] for f in fr] == [0, 20]
    assert fr[0][2].shape == (0, 2) and fr[1][1] == ["a", "b"]
    assert np.array_equal(fr[1][2], [[1, 2.5], [3, 4]])
    p.write_text(_frame(0, "local", ["a", "b"], [[1, 2], [3, 4]])[:-8])
    with pytest.raises(AnalyzeError, match="truncated|rows are not"):
        list(read_dump_frames(p))


def test_pair_contact_kinematics():
    x1 = np.array([0.0, 0, 0])
    x2 = np.array([2 * R - DELTA, 0, 0])
    om = np.zeros((3, 3))
    om[1] = [0, 0, 20.0]                     # grain 1 spins about z: surface moves +y at the contact
    rad = np.full(3, R)
    row = np.array([[*x1, *x2, 0, 0.3, 0, 0, 0, 0.1, 1, 2, 0, -0.02, 0.001, 0, DELTA]])
    c = pair_contacts(row, om, rad)
    a = R - DELTA / 2
    assert c["fn"][0] == pytest.approx(0.02)
    assert c["point"][0] == pytest.approx([a, 0, 0])
    assert c["vt"][0] == pytest.approx(math.hypot(0.3 + 20 * a, 0.1))
    assert c["vn"][0] == pytest.approx(0.0, abs=1e-15)
    assert list(c["body_i"]) == [0] and list(c["body_j"]) == [1] and list(c["wall"]) == [-1]


def test_wall_contact_point_conventions():
    x = np.array([0.0, 0, 0])
    n = np.array([0, 0, -1.0])
    cs = x + (R - DELTA) * n
    om = np.zeros((2, 3))
    om[1] = [5.0, 0, 0]
    rad = np.full(2, R)
    row = np.array([[*cs, *x, 0.2, 0, 0, 0, 0, -0.3, 4, 0, 1, 0, 0, 0.07, DELTA]])
    c = wall_contacts(row, om, [0, 1, 2, 3, 9], rad, "ricedem")
    a = R - DELTA / 2
    assert c["point"][0] == pytest.approx([0, 0, -a])
    assert c["fn"][0] == pytest.approx(0.07) and c["wall"][0] == 9 and c["body_j"][0] == -1
    # w x r = 5 ex x (-a ez) = 5 a ey;  v_rel = (-0.2, 5a, -0.3)
    assert c["vt"][0] == pytest.approx(math.hypot(0.2, 5 * a)) and c["vn"][0] == pytest.approx(0.3)
    s = wall_contacts(row, om, [0, 1, 2, 3, 9], rad, "surface")
    assert s["point"][0] == pytest.approx(cs)
    assert s["vt"][0] == pytest.approx(math.hypot(0.2, 5 * (R - DELTA)))
    with pytest.raises(AnalyzeError, match="mesh index"):
        wall_contacts(row, om, [0, 1], rad, "surface")


def test_analyze_tables_match_hand_computation(run_dir, tmp_path):
    out, meta = run_dir
    res = tmp_path / "res"
    s = analyze_dir(out, res, contact_point="surface")
    a = R - DELTA                                     # arm to LIGGGHTS' point on the wall
    pp = 2 * 0.02 * 0.1 * K_H_RHO                     # pp counted on both grains
    pr = 0.05 * abs(10 * a - 1.5) * K_H_RHO
    ps = 0.04 * 0.2 * K_H_RHO
    ab = s["abrasion_rate_g_s"]
    assert ab["pp"] == pytest.approx(pp, rel=1e-9)
    assert ab["pr"] == pytest.approx(pr, rel=1e-9)
    assert ab["ps"] == pytest.approx(ps, rel=1e-9)
    assert ab["total"] == pytest.approx(pp + pr + ps, rel=1e-9)
    assert s["engine"] == "liggghts" and s["format_version"] == 1 and s["ricemill_version"]
    assert s["steps"] == 400 and s["dt"] == DT and s["n_particles"] == 4 and s["wall_s"] == 0.5
    assert s["particle_steps_per_s"] == pytest.approx(4 * 400 / 0.5)
    assert s["steady_state_reached"] is True and s["steady_state_s"] == 0.0
    rows = {(int(r["region"]), r["contact_type"]): r for r in _rows(res / "regions.csv")}
    assert len(rows) == 24
    assert float(rows[(1, "pp")]["contact_number"]) == 1.0
    assert float(rows[(1, "pp")]["mean_normal_force_N"]) == pytest.approx(0.02)
    assert float(rows[(1, "pp")]["mean_sliding_distance_m"]) == pytest.approx(0.1 * DT)
    assert float(rows[(2, "pr")]["contact_number"]) == 1.0
    assert float(rows[(5, "ps")]["abrasion_rate_g_s"]) == pytest.approx(ps)
    assert rows[(3, "pp")]["mean_normal_force_N"] == ""          # no contact there: empty cell
    por = [float(r["porosity"]) for r in _rows(res / "porosity.csv")]
    vp = 4 / 3 * math.pi * R ** 3
    counts = [2, 1, 0, 0, 1, 0, 0, 0]
    vols = meta["statistics"]["region_volume_m3"]
    assert por == pytest.approx([(v - n * vp) / v for v, n in zip(vols, counts)])
    ts = _rows(res / "timeseries.csv")
    assert len(ts) == 21 and float(ts[0]["n_contacts"]) == 3
    assert float(ts[5]["mean_speed_m_s"]) == pytest.approx((0.1 + 0.2) / 4)
    pdf = np.array([[float(r["v_m_s"]), float(r["density"])] for r in _rows(res / "velocity_pdf.csv")])
    assert np.sum(pdf[:, 1]) * (pdf[1, 0] - pdf[0, 0]) == pytest.approx(1.0)
    final = _rows(res / "particles_final.csv")
    assert [int(r["id"]) for r in final] == [0, 1, 2, 3] and float(final[2]["wz"]) == 10.0
    gw = _rows(res / "grain_wear.csv")
    assert sum(float(r["volume_rate_m3_s"]) for r in gw) * 1550e3 == pytest.approx(pp + pr + ps)
    assert json.loads((res / "summary.json").read_text())["abrasion_rate_g_s"] == s["abrasion_rate_g_s"]


def test_screen_contact_from_the_chamber_counts_with_either_point(run_dir, tmp_path):
    """With ricedem's point (half the overlap beyond the wall) the screen contact 0.1 um inside the
    flat lies 5 um outside the octagon; the region test moves it half a grain radius back into
    its grain (as the mill observer does), so it is a ps contact of region 5 with either point."""
    out, _ = run_dir
    from ricedem.stats import Regions
    reg = Regions(z0=0.05, dz=0.0025, n=8, apothem=APOTHEM, sides=8)
    assert reg.index(np.array([[APOTHEM - 1e-7 + DELTA / 2, 0, 0.0605]]))[0] == -1
    for point in ("ricedem", "surface"):
        s = analyze_dir(out, tmp_path / point, contact_point=point)
        assert s["contact_point"] == point
        assert s["abrasion_rate_g_s"]["pp"] == pytest.approx(2 * 0.02 * 0.1 * K_H_RHO)
        assert s["abrasion_rate_g_s"]["ps"] == pytest.approx(0.04 * 0.2 * K_H_RHO, rel=1e-9)


def test_errors_name_file_and_fix(run_dir, tmp_path):
    out, _ = run_dir
    with pytest.raises(AnalyzeError, match="ricemill_export.json: missing"):
        analyze_dir(tmp_path)
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in ("ricemill_export.json", "dump.atoms", "dump.pair"):
        (bad / f).write_text((out / f).read_text())
    with pytest.raises(AnalyzeError, match=r"dump\.wall: missing; run the deck first.*mpirun"):
        analyze_dir(bad)
    txt = (out / "dump.pair").read_text().replace("TIMESTEP\n20\n", "TIMESTEP\n21\n", 1)
    (bad / "dump.pair").write_text(txt)
    (bad / "dump.wall").write_text((out / "dump.wall").read_text())
    with pytest.raises(AnalyzeError, match="step 21 where dump.atoms has step 20"):
        analyze_dir(bad)
    r = CliRunner().invoke(main, ["analyze", "liggghts", str(bad)])
    assert r.exit_code == 2 and "step 21" in r.output and "Traceback" not in r.output


def test_cli_analyze(run_dir, tmp_path):
    out, _ = run_dir
    r = CliRunner().invoke(main, ["analyze", "liggghts", str(out), "--out", str(tmp_path / "c"),
                                  "--contact-point", "surface"])
    assert r.exit_code == 0, r.output
    for f in ("regions.csv", "porosity.csv", "velocity_pdf.csv", "timeseries.csv", "summary.json"):
        assert (tmp_path / "c" / f).exists()


def test_shaft_torque_and_power_from_the_rib_contact(run_dir, tmp_path):
    """Grain 3 presses on a rib (driven, 1400 rpm) with 0.05 N along -x at y = 12.5 mm: the rib feels
    +0.05 N x, a torque -0.0125 * 0.05 N m about +z; the shaft delivers -torque * omega. The screen
    contact (static wall) adds nothing."""
    out, _ = run_dir
    for point in ("surface", "ricedem"):
        s = analyze_dir(out, tmp_path / point, contact_point=point)
        tq = -0.0125 * 0.05
        assert s["shaft_torque_N_m"]["total"] == pytest.approx(tq, rel=1e-9)
        assert s["shaft_torque_N_m"]["ribs"] == pytest.approx(tq, rel=1e-9)
        assert s["shaft_torque_N_m"]["shaft"] == 0.0
        assert s["shaft_torque_err_N_m"]["total"] == pytest.approx(0.0, abs=1e-15)
        assert s["shaft_power_W"]["total"] == pytest.approx(-tq * 1400 * 2 * math.pi / 60, rel=1e-9)


def test_residence_from_a_scripted_trajectory(run_dir, tmp_path):
    """Grain 1 waits below region 1 for 3 dumps, is in the chamber for 10 and above it after: one
    pass of 10 dump intervals. The other grains never leave their regions: no pass."""
    out, meta = run_dir
    scripted = tmp_path / "lig"
    scripted.mkdir()
    for f in ("ricemill_export.json", "dump.pair", "dump.wall", "log.liggghts"):
        (scripted / f).write_text((out / f).read_text())
    atoms, _, _ = _scene_state()
    every = meta["dump_every"]
    frames = []
    for k, step in enumerate(range(0, 401, every)):
        a = [list(r) for r in atoms]
        a[0][6] = 0.049 if k < 3 else (0.06 if k < 13 else 0.075)      # z of grain 1
        frames.append(_frame(step, "atoms", meta["atom_columns"], a))
    (scripted / "dump.atoms").write_text("".join(frames))
    s = analyze_dir(scripted, tmp_path / "res")
    assert s["residence"]["n_passes"] == 1 and s["residence"]["n_returned_below"] == 0
    assert s["residence"]["mean_s"] == pytest.approx(10 * every * DT, rel=1e-9)
    times = _rows(tmp_path / "res" / "residence_times.csv")
    assert [float(r["residence_s"]) for r in times] == pytest.approx([10 * every * DT])


def test_compare_with_errors_rows(run_dir, tmp_path):
    """Side by side with errors: a folder against itself differs by 0 everywhere; z is the
    difference over the combined sigma (0, or nan where both errors are 0)."""
    out, _ = run_dir
    analyze_dir(out, tmp_path / "a", contact_point="surface")
    c = crosscheck.compare_with_errors(tmp_path / "a", tmp_path / "a")
    names = [r["quantity"] for r in c["totals"]]
    assert names[:6] == ["abrasion total", "abrasion pp", "abrasion pr", "abrasion ps", "shaft torque",
                         "shaft power"]
    assert all(r["rel_diff"] == 0.0 for r in c["totals"] if r["a"])
    assert len(c["regions"]) == 4 * 24
    assert {r["contact_type"] for r in c["regions"]} == {"pp", "pr", "ps"}
    assert all(r["z"] == 0.0 or math.isnan(r["z"]) for r in c["totals"] + c["regions"])


def test_torque_walls_follow_the_scene_rule_without_driven_flags(run_dir, tmp_path):
    """With no wall marked `driven`, every rotating wall drives the shaft (ricedem.scene.driven_walls),
    in the analysis as in the mill observer: the rib contact's torque is still there."""
    out, _ = run_dir
    plain = tmp_path / "lig"
    plain.mkdir()
    for f in ("dump.atoms", "dump.pair", "dump.wall", "log.liggghts"):
        (plain / f).write_text((out / f).read_text())
    meta = json.loads((out / "ricemill_export.json").read_text())
    for w in meta["walls"]:
        if w.get("motion"):
            w["motion"].pop("driven", None)
    (plain / "ricemill_export.json").write_text(json.dumps(meta))
    s = analyze_dir(plain, tmp_path / "res", contact_point="surface")
    assert s["shaft_torque_N_m"]["ribs"] == pytest.approx(-0.0125 * 0.05, rel=1e-9)
