"""`ricepsd measure --imagej-rois`: the ROI sets Fiji's ROI Manager opens, read back with roifile.

Tolerance of the area comparison: a ROI is the very outline the kernel was
measured on (the sub-pixel outline, whose polygon area is `area_mm2`; with
`--pixel` the traced pixel outline, whose polygon area is the pixel count that
`area_mm2` counts), so the shoelace area of the ROI differs from kernels.csv
only by storage: the ROI's float32 coordinates (under 1e-4 px on these photos,
about 1e-6 of a kernel's area) and the 6 significant digits of kernels.csv
and images.csv (5e-6 each).  5e-5 is ten times that.  An outline that were
not the measured one (a convex hull over the pixel corners, the polygon of a
differently thresholded mask) would be off by 1 % or more.
"""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from roifile import ROI_TYPE, roiread
from scipy.spatial import cKDTree

from ricepsd.cli import main
from ricepsd.synth import make_photo, write_photo

AREA_REL_TOL = 5e-5      # see the module docstring
CENTROID_TOL_PX = 1e-3   # the ROI's centroid against kernels.csv's x_px, y_px (same outline, same frame)


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    """Two photos of the same file name in two folders (clustered kernels, so some are split)."""
    root = tmp_path_factory.mktemp("roi_photos")
    out = []
    for day, seed in (("day1", 41), ("day2", 42)):
        ph = make_photo(px_per_mm=10.0, seed=seed, size=(900, 700), n_kernels=14, cluster_fraction=0.3,
                        noise_sd=2.0)
        (root / day).mkdir()
        write_photo(ph, root / day / "p.jpg")
        out.append((root / day / "p.jpg", ph))
    return out


def measure(paths, out, *opts):
    r = CliRunner().invoke(main, ["measure", *map(str, paths), "--out", str(out), "-q", *opts])
    assert r.exit_code == 0, r.output
    return pd.read_csv(out / "kernels.csv"), pd.read_csv(out / "images.csv", keep_default_na=False)


def shoelace(xy: np.ndarray) -> tuple[float, float, float]:
    """Area and centroid of a polygon, in float64 about a local origin (the ROI stores float32)."""
    p = np.asarray(xy, np.float64)
    o = p.mean(axis=0)
    x, y = p[:, 0] - o[0], p[:, 1] - o[1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    a2 = c.sum()
    return abs(a2) / 2, ((x + x1) * c).sum() / (3 * a2) + o[0], ((y + y1) * c).sum() / (3 * a2) + o[1]


@pytest.mark.parametrize("mode", [[], ["--pixel"], ["--downscale", "2"]], ids=["subpixel", "pixel", "downscale2"])
def test_roi_sets_name_and_outline_every_kernel(photos, tmp_path, mode):
    out = tmp_path / "o"
    kernels, images = measure([p for p, _ in photos], out, "--imagej-rois", "--no-overlays", *mode)
    # the overlay names (day1__p_jpg.jpg, ...) with .zip, listed in images.csv; no overlays were asked for
    assert list(images["rois"]) == ["day1__p_jpg.zip", "day2__p_jpg.zip"]
    assert list(images["overlay"]) == ["", ""] and not (out / "overlays").exists()
    assert sorted(f.name for f in (out / "rois").iterdir()) == ["day1__p_jpg.zip", "day2__p_jpg.zip"]
    for (photo, ph), row in zip(photos, images.itertuples()):
        ks = kernels[kernels["image"] == row.image].reset_index(drop=True)
        assert len(ks) > 0 and ks["split"].any()
        rois = roiread(out / "rois" / row.rois)
        assert [r.name for r in rois] == [str(k) for k in ks["kernel_id"]]
        assert all(r.roitype == ROI_TYPE.POLYGON for r in rois)
        # kernels.csv's mm_per_px is in the reduced photo's pixels under --downscale; the ROIs are in the photo's
        mm_per_px = row.mm_per_px / (2.0 if "--downscale" in mode else 1.0)
        geo = np.array([shoelace(r.coordinates()) for r in rois])
        np.testing.assert_allclose(geo[:, 0] * mm_per_px ** 2, ks["area_mm2"], rtol=AREA_REL_TOL)
        np.testing.assert_allclose(geo[:, 1], ks["x_px"], atol=CENTROID_TOL_PX)
        np.testing.assert_allclose(geo[:, 2], ks["y_px"], atol=CENTROID_TOL_PX)
        # on the photo where the kernels are: every ROI's centroid within a pixel of a true kernel's centre
        # (a split cluster's pieces too), i.e. no half-pixel or downscale offset
        d, _ = cKDTree(ph.truth[["x_px", "y_px"]].to_numpy()).query(geo[:, 1:])
        assert np.median(d) < 0.3 and (d < 1.0).mean() > 0.9, d


def test_roi_set_is_replaced_on_a_rerun(photos, tmp_path):
    out = tmp_path / "o"
    photo = photos[0][0]
    kernels, images = measure([photo], out, "--imagej-rois")
    assert list(images["rois"]) == ["p_jpg.zip"] and list(images["overlay"]) == ["p_jpg.jpg"]
    measure([photo], out, "--imagej-rois")          # from the stored results in out/parts
    assert len(roiread(out / "rois" / "p_jpg.zip")) == len(kernels)


def test_no_roi_set_without_the_option(photos, tmp_path):
    out = tmp_path / "o"
    _, images = measure([photos[0][0]], out)
    assert not (out / "rois").exists()
    assert not any(Path(out).rglob("*.zip"))
    assert list(images["rois"]) == [""] and list(images["overlay"]) == ["p_jpg.jpg"]
