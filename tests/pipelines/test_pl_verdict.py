"""The rules on generated cases whose answer is known."""
from pathlib import Path

import numpy as np
import pytest

from pipelines import evidence as E
from pipelines import synthetic as S
from pipelines import verdict as V

DOCS = Path(__file__).resolve().parents[2] / "docs" / "verdict.md"


def judge(before, after, dem=None, failed=None, n_boot=400):
    ev, _ = E.size_evidence(E.SizeInputs(np.asarray(before), np.asarray(after), None, n_boot, 0))
    return V.decide(ev, images_failed=failed, dem=dem)


def gentle():
    return {"available": True, "impact_share": E.Estimate(0.0, 0.0, 2e-5)}


@pytest.fixture(scope="module")
def before():
    return S.whole_kernels(400, seed=0)["major_mm"].to_numpy()


@pytest.fixture(scope="module")
def table():
    return S.whole_kernels(400, seed=0)


def test_abrasion_only_shift(table):
    v = judge(table["major_mm"], S.abraded(table, 0.4)["major_mm"], gentle())
    assert v.dominant_mechanism == "abrasion"
    fired = {r.id for r in v.rules if r.fired}
    assert {"A1-shift", "A2-no-fragments", "A5-gentle-contacts"} <= fired
    assert not fired & {"F1-excess-fragments", "F2-second-mode", "F3-broadening"}
    assert v.basis == "photos and DEM"


@pytest.mark.parametrize("share", [0.1, 0.25, 0.5, 0.8])
def test_fragmentation_with_broken_kernels(table, share):
    # 0.8: broken pieces outnumber whole kernels 1.6 : 0.2, the whole-kernel reference must hold
    v = judge(table["major_mm"], S.fragmented(table, share, seed=3)["major_mm"], gentle())
    assert v.dominant_mechanism == "fragmentation"
    fired = {r.id for r in v.rules if r.fired}
    assert {"F1-excess-fragments", "F2-second-mode"} <= fired


def test_seed_like_one_mm_shift_is_abrasion(table):
    # the seed's Fig. 5: peak 6-7 -> 5-6 mm, same spread; must not count the lower tail as broken
    v = judge(table["major_mm"], S.abraded(table, 1.0, seed=4)["major_mm"], gentle())
    assert v.dominant_mechanism == "abrasion", v.reasons


def test_sample_too_small(table):
    v = judge(table["major_mm"], S.abraded(table, 0.4, n=30)["major_mm"])
    assert v.dominant_mechanism == "inconclusive"
    assert v.rules[0].id == "G1-sample-size" and v.rules[0].fired
    assert "too few kernels" in v.reasons[0]


def test_small_sample_cannot_rule_out_breakage(table):
    # 60 kernels pass the size gate, but 0/60 broken cannot show "under 5 %"
    v = judge(table["major_mm"], S.abraded(table, 0.4, n=60)["major_mm"])
    assert v.dominant_mechanism == "inconclusive"
    assert any("cannot rule out breakage" in r for r in v.reasons)


def test_failed_photos_make_it_inconclusive(table):
    v = judge(table["major_mm"], S.abraded(table, 0.4)["major_mm"], gentle(),
              failed={"before": [], "after": ["bad.png: no reference square found"]})
    assert v.dominant_mechanism == "inconclusive"
    assert any("photos failed" in r for r in v.reasons)


def test_no_change_is_inconclusive(table):
    v = judge(table["major_mm"], S.abraded(table, 0.0, seed=9)["major_mm"], gentle())
    assert v.dominant_mechanism == "inconclusive"
    assert any("no measurable size reduction" in r for r in v.reasons)


def test_longer_after_is_inconclusive(table):
    v = judge(table["major_mm"], S.abraded(table, -0.5)["major_mm"])
    assert v.dominant_mechanism == "inconclusive"
    assert any("longer" in r for r in v.reasons)


def test_breakage_speed_contacts_block_abrasion(table):
    fast = {"available": True, "impact_share": E.Estimate(0.05, 0.049, 0.051)}
    v = judge(table["major_mm"], S.abraded(table, 0.4)["major_mm"], fast)
    assert v.dominant_mechanism == "inconclusive"
    assert "F4-breakage-impacts" in {r.id for r in v.rules if r.fired}


def test_broadening_with_fast_contacts_is_fragmentation(table):
    rng = np.random.default_rng(5)
    after = table["major_mm"].to_numpy() - 0.4 + rng.normal(0, 0.6, len(table))  # broader, no pieces
    fast = {"available": True, "impact_share": E.Estimate(0.05, 0.049, 0.051)}
    v = judge(table["major_mm"], after, fast)
    fired = {r.id for r in v.rules if r.fired}
    assert "F3-broadening" in fired and v.dominant_mechanism == "fragmentation"
    assert judge(table["major_mm"], after, gentle()).dominant_mechanism == "inconclusive"


def test_photo_only_verdict_says_so(table):
    v = judge(table["major_mm"], S.abraded(table, 0.4)["major_mm"], {"available": False, "reason": "x"})
    assert v.dominant_mechanism == "abrasion" and v.basis == "photos only"
    assert any("photo evidence only" in r for r in v.reasons)


def test_verdict_dict_lists_rules_and_values(table):
    d = judge(table["major_mm"], S.abraded(table, 0.4)["major_mm"], gentle()).to_dict()
    assert d["dominant_mechanism"] == "abrasion"
    assert set(d["rules_fired"]) <= set(V.RULE_IDS)
    r = {x["id"]: x for x in d["rules"]}
    assert r["A1-shift"]["values"]["median_shift_mm"]["hi"] < 0


def test_every_rule_is_documented():
    text = DOCS.read_text()
    for rid in V.RULE_IDS:
        assert rid in text, f"{rid} missing from docs/verdict.md"
    for name in ("MIN_KERNELS", "FRAGMENT_EXCESS", "NO_FRAGMENT_LIMIT", "BROADENING", "IMPACT_SHARE"):
        assert str(getattr(V, name)) in text, name


def test_documented_rules_exist_in_code():
    import re
    ids = set(re.findall(r"^\| ([GFAPC]\d-[a-z-]+) \|", DOCS.read_text(), re.M))
    assert ids == set(V.RULE_IDS)


def test_numbers_like_the_seeds_after_milling_read_as_fragments(before):
    """The seed's Fig. 7 after milling: CU 1.75, CC 1.53, with the Fig. 5 peak one 1 mm bin lower.
    Whole kernels alone cannot give those (a peak shift keeps CU ~ 1.1 and CC ~ 1; a symmetric
    broadening to CU 1.75 gives CC ~ 1.08): CC 1.53 needs a lower tail, here 15 % of the kernels
    as pieces of 2.5-3.75 mm. docs/verdict.md ('The seed's own numbers') states this outcome."""
    rng = np.random.default_rng(3)
    after = np.concatenate([rng.normal(5.75, 0.35, 340), rng.uniform(2.5, 3.75, 60)])
    q = E.hazen_quantiles(np.sort(after), [0.1, 0.3, 0.6])
    assert q[2] / q[0] == pytest.approx(1.75, abs=0.05) and q[1] ** 2 / (q[2] * q[0]) == pytest.approx(1.53, abs=0.05)
    v = judge(before, after, gentle())
    assert v.dominant_mechanism == "fragmentation"
    assert {"F1-excess-fragments", "F2-second-mode"} <= {r.id for r in v.rules if r.fired}
    shift_only = judge(before, rng.normal(5.75, 0.35, 400), gentle())
    assert shift_only.dominant_mechanism == "abrasion"
