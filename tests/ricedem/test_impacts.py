"""Impact speeds: the engine marks each contact's first step, and |vn| there is the speed at
which the surfaces met (checked on a sphere dropped on a floor and two spheres colliding)."""
import numpy as np
import pytest

from ricedem import Simulation
from ricedem.stats import ContactStatistics, Regions
from ricedem.testing import floor, make_scene, sphere

# the effect set other default tests compile too (a new flag combination costs a compilation);
# gravity stays an effect with a zero vector
EFF = ["hertz_mindlin", "coulomb_friction", "gravity", "wear"]
G0 = (0.0, 0.0, 0.0)
R = 1.1e-3


def _first_contact(sim, max_steps=2000):
    for _ in range(max_steps):
        sim.step(1)
        c = sim.contacts()
        if len(c):
            return c
    raise AssertionError("no contact")


def test_wall_impact_is_new_once_at_the_speed_of_approach():
    v0 = 2.0                                            # no gravity: |vn| stays v0 until contact
    sc = make_scene([sphere([0, 0, R + 1e-5], vel=(0, 0, -v0))], [floor()], effects=EFF, dt=1e-6, gravity=G0)
    sim = Simulation(sc)
    c = _first_contact(sim)
    assert c.new.tolist() == [True]
    # the first step of overlap: the contact force has acted for one step at most
    assert c.vn[0] == pytest.approx(v0, rel=1e-3)
    sim.step(1)
    c2 = sim.contacts()
    assert len(c2) == 1 and c2.new.tolist() == [False]


def test_pair_impact_is_new_once_at_the_relative_speed():
    v = 1.5
    sc = make_scene([sphere([-R - 2e-5, 0, 0], vel=(v, 0, 0)), sphere([R + 2e-5, 0, 0], vel=(-v, 0, 0))],
                    [], effects=EFF, dt=1e-6, gravity=G0)
    sim = Simulation(sc)
    c = _first_contact(sim)
    assert c.new.tolist() == [True] and c.vn[0] == pytest.approx(2 * v, rel=1e-3)
    sim.step(5)
    assert sim.contacts().new.tolist() == [False]


@pytest.mark.slow
def test_newness_does_not_need_a_tangential_spring():
    sc = make_scene([sphere([0, 0, R + 1e-5], vel=(0, 0, -1.0))], [floor()], effects=["hertz", "wear"],
                    dt=1e-6, gravity=(0, 0, 0))
    sim = Simulation(sc)
    assert _first_contact(sim).new.tolist() == [True]
    sim.step(3)
    assert sim.contacts().new.tolist() == [False]


def test_newness_survives_list_rebuilds_and_a_checkpoint():
    v = 1.5
    sc = make_scene([sphere([-R - 2e-5, 0, 0], vel=(v, 0, 0)), sphere([R + 2e-5, 0, 0], vel=(-v, 0, 0))],
                    [], effects=EFF, dt=1e-6, gravity=G0)
    sim = Simulation(sc)
    _first_contact(sim)
    sim.rebuild_lists()
    sim.step(1)
    assert sim.contacts().new.tolist() == [False]
    b = Simulation(sc)
    b.restore(sim.snapshot())
    b.step(1)
    assert b.contacts().new.tolist() == [False]
    old = {k: v for k, v in sim.snapshot().items() if k not in ("ptouch", "wtouch")}
    c = Simulation(sc)                      # a checkpoint from before the flags: taken from overlaps
    c.restore(old)
    c.step(1)
    assert c.contacts().new.tolist() == [False]


def test_statistics_keep_the_impact_distribution_apart():
    regions = Regions(z0=0.0, dz=1.0, n=1, apothem=1.0)
    st = ContactStatistics(regions, ["screen"], n_grains=3, dt=1e-5, breakage_speed=10.0)
    pts = np.zeros((3, 3)) + 0.5
    for k in range(4):
        # three pair contacts each sample: one new at 11 m/s, two lasting at 0.5 m/s
        st.add_sample(0.01 * k, [0, 1, 2], [1, 2, 0], [-1, -1, -1], pts, [1.0] * 3, [0.1] * 3,
                      [11.0, 0.5, 0.5], new=[True, False, False])
    res = st.result(n_blocks=2)
    assert res["n_contacts_sampled"] == 12 and res["share_above_breakage"] == pytest.approx(1 / 3)
    assert res["n_impacts_sampled"] == 4 and res["impact_share_above_breakage"] == 1.0
    assert res["impact_vn_mean_m_s"] == pytest.approx(11.0, abs=0.01)
    # Little's law: 3 contacts sliding at 0.1 m/s and 1 born per step -> each lives 3 steps and
    # slides 3 x 0.1 m/s x dt over its life
    pp = 0                                             # TYPE_NAMES order: pp, pr, ps
    assert res["lifetime_sliding_distance_m"][0, pp] == pytest.approx(3 * 0.1 * 1e-5)
    assert res["contact_lifetime_s"][0, pp] == pytest.approx(3 * 1e-5)


def test_residence_counts_passes_from_the_bottom_to_the_top():
    regions = Regions(z0=0.0, dz=1.0, n=1, apothem=1.0)
    st = ContactStatistics(regions, ["screen"], n_grains=3, dt=1e-5)
    # grain 0 enters at t=1 and leaves at the top at t=3; grain 1 enters and falls back out;
    # grain 2 starts inside (no known entry): no pass
    zs = {0: [-0.5, 0.5, 0.5, 1.5], 1: [-0.5, 0.5, -0.5, -0.5], 2: [0.5, 0.5, 1.5, 1.5]}
    for k in range(4):
        pos = np.array([[0.0, 0.0, zs[g][k]] for g in range(3)])
        st.add_sample(float(k), [0], [1], [-1], [[0, 0, 0.5]], [1.0], [0.1], [0.1], grain_pos=pos,
                      grain_ids=[0, 1, 2], new=[False])
    r = st.residence()
    assert r["n_passes"] == 1 and r["mean_s"] == 2.0 and r["n_returned_below"] == 1
    assert st.residence(t_from=3.5)["n_passes"] == 0
