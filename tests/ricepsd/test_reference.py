"""Several references of the requested shape in one photo: averaged when they agree, an error row when not."""
import json
import math

import cv2
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import ricepsd
from ricepsd.cli import main
from ricepsd.reference import ReferenceError, find_reference
from ricepsd.segment import to_gray
from ricepsd.synth import make_photo, write_photo

PPM = 10.0          # px per mm of the test photos: the truth
CENTRES = [(750, 260, 5.0), (750, 800, -4.0)]  # x, y, angle of the two strips


def strips_photo(lengths_mm, seed=5, width_mm=10.0):
    """A synthetic photo (kernels, no reference) with white strips drawn in, and its true scale.

    Each strip is drawn as its exact pixel coverage (8 x 8 supersampling) into a
    band cleared to the background, then the photo is blurred (0.8 px) and noise
    (2 grey levels) added, as a camera would.
    """
    ph = make_photo(px_per_mm=PPM, seed=seed, size=(1500, 1100), n_kernels=25, ref_shape=None, noise_sd=0.0)
    img = ph.image.astype(np.float32)
    H, W = img.shape[:2]
    cover = np.zeros((H, W), np.float32)
    for (cx, cy, ang), L in zip(CENTRES, lengths_mm):
        img[cy - 90:cy + 90] = np.median(img[cy - 90:cy + 90], axis=(0, 1))
        t = math.radians(ang)
        e1, e2 = np.array([math.cos(t), math.sin(t)]), np.array([-math.sin(t), math.cos(t)])
        pts = np.array([(cx, cy) + sx * L * PPM / 2 * e1 + sy * width_mm * PPM / 2 * e2
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        S = 8
        big = np.zeros((H * S, W * S), np.uint8)
        cv2.fillPoly(big, [np.round((pts * S - 0.5) * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        cover = np.maximum(cover, big.reshape(H, S, W, S).mean(axis=(1, 3)))
    img = img * (1 - cover[..., None]) + 235.0 * cover[..., None]
    img = cv2.GaussianBlur(img, (0, 0), 0.8) + np.random.default_rng(seed).normal(0, 2.0, img.shape)
    ph.image = np.clip(img, 0, 255).astype(np.uint8)
    ph.meta = dict(ph.meta, mm_per_px=1.0 / PPM)
    return ph


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("strips")
    photos = {"agree": strips_photo((100.0, 100.0)), "apart": strips_photo((100.0, 106.0), seed=6),
              "short": strips_photo((100.0, 94.3), seed=7)}
    for name, ph in photos.items():
        write_photo(ph, d / f"{name}.png")
    return d, photos


def run_cli(*args):
    r = CliRunner().invoke(main, ["measure", *map(str, args)])
    return r.exit_code, r.output


def test_two_agreeing_strips_are_averaged_and_the_uncertainty_shrinks(folder, tmp_path):
    d, photos = folder
    res = ricepsd.measure_images([d / "agree.png"], ref_shape="strip", ref_mm=100.0, out_dir=tmp_path / "o",
                                 overlays=False)
    row = res.images.iloc[0]
    assert row.status == "ok" and row.n_ref_candidates == 2
    # "size px@(x,y)" per candidate, top to bottom
    texts = row.ref_candidates.split(";")
    assert len(texts) == 2
    for t, (cx, cy, _) in zip(texts, CENTRES):
        size, pos = t.split("px@")
        assert float(size) == pytest.approx(1000.0, abs=0.5)
        x, y = map(float, pos.strip("()").split(","))
        assert abs(x - cx) <= 1 and abs(y - cy) <= 1
    assert row.mm_per_px == pytest.approx(1.0 / PPM, rel=3e-4)
    ref = json.loads((tmp_path / "o" / "summary.json").read_text())["references"][0]
    assert ref["how"] == "mean of 2" and all(c["used"] for c in ref["candidates"])
    assert row.ref_rel_uncertainty == pytest.approx(ref["rel_uncertainty"])
    # two equally good strips: the mean's relative error is 1/sqrt(2) of one strip's
    assert ref["rel_uncertainty"] < ref["best_single_rel_uncertainty"]
    assert ref["uncertainty_ratio"] == pytest.approx(1 / math.sqrt(2), abs=0.02)
    # the stated error is honest: the truth is within 3 standard errors of each strip and of the mean
    for c in ref["candidates"]:
        assert abs(c["size_px"] - 1000.0) < 3 * c["sigma_px"]
    assert abs(ref["size_px"] - 1000.0) < 3 * ref["sigma_px"]


def test_strips_6_percent_apart_make_an_error_row_naming_both(folder, tmp_path):
    d, photos = folder
    (tmp_path / "in").mkdir()
    for name in ("agree", "apart"):
        (tmp_path / "in" / f"{name}.png").write_bytes((d / f"{name}.png").read_bytes())
    code, out = run_cli(tmp_path / "in", "--ref-shape", "strip", "--ref-mm", "100", "--out", tmp_path / "o",
                        "--no-overlays")
    assert code == 3
    im = pd.read_csv(tmp_path / "o" / "images.csv").set_index("image")
    assert im.loc[str(tmp_path / "in" / "agree.png"), "status"] == "ok"
    row = im.loc[str(tmp_path / "in" / "apart.png")]
    assert row.status == "error" and row.n_ref_candidates == 2 and np.isnan(row.mm_per_px)
    a, b = row.ref_candidates.split(";")
    assert float(a.split("px")[0]) == pytest.approx(1000.0, abs=0.5)
    assert float(b.split("px")[0]) == pytest.approx(1060.0, abs=0.5)
    msg = (f"2 reference strips of different size: {a} and {b} (6.0 % apart, measurement error 0.02 %); "
           "choose one with --ref-pick largest|smallest|left|right|top|bottom, or give --mm-per-px / --dpi")
    assert row.error == msg
    assert f"ricepsd: {tmp_path / 'in' / 'apart.png'}: {msg}" in out.splitlines()
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    entry = [r for r in s["references"] if r["image"].endswith("apart.png")][0]
    assert entry["how"] == "none (candidates disagree)" and len(entry["candidates"]) == 2
    assert not any(c["used"] for c in entry["candidates"])


def test_ref_pick_chooses_by_size_or_position(folder, tmp_path):
    d, photos = folder
    # the true 100 mm strip beside a shorter one: --ref-pick largest gives the true scale
    code, out = run_cli(d / "short.png", "--ref-shape", "strip", "--ref-mm", "100", "--ref-pick", "largest",
                        "--out", tmp_path / "o", "--no-overlays", "-q")
    assert code == 0, out
    row = pd.read_csv(tmp_path / "o" / "images.csv").iloc[0]
    assert row.status == "ok" and row.n_ref_candidates == 2
    assert row.mm_per_px == pytest.approx(1.0 / PPM, rel=5e-4)
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["references"][0]["how"] == "--ref-pick largest"
    assert [c["used"] for c in s["references"][0]["candidates"]] == [True, False]
    # neither strip, used or not, is measured as a kernel
    k = pd.read_csv(tmp_path / "o" / "kernels.csv")
    assert len(k) > 0
    for (cx, cy, ang), L in zip(CENTRES, (100.0, 94.3)):
        t = math.radians(ang)
        u = (k.x_px - cx) * math.cos(t) + (k.y_px - cy) * math.sin(t)
        v = -(k.x_px - cx) * math.sin(t) + (k.y_px - cy) * math.cos(t)
        assert not ((u.abs() < L * PPM / 2 + 5) & (v.abs() < 55)).any()
    gray = to_gray(photos["short"].image)
    by = {p: find_reference(gray, "strip", 100.0, p) for p in ("smallest", "top", "bottom", "left", "right")}
    assert by["smallest"].size_px == pytest.approx(943.0, abs=0.5)
    assert by["top"].size_px == pytest.approx(1000.0, abs=0.5)   # the first strip is the upper one
    assert by["bottom"].size_px == pytest.approx(943.0, abs=0.5)
    with pytest.raises(ReferenceError, match=r"^2 reference strips of different size: "):
        find_reference(gray, "strip", 100.0)
    with pytest.raises(ValueError, match=r"^--ref-pick must be one of largest, smallest, left, right, top, "
                                         r"bottom, got 'middle'$"):
        find_reference(gray, "strip", 100.0, "middle")
    code, out = run_cli(d / "short.png", "--ref-pick", "middle", "--out", tmp_path / "o2")
    assert code == 2 and "Invalid value for '--ref-pick'" in out


def test_one_reference_reports_itself_as_the_only_candidate(tmp_path):
    ph = make_photo(px_per_mm=10.0, seed=8, size=(1000, 800), n_kernels=10, noise_sd=2.0)
    res = ricepsd.measure_images([write_photo(ph, tmp_path / "p.png")])
    row = res.images.iloc[0]
    assert row.n_ref_candidates == 1 and row.ref_candidates.count("px@(") == 1
    assert 0 < row.ref_rel_uncertainty < 0.002
    assert res.summary["references"][0]["how"] == "only candidate"
