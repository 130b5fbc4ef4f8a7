"""Tests of the synthetic photo generator and its exact truth."""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from ricepsd import synth as s

ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------
# exact geometry
# --------------------------------------------------------------------------

def test_moments_of_an_ellipse_match_the_analytic_values():
    a, b, ang = 3.7, 1.3, math.radians(27.0)
    n = 8192
    p = s.ellipse_polygon(a, b, n, angle=ang, center=(103.2, 57.9))
    t = s.polygon_truth(p)
    # the inscribed N-gon's area is known exactly
    assert t["area"] == pytest.approx(0.5 * n * a * b * math.sin(2 * math.pi / n), rel=1e-12)
    assert (t["cx"], t["cy"]) == pytest.approx((103.2, 57.9), abs=1e-9)
    # central moments of the ellipse: mu20' = pi a^3 b / 4 along the axis
    ca, sa = math.cos(ang), math.sin(ang)
    i1, i2 = math.pi * a ** 3 * b / 4, math.pi * a * b ** 3 / 4
    assert t["mu20"] == pytest.approx(i1 * ca ** 2 + i2 * sa ** 2, rel=1e-6)
    assert t["mu02"] == pytest.approx(i1 * sa ** 2 + i2 * ca ** 2, rel=1e-6)
    assert t["mu11"] == pytest.approx((i1 - i2) * ca * sa, rel=1e-6)
    assert t["major"] == pytest.approx(2 * a, rel=1e-6)
    assert t["minor"] == pytest.approx(2 * b, rel=1e-6)
    # for an ellipse ImageJ's area equalisation changes nothing
    assert t["major_ij"] == pytest.approx(2 * a, rel=1e-6)
    assert t["minor_ij"] == pytest.approx(2 * b, rel=1e-6)
    # y points down: a positive image-frame rotation is clockwise on screen
    assert t["angle_deg"] == pytest.approx(180.0 - 27.0, abs=1e-6)
    assert t["feret"] == pytest.approx(2 * a, rel=1e-6)
    assert t["min_feret"] == pytest.approx(2 * b, rel=1e-6)
    # rotating calipers (large polygons) agree with brute force (small ones)
    rng = np.random.default_rng(1)
    for n_big in (1600, 3001):
        q = s.ellipse_polygon(a, rng.uniform(0.5, 3.0), n_big, angle=rng.uniform(0, 3))
        h = s.convex_hull(q)
        assert len(h) > 1500
        brute = max(np.sqrt(((h[i:i + 500, None] - h[None]) ** 2).sum(-1)).max()
                    for i in range(0, len(h), 500))
        assert s.shapes._diameter(h)[0] == pytest.approx(brute, rel=1e-12)


def test_rectangle_moments_feret_and_imagej_axes():
    L, W = 10.0, 4.0
    p = s.rectangle_polygon(L, W, angle=math.radians(-35.0), center=(5.0, 6.0))
    t = s.polygon_truth(p)
    assert t["area"] == pytest.approx(L * W, rel=1e-13)
    # normalised moment along the axis L^2/12 -> major = 4 sqrt(L^2/12)
    assert t["major"] == pytest.approx(2 * L / math.sqrt(3), rel=1e-12)
    assert t["minor"] == pytest.approx(2 * W / math.sqrt(3), rel=1e-12)
    # ImageJ rescales to pi/4 * major * minor = area
    assert t["major_ij"] == pytest.approx(2 * L / math.sqrt(math.pi), rel=1e-12)
    assert math.pi / 4 * t["major_ij"] * t["minor_ij"] == pytest.approx(L * W, rel=1e-12)
    assert t["angle_deg"] == pytest.approx(35.0, abs=1e-9)
    assert t["feret"] == pytest.approx(math.hypot(L, W), rel=1e-13)
    assert t["min_feret"] == pytest.approx(W, rel=1e-12)
    assert t["perimeter"] == pytest.approx(2 * (L + W), rel=1e-13)
    assert t["solidity"] == pytest.approx(1.0)


def test_min_feret_of_a_triangle_is_its_smallest_altitude():
    p = np.array([[0.0, 0.0], [7.0, 0.0], [2.0, 3.0]])
    t = s.polygon_truth(p)
    area = 10.5
    sides = [7.0, math.hypot(5, 3), math.hypot(2, 3)]
    assert t["min_feret"] == pytest.approx(min(2 * area / x for x in sides), rel=1e-12)
    assert t["feret"] == pytest.approx(7.0)
    # a non-convex polygon: solidity < 1, Feret from the hull
    q = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], dtype=float)
    tq = s.polygon_truth(q)
    assert tq["solidity"] == pytest.approx(10.0 / 16.0)
    assert tq["feret"] == pytest.approx(math.hypot(4, 4))


def test_kernel_outline_shape():
    rng = np.random.default_rng(3)
    for _ in range(20):
        L, W = rng.uniform(4, 8), rng.uniform(1.5, 2.6)
        p = s.kernel_outline(L, W, rng=rng)
        assert 200 <= len(p) <= 400
        ext = p.max(axis=0) - p.min(axis=0)
        assert ext == pytest.approx([L, W], rel=1e-12)
        t = s.polygon_truth(p)
        assert abs(t["cx"]) < 1e-12 and abs(t["cy"]) < 1e-12
        assert t["solidity"] == pytest.approx(1.0, abs=1e-12)           # convex
        # fuller than an ellipse, thinner than a rectangle
        assert 0.74 * L * W < t["area"] < 0.88 * L * W
        assert L <= t["feret"] < 1.01 * L
        assert t["angle_deg"] < 3 or t["angle_deg"] > 177
    # the germ end (+x) is blunter than the tip end (-x)
    p = s.kernel_outline(6.6, 2.2, germ_bevel=0.0)
    xc = 0.5 * (p[:, 0].min() + p[:, 0].max())
    assert _width_at(p, xc + 0.4 * 6.6) > 1.1 * _width_at(p, xc - 0.4 * 6.6)


def _width_at(p, x):
    """Extent in y of a convex polygon along the vertical line at x."""
    q = np.roll(p, -1, axis=0)
    ys = []
    for (x0, y0), (x1, y1) in zip(p, q):
        if (x0 - x) * (x1 - x) <= 0 and x0 != x1:
            ys.append(y0 + (x - x0) / (x1 - x0) * (y1 - y0))
    return max(ys) - min(ys)


def test_break_outline_pieces():
    rng = np.random.default_rng(5)
    whole = s.kernel_outline(6.6, 2.2)
    a_whole = s.polygon_area(whole)
    big = s.break_outline(whole, np.random.default_rng(11), keep="larger")
    small = s.break_outline(whole, np.random.default_rng(11), keep="smaller")
    assert s.polygon_area(big) + s.polygon_area(small) == pytest.approx(a_whole, rel=1e-12)
    assert s.polygon_area(big) >= s.polygon_area(small)
    for _ in range(20):
        piece = s.break_outline(whole, rng, keep="larger")
        f = s.polygon_truth(piece)["feret"]
        assert 0.5 * 6.6 < f < 0.85 * 6.6
    with pytest.raises(ValueError):
        s.break_outline(whole, rng, keep="middle")


# --------------------------------------------------------------------------
# rasteriser
# --------------------------------------------------------------------------

def _supersampled(poly, shape, k=32):
    h, w = shape
    big = np.zeros((h * k, w * k), dtype=np.uint8)
    # sample points at sub-pixel centres: shift by -0.5 sub-pixel so cv2's
    # integer-centred raster samples (i + 0.5) / k
    pts = np.round((poly * k - 0.5) * 256).astype(np.int32)
    cv2.fillPoly(big, [pts], 1, lineType=cv2.LINE_8, shift=8)
    return big.reshape(h, k, w, k).mean(axis=(1, 3))


def test_coverage_is_exact_area_and_matches_supersampling():
    rng = np.random.default_rng(0)
    polys = [
        s.kernel_outline(6.6, 2.2, rng=rng) * 14.0 + [60.3, 41.7],
        s.rectangle_polygon(30.0, 7.0, angle=0.3, center=(50.5, 40.25)),
        np.array([[10.0, 10.0], [40.0, 10.0], [40.0, 30.0], [10.0, 30.0]]),  # on grid lines
        s.ellipse_polygon(1.1, 0.8, 9, center=(20.37, 70.81)),               # a dust speck
        np.array([[5.2, 5.1], [80.9, 20.3], [30.1, 60.7]]),                   # thin sliver
    ]
    for p in polys:
        cov = s.coverage(p, (100, 120))
        assert cov.min() >= 0.0 and cov.max() <= 1.0
        assert cov.sum() == pytest.approx(s.polygon_area(p), rel=1e-10, abs=1e-9)
        ref = _supersampled(p, (100, 120))
        assert np.abs(cov - ref).max() < 0.06
        assert np.abs(cov - ref).mean() < 2e-3
    sq = s.coverage(polys[2], (100, 120))
    assert np.all(sq[10:30, 10:40] == 1.0) and sq.sum() == 600.0


def test_coverage_of_a_polygon_cut_by_the_frame():
    p = s.rectangle_polygon(20.0, 10.0, center=(2.0, 20.0))
    cov = s.coverage(p, (50, 50))
    assert cov.sum() == pytest.approx(12.0 * 10.0, rel=1e-12)


# --------------------------------------------------------------------------
# photos
# --------------------------------------------------------------------------

CLEAN = dict(shading=0.0, brightness_sd=0.0, background_texture=0.0)


def test_rendered_area_equals_polygon_area():
    ph = s.make_photo(px_per_mm=9.0, size=(500, 400), n_kernels=12, colour="white",
                      ref_shape=None, seed=4, **CLEAN)
    img = ph.image.astype(float)
    bg = np.array(s.COLOURS["background"])
    errs = []
    for kid, poly in enumerate(ph.polygons):
        cov = s.coverage(poly, img.shape[:2])
        near = cv2.dilate((cov > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        fg = img[cov == 1.0].mean(axis=0)
        assert np.all(img[cov == 1.0].std(axis=0) < 0.01)
        frac = ((img[near] - bg) / (fg - bg)).mean(axis=1)
        est = frac.sum()
        errs.append(est / ph.truth.area_px2[kid] - 1)
        # the pixel-centre convention: (row i, col j) has its centre at (j+.5, i+.5)
        rr, cc = np.nonzero(near)
        assert np.sum(frac * (cc + 0.5)) / est == pytest.approx(ph.truth.x_px[kid], abs=0.01)
        assert np.sum(frac * (rr + 0.5)) / est == pytest.approx(ph.truth.y_px[kid], abs=0.01)
        # ImageJ-style major axis of the half-coverage mask (1/12 px^2 per pixel)
        m = frac > 0.5
        x, y = cc[m] + 0.5, rr[m] + 0.5
        u20, u02 = x.var() + 1 / 12, y.var() + 1 / 12
        u11 = np.mean((x - x.mean()) * (y - y.mean()))
        root = math.sqrt((u20 - u02) ** 2 + 4 * u11 ** 2)
        l1, l2 = (u20 + u02 + root) / 2, (u20 + u02 - root) / 2
        maj, mnr = 4 * math.sqrt(l1), 4 * math.sqrt(l2)
        maj_ij = maj * math.sqrt(m.sum() / (math.pi / 4 * maj * mnr))
        assert maj_ij == pytest.approx(ph.truth.major_ij_px[kid], rel=0.01)
        assert cov.sum() == pytest.approx(ph.truth.area_px2[kid], rel=1e-10)
    assert np.max(np.abs(errs)) < 1e-3


def test_truth_matches_polygons_and_scale():
    ph = s.make_photo(px_per_mm=12.5, size=(900, 700), n_kernels=30, seed=2,
                      length_mm=(6.0, 0.3), width_mm=(2.0, 0.1))
    t = ph.truth
    assert list(t.kernel_id) == list(range(30))
    assert len(ph.polygons) == 30
    for kid, poly in enumerate(ph.polygons):
        g = s.polygon_truth(poly)
        assert t.x_px[kid] == pytest.approx(g["cx"]) and t.y_px[kid] == pytest.approx(g["cy"])
        assert t.feret_mm[kid] == pytest.approx(g["feret"] / 12.5)
    assert np.allclose(t.major_mm * 12.5, t.major_px)
    assert np.allclose(t.area_mm2 * 12.5 ** 2, t.area_px2)
    assert ph.meta["mm_per_px"] == pytest.approx(1 / 12.5)
    # whole kernels: Feret close to the drawn length, minor ~ width
    assert np.allclose(t.feret_mm, t.length_mm, rtol=0.01)
    assert np.allclose(t.min_feret_mm, t.width_mm, rtol=0.01)
    # centroid is inside the bright kernel in the image
    img = ph.image.mean(axis=2)
    cols = np.floor(t.x_px).astype(int)
    rows = np.floor(t.y_px).astype(int)
    assert np.all(img[rows, cols] > 80)
    assert not t.touches_border.any() and (t.cluster_id == -1).all() and not t.broken.any()


def test_same_seed_same_photo_and_degradations_keep_the_truth():
    kw = dict(px_per_mm=8.0, size=(600, 450), n_kernels=25, seed=7, n_debris=3,
              cluster_fraction=0.2, broken_fraction=0.2)
    a = s.make_photo(**kw)
    b = s.make_photo(**kw)
    assert np.array_equal(a.image, b.image)
    pd.testing.assert_frame_equal(a.truth, b.truth)
    assert a.meta == b.meta
    c = s.make_photo(**dict(kw, seed=8))
    assert not np.allclose(a.truth.area_px2, c.truth.area_px2)
    d = s.make_photo(**dict(kw, noise_sd=4.0, blur_px=1.0, jpeg_quality=80,
                            illumination=0.3, vignetting=0.2))
    pd.testing.assert_frame_equal(a.truth, d.truth)
    assert not np.array_equal(a.image, d.image)


def test_debris_count_and_size():
    ph = s.make_photo(px_per_mm=15.0, size=(800, 600), n_kernels=15, n_debris=9,
                      ref_shape=None, seed=3, **CLEAN)
    assert ph.meta["n_debris"] == 9 and len(ph.meta["debris"]) == 9
    assert all(0.05 < d["feret_mm"] < 0.35 for d in ph.meta["debris"])
    g = ph.image.mean(axis=2)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((g > 60).astype(np.uint8))
    areas = stats[1:, cv2.CC_STAT_AREA]
    small = areas < (0.3 * 15) ** 2
    assert small.sum() == 9
    assert (~small).sum() == 15


def test_clusters_are_in_contact_and_render_as_one_blob():
    ph = s.make_photo(px_per_mm=12.0, size=(1000, 800), n_kernels=40, cluster_fraction=0.5,
                      ref_shape=None, seed=11, **CLEAN)
    t = ph.truth
    clustered = t[t.cluster_id >= 0]
    assert len(clustered) == 20
    sizes = clustered.groupby("cluster_id").size()
    assert sizes.isin([2, 3]).all()
    assert len(ph.meta["clusters"]) == len(sizes)
    g = ph.image.mean(axis=2)
    _, lab = cv2.connectedComponents((g > 60).astype(np.uint8))
    for cl in ph.meta["clusters"]:
        for ct in cl["contacts"]:
            pa, pb = ph.polygons[ct["a"]], ph.polygons[ct["b"]]
            assert 0.0 <= ct["overlap_mm"] <= 0.1
            # touching or overlapping, but not by more than the overlap asked
            depth = _penetration(pa, pb)
            assert -1e-6 <= depth <= ct["overlap_mm"] * 12.0 + 1e-6
            if ct["overlap_mm"] > 1e-3:
                assert s.polygons_intersect(pa, pb) and depth > 0
        labels = {lab[int(t.y_px[k]), int(t.x_px[k])] for k in cl["kernel_ids"]}
        assert len(labels) == 1 and 0 not in labels
    # bigger clusters on request
    big = s.make_photo(px_per_mm=8.0, size=(1000, 800), n_kernels=40, cluster_fraction=1.0,
                       max_cluster_size=6, ref_shape=None, seed=1)
    sizes = big.truth.groupby("cluster_id").size()
    assert sizes.sum() == 40 and sizes.between(2, 6).all() and sizes.max() >= 4
    # the ideal label image separates the touching kernels
    labels_img = s.kernel_labels(ph)
    assert set(np.unique(labels_img)) == set(range(41))
    for kid in range(40):
        area = (labels_img == kid + 1).sum()
        assert abs(area - t.area_px2[kid]) < 0.1 * t.area_px2[kid]
    # free kernels are separate blobs
    free = t[t.cluster_id == -1]
    labels = [lab[int(y), int(x)] for x, y in zip(free.x_px, free.y_px)]
    assert len(set(labels)) == len(free)


def _penetration(p, q):
    """Penetration depth of two convex polygons (negative: the gap along
    the best separating edge normal)."""
    depth = np.inf
    for poly in (p, q):
        e = np.roll(poly, -1, axis=0) - poly
        nrm = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
        pp, qq = nrm @ p.T, nrm @ q.T
        ov = np.minimum(pp.max(1) - qq.min(1), qq.max(1) - pp.min(1))
        depth = min(depth, ov.min())
    return depth


def test_border_kernels_are_flagged_and_only_they_touch():
    W, H = 700, 500
    ph = s.make_photo(px_per_mm=10.0, size=(W, H), n_kernels=20, border_kernels=5,
                      ref_shape=None, seed=5, **CLEAN)
    t = ph.truth
    assert t.touches_border.sum() == 5 and ph.meta["n_border"] == 5
    assert ((t.visible_fraction < 1) == t.touches_border).all()
    g = ph.image.mean(axis=2) > 60
    _, lab = cv2.connectedComponents(g.astype(np.uint8))
    edge = np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])
    assert len(set(edge[edge > 0])) == 5
    for kid in t.kernel_id[~t.touches_border]:
        p = ph.polygons[kid]
        assert p[:, 0].min() > 1 and p[:, 1].min() > 1
        assert p[:, 0].max() < W - 1 and p[:, 1].max() < H - 1


def test_broken_fraction():
    ph = s.make_photo(px_per_mm=8.0, size=(900, 700), n_kernels=60, broken_fraction=0.5,
                      broken_keep="smaller", ref_shape=None, seed=9)
    t = ph.truth
    assert 15 < t.broken.sum() < 45 and ph.meta["n_broken"] == t.broken.sum()
    assert (t.feret_mm[t.broken] < 0.75 * t.length_mm[t.broken]).all()
    assert (t.feret_mm[~t.broken] > 0.99 * t.length_mm[~t.broken]).all()


@pytest.mark.parametrize("shape", ["square", "strip", "disc", None])
def test_reference_objects(shape):
    ppm = 12.0
    ph = s.make_photo(px_per_mm=ppm, size=(800, 600), n_kernels=20, ref_shape=shape,
                      ref_mm=15.0, seed=1)
    assert ph.meta["ref_shape"] == shape
    if shape is None:
        assert "ref" not in ph.meta
        return
    ref = ph.meta["ref"]
    cx, cy = ref["center_px"]
    rgb = ph.image[int(cy), int(cx)].astype(int)
    if shape in ("square", "strip"):
        c = np.array(ref["corners_px"])
        sides = np.hypot(*(np.roll(c, -1, axis=0) - c).T)
        want = [15 * ppm, 15 * ppm] if shape == "square" else [15 * ppm, 5 * ppm]
        assert sorted(sides[:2]) == pytest.approx(sorted(want))
        assert rgb.min() > 230                                  # white paper
        assert c.min() > 0 and c[:, 0].max() < 800 and c[:, 1].max() < 600
    else:
        assert ref["diameter_px"] == pytest.approx(15 * ppm)
        assert 100 < rgb.mean() < 200 and rgb.max() - rgb.min() < 15    # grey metal


def test_distractors():
    ph = s.make_photo(px_per_mm=8.0, size=(1400, 1000), n_kernels=30, distractors=True, seed=2)
    kinds = sorted(d["type"] for d in ph.meta["distractors"])
    assert kinds == ["bottle_cap", "coin", "label"]
    cap = next(d for d in ph.meta["distractors"] if d["type"] == "bottle_cap")
    r, g, b = ph.image[int(cap["center_px"][1]), int(cap["center_px"][0])].astype(int)
    assert r > 150 and g < 90 and b < 60
    ph2 = s.make_photo(px_per_mm=8.0, size=(1400, 1000), n_kernels=30, distractors=True,
                       ref_shape="disc", seed=2)
    assert "coin" not in [d["type"] for d in ph2.meta["distractors"]]


def test_degradations_do_what_they_say():
    kw = dict(px_per_mm=8.0, size=(640, 480), n_kernels=10, ref_shape=None, seed=6,
              colour="white", background_texture=0.0)
    clean = s.make_photo(**kw).image.astype(float)
    noisy = s.make_photo(**kw, noise_sd=5.0).image.astype(float)
    bgmask = clean.mean(axis=2) < 25
    assert (noisy - clean)[bgmask].std() == pytest.approx(5.0, rel=0.05)
    lit = s.make_photo(**kw, illumination=0.4)
    phi = math.radians(lit.meta["illumination_direction_deg"])
    yy, xx = np.mgrid[0:480, 0:640]
    proj = (xx - 320) * math.cos(phi) + (yy - 240) * math.sin(phi)
    li = lit.image.astype(float).mean(axis=2)
    lo = li[bgmask & (proj > 150)].mean()
    hi = li[bgmask & (proj < -150)].mean()
    assert lo < 0.8 * hi
    vig = s.make_photo(**kw, vignetting=0.4).image.astype(float).mean(axis=2)
    assert vig[:40, :40][bgmask[:40, :40]].mean() < 0.75 * vig[220:260, 300:340][bgmask[220:260, 300:340]].mean()
    blur = s.make_photo(**kw, blur_px=1.5).image.astype(float)
    # blur keeps the light, spreads the edges
    assert blur.sum() == pytest.approx(clean.sum(), rel=2e-3)
    gx = lambda im: np.abs(np.diff(im.mean(axis=2), axis=1)).max()
    assert gx(blur) < 0.6 * gx(clean)
    jp = s.make_photo(**kw, jpeg_quality=60).image.astype(float)
    d = np.abs(jp - clean)
    assert 0.2 < d.mean() < 5.0


def test_write_and_read_back(tmp_path):
    ph = s.make_photo(px_per_mm=8.0, size=(400, 300), n_kernels=5, ref_shape="square",
                      ref_mm=10.0, seed=1, jpeg_quality=90)
    p = s.write_photo(ph, tmp_path / "x" / "photo.jpg", polygons=True)
    assert p.exists() and (tmp_path / "x" / "photo.truth.csv").exists()
    truth, meta = s.read_truth(p)
    assert list(truth.columns) == list(ph.truth.columns)
    assert np.allclose(truth.major_px, ph.truth.major_px, rtol=1e-6)
    assert meta["px_per_mm"] == 8.0 and meta["ref"]["side_px"] == 80.0
    img = cv2.imread(str(p))[:, :, ::-1]
    assert np.array_equal(img, ph.image)       # the JPEG made by make_photo itself
    polys = np.load(tmp_path / "x" / "photo.polygons.npz")
    assert np.array_equal(polys["k3"], ph.polygons[3])
    png = s.write_photo(ph, tmp_path / "photo.png")
    assert np.array_equal(cv2.imread(str(png))[:, :, ::-1], ph.image)


@pytest.mark.parametrize("orientation", [3, 6, 8, 5])
def test_exif_orientation(tmp_path, orientation):
    from PIL import Image, ImageOps
    ph = s.make_photo(px_per_mm=6.0, size=(320, 200), n_kernels=6, ref_mm=8.0, seed=2)
    p = s.write_photo(ph, tmp_path / "rot.jpg", exif_orientation=orientation, jpeg_quality=98)
    with Image.open(p) as im:
        assert im.getexif()[0x0112] == orientation
        raw = np.asarray(im)
        upright = np.asarray(ImageOps.exif_transpose(im))
    if orientation in (5, 6, 8):
        assert raw.shape[:2] == (320, 200)
    assert upright.shape == ph.image.shape
    assert np.abs(upright.astype(int) - ph.image).mean() < 1.5
    _, meta = s.read_truth(p)
    assert meta["exif_orientation"] == orientation


def test_bad_arguments():
    with pytest.raises(ValueError):
        s.make_photo(ref_shape="triangle")
    with pytest.raises(ValueError):
        s.make_photo(px_per_mm=0)
    with pytest.raises(ValueError):
        s.make_photo(colour="green")
    with pytest.raises(ValueError):
        s.make_photo(max_cluster_size=1, cluster_fraction=0.2)
    with pytest.raises(ValueError, match="could not place"):
        s.make_photo(px_per_mm=14.0, size=(300, 300), n_kernels=200, ref_shape=None)


def test_sample_set_spec_and_committed_truth():
    specs = s.sample_set_specs()
    subs = {sub for sub, _, _ in specs}
    assert subs == {"before", "after"}
    for sub, name, kw in specs:
        assert 14 <= kw["px_per_mm"] <= 20 and 150 <= kw["n_kernels"] <= 200
    before = [kw for sub, _, kw in specs if sub == "before"]
    after = [kw for sub, _, kw in specs if sub == "after"]
    # after: drawn from the same sizes as before, then worn by 8 % of the volume
    for b, a in zip(before, after):
        assert (a["length_mm"], a["width_mm"]) == (b["length_mm"], b["width_mm"])
        assert a["wear_fraction"] == (0.08, 0.02) and "wear_fraction" not in b
        assert a["seed"] != b["seed"]
    folder = ROOT / "sample_images"
    committed = sorted(folder.glob("*/*.truth.csv"))
    if not committed:
        pytest.skip("sample_images not generated")
    assert len(committed) == len(specs)
    total = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
    assert total < 4.5e6
    # the committed truth is what the generator makes today (first photo)
    sub, name, kw = specs[0]
    ph = s.make_photo(**kw)
    got = pd.read_csv((folder / sub / name).with_suffix(".truth.csv"))
    assert np.allclose(got.major_mm, ph.truth.major_mm, rtol=1e-5)
    assert np.allclose(got.x_px, ph.truth.x_px, atol=1e-4)
    # each committed after photo's kernels lost 8 % of their volume together
    for f in sorted((folder / "after").glob("*.truth.csv")):
        t = pd.read_csv(f)
        removed = (t.volume0_mm3 - t.volume_mm3).sum() / t.volume0_mm3.sum()
        assert removed == pytest.approx(0.08, rel=1e-5)
        assert (t.length_mm < t.length0_mm).all() and not t.broken.any()


def test_command_line_photo(tmp_path, capsys):
    out = tmp_path / "cli.png"
    rc = s.main(["photo", str(out), "--px-per-mm", "7", "--size", "500", "400",
                 "--n-kernels", "12", "--cluster-fraction", "0.5", "--n-debris", "2",
                 "--ref-shape", "strip", "--seed", "3"])
    assert rc == 0 and str(out) in capsys.readouterr().out
    truth, meta = s.read_truth(out)
    assert len(truth) == 12 and (truth.cluster_id >= 0).sum() == 6
    assert meta["n_debris"] == 2 and meta["ref"]["shape"] == "strip"
    assert cv2.imread(str(out)).shape == (400, 500, 3)


def test_hard_case_specs_build():
    specs = s.hard_case_specs()
    assert {"separated_14ppm", "low_res_7ppm", "clusters", "broken", "debris_border",
            "distractors", "ref_strip", "ref_disc", "no_ref", "speed_12mp"} <= set(specs)
    assert specs["speed_12mp"]["size"][0] * specs["speed_12mp"]["size"][1] == 12_000_000
    for name in ("low_res_7ppm", "clusters_7ppm", "ref_strip"):
        kw = specs[name]
        ph = s.make_photo(**kw)
        assert len(ph.truth) == kw["n_kernels"]
        assert ph.image.shape == (kw["size"][1], kw["size"][0], 3)


@pytest.mark.slow
def test_committed_after_set_is_what_the_generator_makes():
    folder = ROOT / "sample_images"
    sub, name, kw = [x for x in s.sample_set_specs() if x[0] == "after"][0]
    path = (folder / sub / name).with_suffix(".truth.csv")
    if not path.exists():
        pytest.skip("sample_images not generated")
    ph = s.make_photo(**kw)
    got = pd.read_csv(path)
    assert list(got.columns) == list(ph.truth.columns)
    for col in ("major_mm", "length_mm", "volume0_mm3", "volume_mm3", "wear_fraction"):
        assert np.allclose(got[col], ph.truth[col], rtol=1e-5, atol=1e-6), col
