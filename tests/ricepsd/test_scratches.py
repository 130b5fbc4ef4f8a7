"""Scratched and textured backgrounds: the generator's scratches and grain, and what ricepsd makes of them.

A flatbed scan of kernels on a scratched black board shows thousands of thin
bright lines, most of them broken into specks by the threshold.  Every kernel
must still be found, none of the lines may be measured as a kernel, a kernel
with a scratch across it stays one kernel, and the specks are counted as
debris.
"""
import cv2
import numpy as np
import pandas as pd
import pytest

from ricepsd.core import MeasureOptions, analyze
from ricepsd.synth import SCAN_18MP, hard_case_specs, kernel_labels, make_photo

from .conftest import match, rel_err

PPM = 300 / 25.4   # a 300 dpi scan


def test_scratches_and_grain_leave_kernels_and_truth_as_they_are():
    kw = dict(px_per_mm=10.0, size=(1200, 900), n_kernels=30, seed=3, ref_shape="strip", ref_mm=60.0)
    plain = make_photo(**kw)
    scratched = make_photo(**kw, scratches=400, grain=1.5)
    pd.testing.assert_frame_equal(plain.truth, scratched.truth)
    assert scratched.meta["scratches"]["n"] == 400 and "scratches" not in plain.meta
    assert scratched.meta["params"]["scratches"] == 400 and scratched.meta["params"]["grain"] == 1.5
    # the kernels cover the scratches: every fully covered pixel is the same
    inside = cv2.erode((kernel_labels(plain) > 0).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert np.array_equal(plain.image[inside], scratched.image[inside])
    # the board between them is scratched: thin bright lines, far brighter than the grain
    board = plain.image.mean(axis=2) < 60
    lift = scratched.image.mean(axis=2).astype(float) - plain.image.mean(axis=2)
    assert (lift[board] > 30).mean() > 0.005
    assert np.median(np.abs(lift[board])) < 3


def test_two_reference_strips_of_one_size():
    ph = make_photo(px_per_mm=10.0, size=(1600, 1200), n_kernels=20, ref_shape="strip", ref_mm=100.0,
                    strip_width_mm=10.0, n_refs=2, seed=4)
    refs = ph.meta["refs"]
    assert len(refs) == 2 and ph.meta["ref"] == refs[0]
    assert all(r["length_px"] == pytest.approx(1000.0) for r in refs)
    res = analyze(ph.image, MeasureOptions(ref_shape="strip", ref_mm=100.0))
    assert len(res.reference.candidates) == 2
    assert res.reference.mm_per_px == pytest.approx(0.1, rel=5e-4)


def test_scan_spec_is_an_18_megapixel_300_dpi_scan_with_two_strips_and_thousands_of_scratches():
    spec = hard_case_specs()["scan_18mp_scratched"]
    assert spec["px_per_mm"] == pytest.approx(PPM)
    w, h = spec["size"]
    assert 17e6 <= w * h <= 19e6
    assert spec["n_refs"] == 2 and spec["ref_shape"] == "strip" and spec["ref_mm"] == 100.0
    assert spec["scratches"] >= 2000 and SCAN_18MP["scratches"] == spec["scratches"]


@pytest.fixture(scope="module")
def scan():
    """A quarter of the 18 MP scan: the same scale, strips, kernels and density of scratches."""
    kw = dict(SCAN_18MP, size=(2550, 1750), n_kernels=75, seed=21)
    kw["scratches"] = SCAN_18MP["scratches"] // 4
    return make_photo(**kw)


def test_scratched_scan_every_kernel_found_no_line_measured_and_the_specks_are_debris(scan):
    res = analyze(scan.image, MeasureOptions(ref_shape="strip", ref_mm=100.0))
    k = pd.DataFrame(res.kernels)
    m, t, missed = match(k, scan.truth)
    assert missed == 0 and len(k) == len(t) == (~scan.truth.touches_border).sum()
    assert not k.split.any()           # a scratch across a kernel does not cut it in two
    assert res.n_debris >= 300         # the scratches, broken into specks
    assert res.n_rejected == 0
    assert res.reference.mm_per_px == pytest.approx(1 / PPM, rel=5e-4)
    assert np.median(np.abs(rel_err(m.major_mm, t.major_ij_mm))) <= 0.003
    assert np.median(np.abs(rel_err(m.feret_mm, t.feret_mm))) <= 0.003


def _board(lines, kernels, size=(900, 700)):
    """A dark board (grey 20) with bright lines (drawn first) and kernels (ellipses, grey 200) on top."""
    w, h = size
    img = np.full((h, w), 20, np.uint8)
    for p, q, width, grey in lines:
        cv2.line(img, p, q, grey, width, cv2.LINE_AA)
    for c, ang in kernels:
        cv2.ellipse(img, c, (40, 13), ang, 0, 360, 200, -1, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    return np.dstack([img] * 3)


def test_lines_are_debris_and_a_kernel_keeps_its_size_when_a_line_touches_it():
    kernels = [((200, 200), 20), ((500, 250), 100), ((700, 500), 45), ((300, 560), 160)]
    lines = [((50, 80), (850, 120), 2, 120),      # long, above the first kernel
             ((500, 100), (500, 400), 3, 150),    # across the second kernel, out on both sides
             ((700, 520), (899, 690), 2, 130),    # from the third kernel to the frame
             ((100, 650), (400, 300), 1, 110),    # a faint one near the fourth
             ((600, 60), (860, 300), 2, 140)]     # alone
    opts = MeasureOptions(mm_per_px=1 / 12.0)
    clean = pd.DataFrame(analyze(_board([], kernels), opts).kernels)
    res = analyze(_board(lines, kernels), opts)
    got = pd.DataFrame(res.kernels)
    assert len(clean) == len(got) == 4
    assert not got.split.any() and res.n_rejected == 0 and res.n_edge == 0
    assert res.n_debris >= 4              # every line that is not hidden by a kernel
    got = got.sort_values(["x_px"]).reset_index(drop=True)
    clean = clean.sort_values(["x_px"]).reset_index(drop=True)
    assert np.abs(got.x_px - clean.x_px).max() < 0.3
    assert np.abs(rel_err(got.major_mm, clean.major_mm)).max() < 0.01
    assert np.abs(rel_err(got.feret_mm, clean.feret_mm)).max() < 0.01
