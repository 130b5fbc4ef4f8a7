"""Shortcuts taken for speed must give the very values of what they replace (bitwise, not close)."""
import cv2
import numpy as np
import pytest
from PIL import Image, ImageOps, PngImagePlugin

import ricepsd.io as rio
from ricepsd.core import _components
from ricepsd.geometry import convex_hull, feret, hull_feret
from ricepsd.segment import median


@pytest.mark.parametrize("n", [99_999, 100_000, 100_001, 2_000_000, 2_000_001])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_median_is_numpys(n, dtype):
    a = np.random.default_rng(n).normal(size=n).astype(dtype)
    got, want = median(a), np.median(a)
    assert got == want and type(got) is type(want)


def test_median_is_numpys_on_ties_strided_views_and_nan():
    rng = np.random.default_rng(1)
    cases = [np.round(rng.normal(size=300_000) * 2).astype(np.float32),   # many ties
             np.full(200_000, 3.0),
             np.sort(rng.normal(size=400_000)),
             rng.normal(size=(2000, 700)).astype(np.float32)[::2, ::3],
             np.arange(150_000, dtype=np.int64)]
    for a in cases:
        assert median(a) == np.median(a)
    a = rng.normal(size=500_000)
    a[7] = np.nan
    assert np.isnan(median(a)) and np.isnan(np.median(a))


def test_components_fall_back_to_32_bit_labels():
    few = np.zeros((300, 400), bool)
    few[10:20, 10:20] = few[50:60, 100:130] = True
    n, lab, _ = _components(few)
    assert n == 3 and lab.dtype == np.uint16
    many = np.zeros((800, 800), bool)
    many[::3, ::3] = True                                  # 71289 single pixels
    n, lab, stats = _components(many)
    want = cv2.connectedComponentsWithStats(many.view(np.uint8), connectivity=8)
    assert n == want[0] == 71290 and lab.dtype == np.int32
    assert np.array_equal(lab, want[1]) and np.array_equal(stats, want[2])


def test_hull_feret_is_feret():
    p = np.random.default_rng(3).normal(size=(300, 2)) * (40, 12) + 1000
    assert hull_feret(convex_hull(p)) == feret(p)


def _pillow(path):
    with Image.open(path) as im:
        return np.asarray(ImageOps.exif_transpose(im).convert("RGB"))


def test_plain_png_is_decoded_to_pillows_pixels(tmp_path):
    rgb = np.random.default_rng(4).integers(0, 256, (37, 53, 3), np.uint8)
    Image.fromarray(rgb).save(tmp_path / "plain.png")
    Image.fromarray(rgb).save(tmp_path / "optimized.png", optimize=True)
    for name in ("plain.png", "optimized.png"):
        data = (tmp_path / name).read_bytes()
        assert rio._plain_rgb_png(data)
        got = rio.read_image(tmp_path / name)
        assert got.dtype == np.uint8 and np.array_equal(got, rgb)


def test_other_pngs_are_left_to_pillow(tmp_path):
    rgb = np.random.default_rng(5).integers(0, 256, (37, 53, 3), np.uint8)
    exif = Image.Exif()
    exif[0x0112] = 6                                   # rotated: Pillow applies it
    info = PngImagePlugin.PngInfo()
    info.add_text("Comment", "a note")
    files = {"gray.png": dict(im=Image.fromarray(rgb[..., 0])),
             "rgba.png": dict(im=Image.fromarray(np.dstack([rgb, rgb[..., :1]]))),
             "palette.png": dict(im=Image.fromarray(rgb).convert("P")),
             "exif.png": dict(im=Image.fromarray(rgb), exif=exif),
             "text.png": dict(im=Image.fromarray(rgb), pnginfo=info),
             "trns.png": dict(im=Image.fromarray(rgb), transparency=(1, 2, 3))}
    for name, kw in files.items():
        kw.pop("im").save(tmp_path / name, **kw)
        assert not rio._plain_rgb_png((tmp_path / name).read_bytes()), name
        assert np.array_equal(rio.read_image(tmp_path / name), _pillow(tmp_path / name)), name
    assert rio.read_image(tmp_path / "exif.png").shape == (53, 37, 3)


def test_a_truncated_png_is_left_to_pillow(tmp_path):
    rgb = np.random.default_rng(6).integers(0, 256, (37, 53, 3), np.uint8)
    Image.fromarray(rgb).save(tmp_path / "cut.png")
    cut = (tmp_path / "cut.png").read_bytes()[:-30]
    (tmp_path / "cut.png").write_bytes(cut)
    assert not rio._plain_rgb_png(cut)
    with pytest.raises(rio.ImageReadError, match="truncated"):
        rio.read_image(tmp_path / "cut.png")
