"""The contact statistics' one-pass sample (stats/samplesums.py) against the same sums formed
with numpy over whole arrays (bincount, histogram, cross products): the definitions of
stats/accumulate.py, written out here independently of the kernel."""
import numpy as np
import pytest

from ricedem.stats import ContactStatistics, Regions
from ricedem.stats.contacts import N_TYPES, OTHER, PP, PS, wall_types
from ricedem.stats.pressure import ScreenMap
from ricedem.stats.velocity import hist_bin

APOTHEM = 17.865e-3
PARTS = ["shaft", "ribs", "screen", "hopper", "screw"]


def _sample(rng, n=4000, n_grains=300, n_slots=5):
    wall_c = rng.random(n) < 0.4
    body_i = rng.integers(0, n_grains, n)
    body_j = np.where(wall_c, -1, rng.integers(0, n_grains, n))
    wall = np.where(wall_c, rng.integers(0, len(PARTS), n), -1)
    r = rng.uniform(0, 1.3 * APOTHEM, n)
    a = rng.uniform(0, 2 * np.pi, n)
    point = np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(0.04, 0.14, n)])
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    fn = rng.normal(0.5, 0.6, n)                              # some negative: clipped to zero
    vt = rng.normal(0.0, 0.3, n)
    vn = rng.exponential(2.0, n) * np.sign(rng.normal(size=n))
    vn[:5] = [0.0, 0.01, 11.99, 12.0, np.nan]                 # histogram edges, overflow, NaN
    vn[5:15] = np.linspace(0, 12, 1201)[rng.integers(0, 1201, 10)]   # exactly on bin edges
    new = rng.random(n) < 0.2
    force = rng.normal(size=(n, 3))
    force[~wall_c] = np.nan                                   # as the engine's sample: walls only
    slot_i = rng.integers(-1, n_slots + 1, n)
    slot_j = np.where(wall_c, -1, rng.integers(-1, n_slots + 1, n))
    return dict(body_i=body_i, body_j=body_j, wall=wall, point=point, fn=fn, vt=vt, vn=vn,
                normal=normal, new=new, force=force, slot_i=slot_i, slot_j=slot_j)


def _stats(n_grains=300, n_slots=5, dt=1e-5):
    reg = Regions(z0=0.05, dz=0.01, n=8, apothem=APOTHEM, sides=8, rotation=0.1)
    screen = ScreenMap(sides=8, apothem=APOTHEM, rotation=0.1, z0=0.05, z1=0.13, per_face=6, n_z=16)
    return ContactStatistics(reg, PARTS, n_grains, dt, n_slots=n_slots, screen_map=screen,
                             torque_parts={"shaft": [0], "ribs": [1, 4]},
                             torque_axis=((0.001, -0.002, 0.0), (0.0, 0.0, 1.0)))


def _reference(cs, s):
    """The per-sample sums from whole-array numpy operations."""
    nr, size = cs.regions.n, cs.regions.n * N_TYPES
    tw = wall_types(PARTS)
    ctype = np.where(s["body_j"] >= 0, PP, tw[np.maximum(s["wall"], 0)])
    fn = np.clip(s["fn"], 0.0, None)
    vt = np.abs(s["vt"])
    where = s["point"] - np.where((s["body_j"] < 0)[:, None], s["normal"] * cs.wall_shift, 0.0)
    reg = cs.regions.index(where)
    rate = cs.k * fn * vt / cs.h
    wr = np.where(ctype == PP, 2.0, 1.0) * rate
    inc = (reg >= 0) & (ctype != OTHER)
    key = reg[inc] * N_TYPES + ctype[inc]

    def per(w):
        return np.bincount(key, weights=w, minlength=size).reshape(nr, N_TYPES)
    v = np.abs(s["vn"][inc])
    vi = np.abs(s["vn"][inc & s["new"]])
    edges = cs.pdf.edges
    out = {"count": per(np.ones(inc.sum())), "fn": per(fn[inc]), "ds": per(vt[inc] * cs.dt),
           "wear": per(wr[inc]), "new": per(s["new"][inc].astype(float)),
           "wear_all": np.bincount(ctype, weights=wr, minlength=N_TYPES + 1),
           "pdf": np.histogram(v[v < edges[-1]], bins=edges)[0], "pdf_n": v.size,
           "pdf_above": int(np.count_nonzero(v > 10.0)), "pdf_over": int(np.count_nonzero(v >= 12.0)),
           "imp": np.histogram(vi[vi < edges[-1]], bins=edges)[0], "imp_n": vi.size}
    g = np.bincount(s["body_i"][inc], weights=rate[inc], minlength=cs.n_grains)
    pp = inc & (s["body_j"] >= 0)
    out["grain"] = g + np.bincount(s["body_j"][pp], weights=rate[pp], minlength=cs.n_grains)
    p0, ax = np.array([0.001, -0.002, 0.0]), np.array([0.0, 0.0, 1.0])
    tq = [np.sum(np.cross(s["point"][m] - p0, -s["force"][m]) @ ax)
          for m in (np.isin(s["wall"], [0]), np.isin(s["wall"], [1, 4]))]
    out["torque"] = tq + [sum(tq)]
    ps = inc & (ctype == PS)
    b = cs.screen_map.bins(s["point"][ps])
    ok = b >= 0
    out["screen"] = np.bincount(b[ok], weights=fn[ps][ok], minlength=8 * 6 * 16).reshape(48, 16)
    ns = cs.n_slots
    oki = inc & (s["slot_i"] >= 0) & (s["slot_i"] < ns)
    okj = pp & (s["slot_j"] >= 0) & (s["slot_j"] < ns)
    out["profile"] = (np.bincount(s["slot_i"][oki] * N_TYPES + ctype[oki], weights=rate[oki],
                                  minlength=ns * N_TYPES)
                      + np.bincount(s["slot_j"][okj] * N_TYPES + ctype[okj], weights=rate[okj],
                                    minlength=ns * N_TYPES)).reshape(ns, N_TYPES)
    return out


def test_one_pass_sample_gives_the_sums_of_the_whole_array_definitions():
    rng = np.random.default_rng(7)
    s = _sample(rng)
    cs = _stats()
    cs.add_sample(0.0, **s)
    ref = _reference(cs, s)
    got = cs.state_dict()
    for name, k in (("count", "_count"), ("fn", "_fn"), ("ds", "_ds"), ("wear", "_wear"),
                    ("new", "_new"), ("wear_all", "_wear_all")):
        np.testing.assert_array_equal(got[k][0], ref[name], err_msg=name)   # same order: bitwise
    op = got["_open"]
    np.testing.assert_array_equal(op["pdf_counts"], ref["pdf"])
    np.testing.assert_array_equal(op["impact_counts"], ref["imp"])
    assert (op["pdf_n"], op["pdf_above"], op["pdf_overflow"]) == (ref["pdf_n"], ref["pdf_above"], ref["pdf_over"])
    assert op["impact_n"] == ref["imp_n"] and op["impact_known"]
    np.testing.assert_array_equal(op["grain"], ref["grain"])
    np.testing.assert_array_equal(op["screen"], ref["screen"])
    np.testing.assert_array_equal(op["profile"], ref["profile"])
    # the torque is summed in contact order, numpy's np.sum pairwise: equal to round-off
    np.testing.assert_allclose(got["_torque"][0], ref["torque"], rtol=1e-12, atol=1e-15)
    assert ref["count"].sum() > 1000 and ref["screen"].sum() > 0 and ref["profile"].sum() > 0


def test_samples_without_normals_new_flags_slots_or_forces():
    rng = np.random.default_rng(3)
    s = _sample(rng, n=500)
    cs = _stats(n_slots=0)
    cs.add_sample(0.0, s["body_i"], s["body_j"], s["wall"], s["point"], s["fn"], s["vt"], s["vn"])
    st = cs.state_dict()
    assert np.isnan(st["_new"][0]).all() and st["_torque"] == []
    assert not st["_open"]["impact_known"]
    s2 = dict(s, normal=np.zeros_like(s["normal"]), new=np.zeros(500, bool))
    ref = _reference(cs, s2)           # no normal: the contact point itself is tested
    np.testing.assert_array_equal(st["_count"][0], ref["count"])
    np.testing.assert_array_equal(st["_wear"][0], ref["wear"])


def test_an_empty_sample_adds_zeros():
    cs = _stats()
    e = np.zeros(0)
    cs.add_sample(0.0, e.astype(int), e.astype(int), e.astype(int), np.zeros((0, 3)), e, e, e)
    st = cs.state_dict()
    assert st["_count"][0].sum() == 0 and st["_open"]["pdf_n"] == 0


def test_hist_bin_is_numpys_bin_on_and_between_the_edges():
    edges = np.linspace(0.0, 12.0, 1201)
    rng = np.random.default_rng(1)
    v = np.concatenate([edges[:-1], np.nextafter(edges[1:], 0), rng.uniform(0, 12, 5000)])
    want = np.searchsorted(edges, v, side="right") - 1
    assert [hist_bin(x, edges, 1200 / 12.0) for x in v] == want.tolist()


def test_bad_contacts_are_refused_before_anything_is_added():
    cs = _stats()
    pts = np.zeros((2, 3))
    one = np.ones(2)
    with pytest.raises(ValueError, match=r"classify: wall index out of range \[0, 5\) for a contact "
                                         r"without a grain partner \(got -1..-1\)"):
        cs.add_sample(0.0, [0, 1], [-1, 2], [-1, -1], pts, one, one, one)
    with pytest.raises(ValueError, match="ContactStatistics.add_sample: grain index >= n_grains=300"):
        cs.add_sample(0.0, [0, 300], [1, 2], [-1, -1], pts, one, one, one)
    with pytest.raises(ValueError, match=r"ContactStatistics.add_sample: a contact's first grain \(body_i\) is negative"):
        cs.add_sample(0.0, [0, -1], [1, 2], [-1, -1], pts, one, one, one)
    st = cs.state_dict()
    assert st["t"] == [] and st["_count"] == [] and st["_open"] is None
    assert cs.pdf.n == 0 and cs.pdf.counts.sum() == 0


def test_screen_bins_are_the_unrolled_faces_strips_and_bands():
    """ScreenMap.bins against its definition over whole arrays: the face of the largest
    projection, the strip along it (clipped to the end strips), the height band."""
    m = ScreenMap(sides=8, apothem=APOTHEM, rotation=0.3, z0=0.05, z1=0.13, per_face=6, n_z=16,
                  center=(0.001, -0.002))
    rng = np.random.default_rng(5)
    p = np.column_stack([rng.uniform(-0.03, 0.03, 20000), rng.uniform(-0.03, 0.03, 20000),
                         rng.uniform(0.04, 0.14, 20000)])
    x, y = p[:, 0] - 0.001, p[:, 1] + 0.002
    ang = 0.3 + 2 * np.pi * np.arange(8) / 8
    face = np.argmax(np.outer(x, np.cos(ang)) + np.outer(y, np.sin(ang)), axis=1)
    a = ang[face]
    u = -x * np.sin(a) + y * np.cos(a) + 0.5 * m.side
    strip = np.clip(np.floor(u / m.side * 6), 0, 5).astype(int)
    band = np.floor((p[:, 2] - 0.05) / 0.08 * 16 + 1e-9).astype(int)
    want = np.where((band >= 0) & (band < 16), (face * 6 + strip) * 16 + band, -1)
    got = m.bins(p)
    np.testing.assert_array_equal(got, want)
    assert (got == -1).any() and len(np.unique(got)) == 8 * 6 * 16 + 1


def _passes_reference(reg, samples):
    """The residence rule over whole arrays: zones, entries, passes and returns per sample."""
    zone = np.full(50, -2, np.int8)
    since = np.full(50, np.nan)
    passes, returns, presence = [], [], np.zeros(50)
    for t, gid, pos in samples:
        greg = reg.index(pos)
        z = pos[:, 2]
        zn = np.where(greg >= 0, 1, np.where(z < reg.z0, 0, np.where(z >= reg.z0 + reg.n * reg.dz, 2, -1)))
        presence += np.bincount(gid[greg >= 0], minlength=50)
        prev = zone[gid]
        entered = (prev == 0) & (zn == 1)
        since[gid[entered]] = t
        done = (prev == 1) & (zn == 2) & np.isfinite(since[gid])
        passes += [(t, t - since[g]) for g in gid[done]]
        back = (prev == 1) & (zn == 0)
        returns += [t] * int(back.sum())
        since[gid[done | back]] = np.nan
        zone[gid] = np.where(zn == -1, prev, zn)
    return passes, returns, presence


def test_grain_zones_give_the_passes_returns_and_presence_of_the_residence_rule():
    rng = np.random.default_rng(11)
    cs = _stats(n_grains=50)
    reg = cs.regions
    samples = []
    for k in range(210):                               # 4 chunks of 50 samples and an open one
        gid = rng.permutation(50)[:40]                  # not every grain seen in every sample
        r = np.where(rng.random(40) < 0.8, rng.uniform(0, 0.9, 40), 1.5) * APOTHEM   # some beside the chamber
        a = rng.uniform(0, 2 * np.pi, 40)
        z = rng.choice([0.03, 0.07, 0.1, 0.15], 40)      # below, in, in, above
        samples.append((1e-3 * k, gid, np.column_stack([r * np.cos(a), r * np.sin(a), z])))
    e = np.zeros(0)
    for t, gid, pos in samples:
        cs.add_sample(t, e.astype(int), e.astype(int), e.astype(int), np.zeros((0, 3)), e, e, e,
                      grain_pos=pos, grain_ids=gid)
    passes, returns, presence = _passes_reference(reg, samples)
    st = cs.state_dict()
    got = st["_residence"]
    assert len(passes) > 20 and len(returns) > 20
    np.testing.assert_array_equal(got["passes"], np.array(passes).reshape(-1, 2))
    np.testing.assert_array_equal(got["returns"], returns)
    np.testing.assert_array_equal(st["_open"]["presence"] + sum(c["presence"] for c in st["_chunks"]), presence)
    np.testing.assert_array_equal(st["_grains_in"][5], reg.counts(reg.index(samples[5][2])))


def test_grain_ids_outside_the_grains_are_refused():
    cs = _stats(n_grains=50)
    e = np.zeros(0)
    one = np.ones(1)
    with pytest.raises(ValueError, match=r"ContactStatistics.add_sample: grain id outside 0..49"):
        cs.add_sample(0.0, [0], [1], [-1], np.zeros((1, 3)), one, one, one,
                      grain_pos=np.zeros((2, 3)), grain_ids=np.array([3, 50]))
    with pytest.raises(ValueError, match=r"grain_pos must have shape \(n, 3\), got \(3, 2\)"):
        cs.add_sample(0.0, [0], [1], [-1], np.zeros((1, 3)), one, one, one, grain_pos=np.zeros((3, 2)))
    st = cs.state_dict()
    assert st["t"] == [] and st["_count"] == [] and cs.pdf.n == 0 and st["_open"] is None


def test_a_saved_state_that_does_not_fit_is_refused_before_anything_is_taken():
    """Another pdf_bins or grain count: the one-pass sums would index the saved arrays past
    their ends."""
    s = _sample(np.random.default_rng(4), n=300, n_grains=300)
    cs = _stats()
    cs.add_sample(0.0, **s)
    saved = cs.state_dict()
    other = ContactStatistics(cs.regions, PARTS, 300, 1e-5, n_slots=5, screen_map=cs.screen_map,
                              pdf_bins=10, torque_parts={"shaft": [0]}, torque_axis=((0, 0, 0), (0, 0, 1)))
    with pytest.raises(ValueError, match=r"ContactStatistics: the saved pdf_counts has shape \(1200,\), "
                                         r"these statistics need \(10,\)"):
        other.load_state_dict(saved)
    assert other.state_dict()["t"] == [] and len(other.pdf.counts) == 10
    fewer = _stats(n_grains=200)
    with pytest.raises(ValueError, match=r"the saved grain has shape \(300,\), these statistics need \(200,\)"):
        fewer.load_state_dict(saved)
    same = _stats()
    same.load_state_dict(saved)                          # a fitting state still loads
    assert same.state_dict()["t"] == [0.0]


def test_torque_parts_need_a_point_and_direction_of_three_values():
    with pytest.raises(ValueError, match=r"ContactStatistics: torque_axis must be \(point, unit direction\)"):
        ContactStatistics(Regions(z0=0.0), PARTS, 1, 1e-5, torque_parts={"shaft": [0]},
                          torque_axis=((0.0, 0.0), (0.0, 0.0, 1.0)))


@pytest.mark.parametrize("name", ["new", "slot_i", "slot_j", "force", "normal"])
def test_an_optional_column_of_the_wrong_length_is_refused(name):
    """Not silently dropped: a profile, torque or impact column that does not match the sample."""
    s = _sample(np.random.default_rng(2), n=50)
    s[name] = s[name][:49]
    cs = _stats()
    with pytest.raises(ValueError, match=rf"ContactStatistics.add_sample: {name} has 49 rows, fn has 50"):
        cs.add_sample(0.0, **s)
    assert cs.state_dict()["t"] == []
