"""The contact sample (engine/views.contact_sample, gathered by engine/gather.py) against the
same rows built with numpy from the engine's arrays, bit for bit, on a bed of grains touching
each other, a floor and a turning mesh."""
import numpy as np

from ricedem import Simulation
from ricedem.testing import EFF, make_scene

TM = [{"name": "rice", "type": "ellipsoid", "long": 6.6e-3, "short": 2.2e-3, "n_spheres": 5}]


def _reference(st) -> dict:
    act = np.nonzero(st.povl > 0)[0]
    i, j = st.pi[act], st.pj[act]
    dvec = st.spos[j] - st.spos[i]
    dist = np.linalg.norm(dvec, axis=1)
    n = dvec / np.where(dist > 0, dist, 1.0)[:, None]
    delta = st.srad[i] + st.srad[j] - dist
    pt = st.spos[i] + n * (st.srad[i] - 0.5 * delta)[:, None]
    we = np.nonzero(st.wact == 1)[0]
    owner = np.repeat(np.arange(st.S), np.diff(st.wstart))[we]
    wall = st.wc_wall[we]
    elem = np.where(st.wall_type[wall] == 2, st.wc_elem[we] - st.tri_offset[wall], -1)
    npp, nw, bid = len(act), len(we), st.body_id
    return {"body_i": bid[np.concatenate([st.sbody[i], st.sbody[owner]])],
            "body_j": np.concatenate([bid[st.sbody[j]], np.full(nw, -1)]),
            "wall": np.concatenate([np.full(npp, -1), wall]),
            "element": np.concatenate([np.full(npp, -1), elem]),
            "sphere_i": np.concatenate([i, owner]), "sphere_j": np.concatenate([j, np.full(nw, -1)]),
            "point": np.concatenate([pt, st.wcp[we]]), "normal": np.concatenate([n, st.wnrm[we]]),
            "fn": np.concatenate([st.pfn[act], st.wfn[we]]), "vt": np.concatenate([st.pvt[act], st.wvt[we]]),
            "vn": np.concatenate([st.pvn[act], st.wvn[we]]),
            "new": np.concatenate([st.pnew[act], st.wnew[we]]).astype(bool),
            "force": np.concatenate([np.full((npp, 3), np.nan), st.wfv[we]])}


def test_contact_sample_matches_numpy_bit_for_bit():
    fac = [{"template": "rice", "material": "rice", "count": 60,
            "region": {"type": "cylinder", "center": [0, 0], "radius": 0.02, "z": [0.052, 0.07]}}]
    screw = {"type": "mesh", "name": "screw", "material": "steel",
             "builder": "ricedem.mill.geometry:build_part", "params": {"kind": "screw"},
             "motion": {"type": "rotate", "axis": [0, 0, 1], "point": [0, 0, 0], "rpm": 900.0}}
    floor = {"type": "plane", "name": "floor", "material": "steel", "point": [0, 0, 0.0], "normal": [0, 0, 1]}
    tube = {"type": "cylinder", "name": "tube", "material": "steel", "point": [0, 0, 0], "axis": [0, 0, 1],
            "radius": 0.022, "side": "inside"}
    sim = Simulation(make_scene(walls=[floor, tube, screw], templates=TM, factories=fac, dt=2e-5,
                                effects=EFF + ["wear"], extra_sim={
                                    "domain": {"min": [-0.03, -0.03, -0.005], "max": [0.03, 0.03, 0.08]}}))
    seen = set()
    for _ in range(6):
        sim.step(1500)
        c = sim.contacts()
        want = _reference(sim)
        for f, v in want.items():
            got = c.new if f == "new" else getattr(c, f)
            assert got.shape == v.shape and got.dtype.kind == v.dtype.kind, f
            assert np.array_equal(got, v, equal_nan=True), f
        seen.update(c.wall[c.wall >= 0].tolist())
        if np.any(c.body_j >= 0):
            seen.add("pair")
    assert {"pair", 0, 1, 2} <= seen             # pairs, floor, tube and the screw all sampled
