"""Archard sum on a hand-computed two-grain case and the pp double count."""
import numpy as np
import pytest

from ricedem.stats import (ContactStatistics, Regions, archard_volume, contact_wear_rate,
                           grain_wear_rate, PP, PR)

WALLS = ["shaft", "ribs", "screw", "screen", "hopper"]
REG = Regions(z0=0.05, dz=0.01, n=8, apothem=0.0178)
DT = 1.5e-5


def two_grain_sample():
    # contact 0: grain 0 - grain 1, Fn = 2 N, |vt| = 0.5 m/s, region 1
    # contact 1: grain 0 - rib (wall 1), Fn = 1 N, |vt| = 2 m/s, region 1
    # contact 2: grain 1 - screen (wall 3), Fn = 0.5 N, |vt| = 1 m/s, region 3
    # contact 3: grain 1 - hopper (wall 4), not a chamber contact type
    return dict(
        body_i=np.array([0, 0, 1, 1]), body_j=np.array([1, -1, -1, -1]),
        wall=np.array([-1, 1, 3, 4]),
        point=np.array([[0.012, 0, 0.051], [0.0139, 0, 0.055], [0.0175, 0, 0.075], [0.03, 0, 0.02]]),
        fn=np.array([2.0, 1.0, 0.5, 3.0]), vt=np.array([0.5, -2.0, 1.0, 1.0]),
        vn=np.array([0.1, 0.3, 0.2, 11.0]),
    )


def test_archard_volume_formula():
    # V = K Fn ds / H = 0.04 * 2 N * 1e-3 m / 50e6 Pa = 1.6e-12 m3
    assert archard_volume(2.0, 1e-3) == pytest.approx(1.6e-12, rel=1e-12)
    assert archard_volume(-1.0, 1e-3) == 0.0          # tensile damping spike: no wear
    assert archard_volume(2.0, -1e-3) == pytest.approx(1.6e-12)


def test_pp_counted_twice():
    r = contact_wear_rate(np.array([2.0, 2.0]), np.array([0.5, 0.5]), np.array([PP, PR]))
    assert r[0] == pytest.approx(2 * r[1])
    assert r[1] == pytest.approx(0.04 * 2.0 * 0.5 / 50e6)


def test_grain_wear_sums_to_total():
    s = two_grain_sample()
    g = grain_wear_rate(3, s["body_i"][:3], s["body_j"][:3], s["fn"][:3], s["vt"][:3])
    # hand: grain 0 = 8e-10 (pp) + 1.6e-9 (rib); grain 1 = 8e-10 (pp) + 4e-10 (screen)
    assert g == pytest.approx([2.4e-9, 1.2e-9, 0.0], rel=1e-12)
    ctype = np.array([PP, PR, 2])
    assert g.sum() == pytest.approx(contact_wear_rate(s["fn"][:3], s["vt"][:3], ctype).sum())


def test_two_grain_statistics_hand_computed():
    st = ContactStatistics(REG, WALLS, n_grains=2, dt=DT)
    s = two_grain_sample()
    st.add_sample(0.0, **s)
    st.add_sample(DT * 10, **s)
    res = st.result(n_blocks=2)
    g = 1550.0 * 1e3  # m3/s -> g/s
    pp = 2 * 0.04 * 2.0 * 0.5 / 50e6 * g      # 2.48e-3 g/s (doubled)
    pr = 0.04 * 1.0 * 2.0 / 50e6 * g          # 2.48e-3 g/s
    ps = 0.04 * 0.5 * 1.0 / 50e6 * g          # 6.2e-4 g/s
    assert pp == pytest.approx(2.48e-3) and ps == pytest.approx(6.2e-4)
    assert res["by_type_g_s"]["pp"] == pytest.approx(pp, rel=1e-12)
    assert res["by_type_g_s"]["pr"] == pytest.approx(pr, rel=1e-12)
    assert res["by_type_g_s"]["ps"] == pytest.approx(ps, rel=1e-12)
    assert res["total_g_s"] == pytest.approx(pp + pr + ps, rel=1e-12)
    # identical samples: zero spread
    assert res["total_g_s_err"] == pytest.approx(0.0, abs=1e-15)
    # per region: region 1 has pp+pr, region 3 has ps
    assert res["per_region_g_s"] == pytest.approx([pp + pr, 0, ps, 0, 0, 0, 0, 0], rel=1e-12)
    # contact numbers, mean force, sliding distance per step
    assert res["contact_number"][0].tolist() == [1, 1, 0]
    assert res["contact_number"][2].tolist() == [0, 0, 1]
    assert res["mean_normal_force_N"][0, 0] == pytest.approx(2.0)
    assert res["mean_sliding_distance_m"][0, 1] == pytest.approx(2.0 * DT)
    assert np.isnan(res["mean_normal_force_N"][5, 0])      # no contact there
    # hopper contact (other) is outside the chamber statistics but in the whole-mill view
    assert res["whole_mill_g_s"]["other"] == pytest.approx(0.04 * 3.0 / 50e6 * g)
    # grains: sum equals the chamber total
    gw = res["grain_volume_rate_m3_s"]
    assert gw == pytest.approx([2.4e-9, 1.2e-9], rel=1e-12)
    assert gw.sum() * g == pytest.approx(res["total_g_s"], rel=1e-12)
    # the 11 m/s hopper contact is outside the chamber; no chamber contact above 10 m/s
    assert res["share_above_breakage"] == 0.0
    assert res["n_contacts_sampled"] == 6


def test_time_average_over_varying_samples():
    st = ContactStatistics(REG, WALLS, n_grains=2, dt=DT)
    s = two_grain_sample()
    for f in (1.0, 3.0):          # force scaled: rates 1x and 3x -> mean 2x
        st.add_sample(0.0, **{**s, "fn": s["fn"] * f})
    res = st.result(n_blocks=2)
    pr = 0.04 * 1.0 * 2.0 / 50e6 * 1550e3
    assert res["by_type_g_s"]["pr"] == pytest.approx(2 * pr)
    # two blocks with values pr and 3pr: stderr = std([1,3]pr, ddof=1)/sqrt(2) = pr
    assert res["by_type_g_s_err"]["pr"] == pytest.approx(pr)


def test_inconsistent_sample_refused():
    st = ContactStatistics(REG, WALLS, n_grains=2, dt=DT)
    s = two_grain_sample()
    s["vt"] = s["vt"][:2]
    with pytest.raises(ValueError, match="vt"):
        st.add_sample(0.0, **s)
    with pytest.raises(ValueError, match="no samples"):
        st.result()


def test_porosity_eq6_through_accumulator():
    vr = np.full(8, 5.0e-6)       # 5 cm3 per region
    vp = 16.72e-9                 # one grain
    st = ContactStatistics(REG, WALLS, n_grains=2, dt=DT, region_volume=vr, particle_volume=vp)
    s = two_grain_sample()
    pos = np.array([[0.012, 0, 0.052], [0.012, 0, 0.053]])   # both in region 1
    st.add_sample(0.0, **s, grain_pos=pos)
    st.add_sample(0.1, **s, grain_pos=pos[:1])
    res = st.result(n_blocks=2)
    assert res["grains_per_region"][0] == pytest.approx(1.5)
    assert res["porosity"][0] == pytest.approx((5e-6 - 1.5 * vp) / 5e-6)
    assert res["porosity"][1] == pytest.approx(1.0)


def test_window_starts_at_chunk_boundary_and_state_round_trip():
    st = ContactStatistics(REG, WALLS, n_grains=2, dt=DT)
    st.chunk_samples = 4
    s = two_grain_sample()
    for i in range(12):                       # forces x1 for t < 0.4, x3 after
        f = 1.0 if i < 4 else 3.0
        st.add_sample(0.1 * i, **{**s, "fn": s["fn"] * f})
    pr = 0.04 * 1.0 * 2.0 / 50e6 * 1550e3
    res = st.result(n_blocks=2, t_from=0.35)  # first chunk boundary at or after: t = 0.4
    assert res["t_first"] == pytest.approx(0.4)
    assert res["n_samples"] == 8
    assert res["by_type_g_s"]["pr"] == pytest.approx(3 * pr)
    assert res["grain_volume_rate_m3_s"][0] == pytest.approx(3 * 2.4e-9)
    # a restarted accumulator continues from the saved state
    st2 = ContactStatistics(REG, WALLS, n_grains=2, dt=DT)
    st2.load_state_dict(st.state_dict())
    st2.add_sample(1.2, **{**s, "fn": s["fn"] * 3.0})
    res2 = st2.result(n_blocks=3, t_from=0.35)
    assert res2["n_samples"] == 9
    assert res2["by_type_g_s"]["pr"] == pytest.approx(3 * pr)
    with pytest.raises(ValueError, match="averaging window"):
        st.result(t_from=5.0)


def test_screen_contacts_sorted_by_the_particle_side():
    """A screen contact's point lies on the screen itself; the normal (from
    the particle into the wall) decides whether the grain is in the chamber
    (counted) or in the hopper annulus outside it (not counted)."""
    ap = 0.0178
    reg = Regions(z0=0.05, dz=0.01, n=8, apothem=ap, sides=8)
    st = ContactStatistics(reg, WALLS, n_grains=2, dt=DT)
    on_screen = np.array([[ap, 0.0, 0.075], [ap, 0.0, 0.075]])
    st.add_sample(0.0, body_i=np.array([0, 1]), body_j=np.array([-1, -1]), wall=np.array([3, 3]),
                  point=on_screen, fn=np.array([1.0, 1.0]), vt=np.array([1.0, 1.0]),
                  vn=np.array([0.1, 0.1]),
                  normal=np.array([[1.0, 0, 0], [-1.0, 0, 0]]))   # grain 0 inside, grain 1 outside
    res = st.result(n_blocks=1)
    assert res["contact_number"][2].tolist() == [0, 0, 1]
    assert res["by_type_g_s"]["ps"] == pytest.approx(0.04 * 1.0 * 1.0 / 50e6 * 1550e3)
    assert res["grain_volume_rate_m3_s"].tolist() == pytest.approx([0.04 / 50e6, 0.0])


def test_mesh_wear_charges_sampled_triangle_contacts_only():
    from types import SimpleNamespace

    from ricedem.stats.archard import MeshWear
    sim = SimpleNamespace(T=5, tri_wear=np.zeros(5), tri_offset=np.array([0, 0, 3, 5]), dt=1e-5)
    # contacts: pair (wall -1), analytic wall 0 (element -1), triangle 1 of wall 2, triangle 1 twice
    c = SimpleNamespace(wall=np.array([-1, 0, 2, 1, 1]), element=np.array([-1, -1, 1, 1, 1]),
                        fn=np.array([9.0, 9.0, 2.0, 1.0, 3.0]), vt=np.array([9.0, 9.0, 0.5, 2.0, 1.0]))
    MeshWear(sample_every=20).on_sample(sim, c)
    w = 20 * 1e-5
    assert np.allclose(sim.tri_wear, [0, (1.0 * 2.0 + 3.0 * 1.0) * w, 0, 0, 2.0 * 0.5 * w], rtol=1e-14)
    MeshWear(20).on_sample(sim, None)                  # no "wear" effect: nothing sampled
