"""Accuracy of ricepsd against the exact truth of synthetic photos, and each hard case.

Tolerances are the issue's targets (separated kernels >= 12 px/mm: median
|error| <= 0.3 % for the major axis and the Feret length, scale <= 0.2 %;
7 px/mm: <= 0.8 %; touching clusters: >= 99 % recovered, median <= 0.6 %).
"""
import numpy as np
import pandas as pd
import pytest

from ricepsd.core import AnalysisError, MeasureOptions, analyze
from ricepsd.distribution import characteristic_sizes

from .conftest import match, rel_err

REAL = dict(illumination=0.3, vignetting=0.3, noise_sd=3.0, blur_px=0.8, jpeg_quality=88)


def run(photo, **opts):
    res = analyze(photo.image, MeasureOptions(**opts))
    return res, pd.DataFrame(res.kernels)


@pytest.mark.parametrize("ppm", [12.0, 16.0])
def test_separated_kernels_with_real_degradations(photo_cache, ppm):
    ph = photo_cache(px_per_mm=ppm, seed=11, size=(1800, 1350), n_kernels=90, **REAL)
    res, k = run(ph)
    assert res.reference.mm_per_px == pytest.approx(ph.meta["mm_per_px"], rel=0.002)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)
    assert np.median(np.abs(rel_err(m.major_mm, t.major_ij_mm))) <= 0.003
    assert np.median(np.abs(rel_err(m.feret_mm, t.feret_mm))) <= 0.003
    got = characteristic_sizes(k.major_mm)
    want = characteristic_sizes(t.major_ij_mm)
    for key in ("D10", "D30", "D60"):
        assert got[key] == pytest.approx(want[key], rel=0.004)
    # area and widths too, looser: a sub-pixel outline, not a thresholded mask
    assert np.median(np.abs(rel_err(m.area_mm2, t.area_mm2))) <= 0.01
    assert np.median(np.abs(rel_err(m.minor_mm, t.minor_ij_mm))) <= 0.015


def test_low_resolution_7_px_per_mm(photo_cache):
    ph = photo_cache(px_per_mm=7.0, seed=12, size=(1200, 900), n_kernels=80, noise_sd=3.0, blur_px=0.8,
                     jpeg_quality=88)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0
    assert np.median(np.abs(rel_err(m.major_mm, t.major_ij_mm))) <= 0.008
    assert np.median(np.abs(rel_err(m.feret_mm, t.feret_mm))) <= 0.008


def test_subpixel_beats_pixel_measurement(photo_cache):
    ph = photo_cache(px_per_mm=8.0, seed=13, size=(1200, 900), n_kernels=60, noise_sd=2.0, blur_px=0.7)
    _, ks = run(ph)
    _, kp = run(ph, subpixel=False)
    ms, ts, _ = match(ks, ph.truth)
    mp, tp, _ = match(kp, ph.truth)
    es = np.median(np.abs(rel_err(ms.feret_mm, ts.feret_mm)))
    ep = np.median(np.abs(rel_err(mp.feret_mm, tp.feret_mm)))
    assert es < 0.5 * ep


@pytest.mark.parametrize("ppm", [14.0, 8.0])
def test_touching_clusters_are_split(photo_cache, ppm):
    ph = photo_cache(px_per_mm=ppm, seed=14, size=(1800, 1350), n_kernels=100, cluster_fraction=0.5,
                     noise_sd=2.0, blur_px=0.6, jpeg_quality=90)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert len(t) >= 0.99 * (len(t) + missed)
    clustered = t.cluster_id >= 0
    assert clustered.sum() > 30
    assert m.split[clustered].all()          # kernels cut out of a cluster are flagged
    assert not m.split[~clustered].any()     # free kernels are never split
    assert len(k) == len(t)                  # no kernel cut in two, no merged pair left over
    tol = 0.006 if ppm >= 12 else 0.009
    assert np.median(np.abs(rel_err(m.major_mm[clustered], t.major_ij_mm[clustered]))) <= tol


def test_no_split_option_keeps_clusters_whole(photo_cache):
    ph = photo_cache(px_per_mm=14.0, seed=14, size=(1800, 1350), n_kernels=100, cluster_fraction=0.5,
                     noise_sd=2.0, blur_px=0.6, jpeg_quality=90)
    res, k = run(ph, segment=__import__("ricepsd.segment", fromlist=["x"]).SegmentOptions(split=False))
    assert not k.split.any()
    assert len(k) < len(ph.truth)


def test_debris_and_border_kernels_are_counted_not_measured(photo_cache):
    ph = photo_cache(px_per_mm=14.0, seed=15, n_debris=30, border_kernels=5, noise_sd=2.0)
    res, k = run(ph)
    assert res.n_debris == ph.meta["n_debris"] == 30
    assert res.n_edge == 5
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)


def test_broken_kernels_are_measured(photo_cache):
    ph = photo_cache(px_per_mm=14.0, seed=16, broken_fraction=0.4, noise_sd=2.0)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)
    assert t.broken.sum() > 15
    # the sharp corners of a break are rounded by blur (about half a pixel at each end)
    assert np.median(np.abs(rel_err(m.feret_mm[t.broken], t.feret_mm[t.broken]))) <= 0.015
    assert np.median(np.abs(rel_err(m.major_mm[t.broken], t.major_ij_mm[t.broken]))) <= 0.008


def test_coin_cap_and_label_are_rejected_not_counted(photo_cache):
    ph = photo_cache(px_per_mm=12.0, seed=17, distractors=True, background="black_cloth", colour="white",
                     noise_sd=2.0)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)
    assert res.n_rejected == len(ph.meta["distractors"])


def test_white_kernels_on_blue_paper_with_shadows(photo_cache):
    ph = photo_cache(px_per_mm=12.0, seed=18, background="blue_paper", colour="white", shadow=0.5,
                     noise_sd=3.0, jpeg_quality=85)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)
    assert np.median(np.abs(rel_err(m.major_mm, t.major_ij_mm))) <= 0.004


@pytest.mark.parametrize("shape,size", [("strip", 60.0), ("disc", 24.0)])
def test_strip_and_disc_references(photo_cache, shape, size):
    ph = photo_cache(px_per_mm=12.0, seed=19, ref_shape=shape, ref_mm=size, noise_sd=2.0)
    res, k = run(ph, ref_shape=shape, ref_mm=size)
    assert res.reference.mm_per_px == pytest.approx(ph.meta["mm_per_px"], rel=0.002)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)


def test_given_scale_and_dpi_skip_the_reference(photo_cache):
    ph = photo_cache(px_per_mm=12.0, seed=20, ref_shape=None, noise_sd=2.0)
    res, k = run(ph, mm_per_px=ph.meta["mm_per_px"])
    assert res.reference.polygon is None and len(k) == len(ph.truth)
    res2, k2 = run(ph, dpi=25.4 * 12.0)
    assert res2.reference.mm_per_px == pytest.approx(1 / 12.0)
    np.testing.assert_allclose(k2.major_mm, k.major_mm, rtol=1e-9)


def test_photo_without_a_square_is_an_error_not_a_guess(photo_cache):
    ph = photo_cache(px_per_mm=12.0, seed=20, ref_shape=None, noise_sd=2.0)
    with pytest.raises(AnalysisError, match="no reference square found"):
        analyze(ph.image)


def test_blank_frame_is_an_error():
    with pytest.raises(AnalysisError, match="blank frame"):
        analyze(np.full((400, 600, 3), 17, np.uint8))


def test_square_is_not_confused_with_a_bright_cluster(photo_cache):
    # many touching kernels: big bright blobs beside the square
    ph = photo_cache(px_per_mm=10.0, seed=21, cluster_fraction=0.8, colour="white", noise_sd=2.0)
    res, _ = run(ph)
    assert res.reference.mm_per_px == pytest.approx(ph.meta["mm_per_px"], rel=0.002)


def test_downscale_trades_accuracy_for_time(photo_cache):
    ph = photo_cache(px_per_mm=20.0, seed=22, size=(2400, 1800), n_kernels=80, noise_sd=2.0)
    _, k1 = run(ph)
    _, k2 = run(ph, downscale=2.0)
    m1, t1, _ = match(k1, ph.truth)
    m2, t2, miss2 = match(k2, ph.truth)
    assert miss2 == 0
    # centroids are reported in the original frame
    assert np.median(np.hypot(m2.x_px - t2.x_px, m2.y_px - t2.y_px)) < 0.3
    assert np.median(np.abs(rel_err(m2.major_mm, t2.major_ij_mm))) <= 0.006


@pytest.mark.parametrize("extra", [{}, REAL], ids=["clean", "degraded"])
def test_dark_rimmed_tan_kernels(photo_cache, extra):
    """Tan kernels whose rim is at 0.65 of their middle's brightness: one level from a band
    inside the edge shrank them (major -0.5 to -0.7 %, Feret -0.3 %); the level at the edge
    itself (measure.level_field) keeps both within 0.25 %, without a bias of either sign."""
    ph = photo_cache(px_per_mm=12.0, seed=21, size=(1800, 1350), n_kernels=90, shading=0.35, **extra)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and len(k) == len(t)
    e_major = rel_err(m.major_mm, t.major_ij_mm)
    e_feret = rel_err(m.feret_mm, t.feret_mm)
    assert np.median(np.abs(e_major)) <= 0.0025 and abs(np.median(e_major)) <= 0.002
    assert np.median(np.abs(e_feret)) <= 0.0025 and abs(np.median(e_feret)) <= 0.002


def test_a_fracture_is_not_taken_for_a_dark_rim(photo_cache):
    """Broken pieces in a degraded photo: the fracture is not darkened, so the level there stays
    half its contrast and the pieces are neither shrunk nor swollen beyond 0.5 %."""
    ph = photo_cache(px_per_mm=12.0, seed=16, size=(1800, 1350), n_kernels=90, broken_fraction=0.4, **REAL)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0 and t.broken.sum() > 20
    e = rel_err(m.major_mm[t.broken], t.major_ij_mm[t.broken])
    assert abs(np.median(e)) <= 0.005
    got, want = characteristic_sizes(k.major_mm), characteristic_sizes(t.major_ij_mm)
    assert got["D10"] == pytest.approx(want["D10"], rel=0.008)


def test_heavy_blur_is_not_taken_for_a_dark_rim(photo_cache):
    """Blurred by 1.5 px, the brightness still rises a few pixels inside every edge; taken for
    a rim and extrapolated, it lengthened kernels by 1.6 % (Feret) and 2.6 % (major), more than
    ImageJ's 1.8 / 2.6 %. The correction stays off at such blur (measure.RIM_MAX_START)."""
    ph = photo_cache(px_per_mm=12.0, seed=31, size=(1800, 1350), n_kernels=90, broken_fraction=0.5,
                     blur_px=1.5, noise_sd=2.0)
    res, k = run(ph)
    m, t, missed = match(k, ph.truth)
    assert missed == 0
    assert np.median(np.abs(rel_err(m.feret_mm, t.feret_mm))) <= 0.011
    assert np.median(np.abs(rel_err(m.major_mm, t.major_ij_mm))) <= 0.02
