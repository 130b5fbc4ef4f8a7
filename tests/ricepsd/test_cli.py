"""`ricepsd measure` from the outside: files, exit codes, error rows, bad input."""
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from ricepsd.cli import main
from ricepsd.synth import make_photo, write_photo


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("photos")
    ph = make_photo(px_per_mm=10.0, seed=31, size=(1000, 800), n_kernels=25, noise_sd=2.0)
    write_photo(ph, d / "good.jpg")
    ph2 = make_photo(px_per_mm=10.0, seed=32, size=(1000, 800), n_kernels=20, noise_sd=2.0)
    write_photo(ph2, d / "good2.png")
    return d, ph, ph2


def run_cli(*args):
    r = CliRunner().invoke(main, ["measure", *map(str, args)])
    return r.exit_code, r.output


def test_good_folder_writes_every_file(folder, tmp_path):
    d, ph, ph2 = folder
    code, out = run_cli(d, "--out", tmp_path / "o", "-q")
    assert code == 0, out
    o = tmp_path / "o"
    k = pd.read_csv(o / "kernels.csv")
    for col in "image,kernel_id,x_px,y_px,major_mm,minor_mm,feret_mm,area_mm2,aspect,solidity,split".split(","):
        assert col in k.columns
    assert len(k) == len(ph.truth) + len(ph2.truth)
    from ricepsd import contract                 # what the readers (pipelines/photos.py) rely on
    assert list(k.columns) == contract.KERNEL_COLUMNS
    assert set(contract.METRIC_COLUMN.values()) | {contract.WIDTH_COLUMN} <= set(k.columns)
    im = pd.read_csv(o / "images.csv")
    assert list(im.columns) == contract.IMAGE_COLUMNS
    assert list(im.columns[:9]) == "image,status,error,mm_per_px,ref_side_px,n_kernels,n_edge,n_debris,n_rejected".split(",")
    assert (im.status == "ok").all()
    psd = pd.read_csv(o / "psd.csv")
    assert list(psd.columns) == ["lower_mm", "upper_mm", "center_mm", "count", "number_fraction", "cumulative_undersize"]
    assert psd["count"].sum() == len(k)
    s = json.loads((o / "summary.json").read_text())
    for key in ("n_kernels", "metric", "D10", "D30", "D60", "CU", "CC", "binned", "mode_center_mm", "mean_mm",
                "std_mm", "images_ok", "images_failed"):
        assert key in s
    assert s["images_ok"] == 2 and s["n_kernels"] == len(k)
    assert (o / "psd.png").stat().st_size > 1000
    assert sorted(p.name for p in (o / "overlays").iterdir()) == ["good2_png.jpg", "good_jpg.jpg"]
    assert sorted(im.overlay) == ["good2_png.jpg", "good_jpg.jpg"]


def test_bad_files_are_error_rows_and_good_ones_still_measured(folder, tmp_path):
    d, ph, _ = folder
    bad = tmp_path / "in"
    bad.mkdir()
    good = bad / "good.jpg"
    good.write_bytes((d / "good.jpg").read_bytes())
    data = good.read_bytes()
    (bad / "truncated.jpg").write_bytes(data[: len(data) // 3])
    (bad / "notes.jpg").write_text("these are my notes, not a photo\n")
    (bad / "empty.png").write_bytes(b"")
    blank = np.full((600, 800, 3), 20, np.uint8)
    import cv2
    cv2.imwrite(str(bad / "blank.png"), blank)
    nosq = make_photo(px_per_mm=10.0, seed=33, size=(900, 700), n_kernels=15, ref_shape=None)
    write_photo(nosq, bad / "nosquare.png")
    code, out = run_cli(bad, tmp_path / "missing.jpg", "--out", tmp_path / "o")
    assert code == 3
    im = pd.read_csv(tmp_path / "o" / "images.csv").set_index("image")
    err = im["error"].fillna("")
    assert im.loc[str(good), "status"] == "ok"
    assert "truncated" in err[str(bad / "truncated.jpg")]
    assert "not an image file" in err[str(bad / "notes.jpg")]
    assert "empty file" in err[str(bad / "empty.png")]
    assert "blank frame" in err[str(bad / "blank.png")]
    assert "no reference square found" in err[str(bad / "nosquare.png")]
    assert "no such file" in err[str(tmp_path / "missing.jpg")]
    # one line per bad file on the terminal, naming it
    for name in ("truncated.jpg", "notes.jpg", "empty.png", "blank.png", "nosquare.png", "missing.jpg"):
        assert sum(name in line for line in out.splitlines()) == 1
    assert "Traceback" not in out
    k = pd.read_csv(tmp_path / "o" / "kernels.csv")
    assert set(k.image) == {str(good)} and len(k) == len(ph.truth)


def test_nothing_measurable_is_exit_2(tmp_path):
    (tmp_path / "a.jpg").write_text("not a photo")
    code, out = run_cli(tmp_path / "a.jpg", "--out", tmp_path / "o")
    assert code == 2
    code, out = run_cli(tmp_path / "empty_dir_does_not_exist", "--out", tmp_path / "o2")
    assert code == 2


@pytest.mark.parametrize("args,msg", [
    (["--ref-mm", "0"], "must be a positive number"),
    (["--ref-mm", "-15"], "must be a positive number"),
    (["--mm-per-px", "0"], "must be a positive number"),
    (["--bin-mm", "0"], "must be a positive number"),
    (["--mm-per-px", "0.1", "--dpi", "300"], "either --mm-per-px or --dpi"),
])
def test_bad_options_are_usage_errors(folder, tmp_path, args, msg):
    d, _, _ = folder
    code, out = run_cli(d, "--out", tmp_path / "o", *args)
    assert code == 2 and msg in out
    assert not (tmp_path / "o").exists()


def test_jobs_give_the_same_result(folder, tmp_path):
    d, _, _ = folder
    assert run_cli(d, "--out", tmp_path / "a", "-q", "--no-overlays")[0] == 0
    assert run_cli(d, "--out", tmp_path / "b", "-q", "--no-overlays", "--jobs", "2")[0] == 0
    a = pd.read_csv(tmp_path / "a" / "kernels.csv")
    b = pd.read_csv(tmp_path / "b" / "kernels.csv")
    pd.testing.assert_frame_equal(a, b)
    assert not (tmp_path / "a" / "overlays").exists()


def test_feret_metric_and_bin_width(folder, tmp_path):
    d, _, _ = folder
    assert run_cli(d, "--out", tmp_path / "f", "-q", "--metric", "feret", "--bin-mm", "0.5", "--no-overlays")[0] == 0
    s = json.loads((tmp_path / "f" / "summary.json").read_text())
    psd = pd.read_csv(tmp_path / "f" / "psd.csv")
    assert s["metric"] == "feret"
    assert np.allclose(psd.upper_mm - psd.lower_mm, 0.5)


def test_exif_orientation_is_honoured(tmp_path):
    ph = make_photo(px_per_mm=10.0, seed=34, size=(1000, 700), n_kernels=15, noise_sd=2.0, jpeg_quality=95)
    p = write_photo(ph, tmp_path / "rot.jpg", exif_orientation=6)
    import ricepsd
    res = ricepsd.measure_images([p])
    k = res.kernels
    assert len(k) == len(ph.truth)
    from .conftest import match
    m, t, missed = match(k, ph.truth)
    assert missed == 0
    assert np.median(np.hypot(m.x_px - t.x_px, m.y_px - t.y_px)) < 0.3


def test_sixteen_bit_tiff(tmp_path):
    ph = make_photo(px_per_mm=10.0, seed=35, size=(900, 700), n_kernels=12, noise_sd=2.0)
    g = (ph.image.mean(axis=2).astype(np.float64) * 257).astype(np.uint16)
    from PIL import Image
    Image.fromarray(g).save(tmp_path / "scan.tif")
    import ricepsd
    res = ricepsd.measure_images([tmp_path / "scan.tif"])
    assert res.images.status.tolist() == ["ok"] and len(res.kernels) == len(ph.truth)


def test_no_traceback_from_the_real_command(tmp_path):
    (tmp_path / "x.jpg").write_text("text")
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "ricepsd.cli", "measure", str(tmp_path / "x.jpg"), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "x.jpg" in r.stderr


@pytest.mark.parametrize("n", [0, 1])
def test_empty_and_single_kernel_photos_are_well_defined(tmp_path, n):
    ph = make_photo(px_per_mm=10.0, seed=36, size=(900, 700), n_kernels=n, noise_sd=2.0)
    write_photo(ph, tmp_path / "p.png")
    code, out = run_cli(tmp_path / "p.png", "--out", tmp_path / "o", "-q")
    assert code == (2 if n == 0 else 0)  # no kernel in any photo: nothing measurable
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["n_kernels"] == n and s["D10"] is None and s["CU"] is None and s["CC"] is None
    assert s["std_mm"] is None
    if n == 0:
        assert "no kernels measured" in s["notes"] and s["mode_center_mm"] is None
    else:
        assert s["mean_mm"] == pytest.approx(ph.truth.major_ij_mm.iloc[0], rel=0.005)
        assert any("D10 undefined: 1 kernel(s)" in x for x in s["notes"])


def _no_kernel_error(row, min_area=1):
    return (f"no kernels found ({row.n_edge} object(s) on the border, {row.n_debris} debris (specks under {min_area} mm^2 "
            f"and threads thinner than a kernel), "
            f"{row.n_rejected} rejected); spread the kernels apart on a darker background, inside the frame")


def test_photos_without_kernels_exit_2_alone_and_3_beside_measured_ones(folder, tmp_path):
    d, ph, _ = folder
    src = tmp_path / "in"
    src.mkdir()
    for i in range(2):
        write_photo(make_photo(px_per_mm=10.0, seed=37 + i, size=(900, 700), n_kernels=0, noise_sd=2.0),
                    src / f"empty{i}.png")
    # only photos without kernels: nothing measurable, exit 2, one line naming them and the fix
    code, out = run_cli(src, "--out", tmp_path / "o", "-q")
    assert code == 2
    assert out.splitlines() == [
        "ricepsd: nothing measurable: no kernel found in empty0.png, empty1.png; spread the kernels apart on a "
        "darker background, inside the frame, and check the scale (--ref-mm, --mm-per-px, --dpi) and --min-area-mm2"]
    im = pd.read_csv(tmp_path / "o" / "images.csv")
    assert (im.status == "error").all()
    for row in im.itertuples():
        assert row.error == _no_kernel_error(row)
        assert row.mm_per_px == pytest.approx(0.1, rel=0.002)  # the scale was found; only kernels are missing
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["images_ok"] == 0 and s["images_failed"] == 2 and s["n_kernels"] == 0
    # beside a photo with kernels: an error row each, exit 3, the kernels still measured
    (src / "good.jpg").write_bytes((d / "good.jpg").read_bytes())
    code, out = run_cli(src, "--out", tmp_path / "o2")
    assert code == 3
    im = pd.read_csv(tmp_path / "o2" / "images.csv").set_index("image")
    assert im.loc[str(src / "good.jpg"), "status"] == "ok"
    row = im.loc[str(src / "empty0.png")]
    assert row.status == "error" and row.error == _no_kernel_error(row)
    assert f"ricepsd: {src / 'empty0.png'}: {_no_kernel_error(row)}" in out.splitlines()
    assert "nothing measurable" not in out
    assert len(pd.read_csv(tmp_path / "o2" / "kernels.csv")) == len(ph.truth)


def test_overlays_of_photos_with_the_same_stem_do_not_overwrite_each_other(folder, tmp_path):
    d, _, _ = folder
    a, b = tmp_path / "day1", tmp_path / "day2"
    a.mkdir()
    b.mkdir()
    ph = make_photo(px_per_mm=10.0, seed=41, size=(900, 700), n_kernels=6, noise_sd=2.0)
    ph2 = make_photo(px_per_mm=10.0, seed=42, size=(900, 700), n_kernels=9, noise_sd=2.0)
    write_photo(ph, a / "s.jpg")
    write_photo(ph2, a / "s.png")
    (b / "s.jpg").write_bytes((d / "good.jpg").read_bytes())
    code, out = run_cli(a, b, "--out", tmp_path / "o", "-q")
    assert code == 0, out
    im = pd.read_csv(tmp_path / "o" / "images.csv").set_index("image")
    assert im.overlay.to_dict() == {str(a / "s.jpg"): "day1__s_jpg.jpg", str(a / "s.png"): "s_png.jpg",
                                    str(b / "s.jpg"): "day2__s_jpg.jpg"}
    pics = sorted(p.name for p in (tmp_path / "o" / "overlays").iterdir())
    assert pics == ["day1__s_jpg.jpg", "day2__s_jpg.jpg", "s_png.jpg"]
    # each overlay is its own photo's (different photos -> different pictures)
    import cv2
    imgs = [cv2.imread(str(tmp_path / "o" / "overlays" / n)) for n in pics]
    assert not np.array_equal(imgs[0], imgs[1]) and not np.array_equal(imgs[0], imgs[2])


def test_overlay_names_are_unique():
    from ricepsd.api import overlay_names
    got = overlay_names(["/x/a.jpg", "/x/a.png", "/x/a_png.jpg", "/y/z/a.jpg", "/x/noext"])
    assert got == {"/x/a.jpg": "x__a_jpg.jpg", "/x/a.png": "a_png.jpg", "/x/a_png.jpg": "a_png_jpg.jpg",
                   "/y/z/a.jpg": "y__z__a_jpg.jpg", "/x/noext": "noext.jpg"}
    assert overlay_names(["/x/a_png.jpg", "/x/a_png"]) == {"/x/a_png.jpg": "a_png_jpg.jpg", "/x/a_png": "a_png.jpg"}
    assert overlay_names(["/x/a.png", "/x/a_png"]) == {"/x/a.png": "a_png.jpg", "/x/a_png": "a_png-2.jpg"}
