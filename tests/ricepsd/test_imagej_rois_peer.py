"""ImageJ itself opens the `--imagej-rois` sets on the photo (Debian's `imagej`, ImageJ 1.x).

Marked `peer`: run with `pytest -m peer`; skipped, with the reason shown, where
ImageJ, java or xvfb-run is missing (apt-get install -y imagej xvfb xauth).

A macro opens the photo, opens the ROI set in the ROI Manager and measures
every ROI.  ImageJ's Area of a polygon ROI is the count of pixels whose
centres lie inside it: for `--pixel` ROIs (traced pixel outlines) that is
exactly kernels.csv's area; for the default sub-pixel outlines it differs by
the pixels the outline cuts (0.3 % median, 0.7 % at most at 10 px/mm,
docs/ricepsd.md); the bound here is 1 %.  The centroids agree with `x_px, y_px` (no half-pixel shift).
"""
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from ricepsd.cli import main
from ricepsd.synth import make_photo, write_photo

pytestmark = pytest.mark.peer

IJ_JAR = Path(os.environ.get("IJ_JAR", "/usr/share/java/ij.jar"))
MISSING = [n for n, ok in (("imagej", IJ_JAR.is_file()), ("java", shutil.which("java")),
                           ("xvfb-run", shutil.which("xvfb-run") or os.environ.get("DISPLAY"))) if not ok]
needs_imagej = pytest.mark.skipif(bool(MISSING), reason=f"{', '.join(MISSING)} not installed "
                                  "(apt-get install -y imagej xvfb xauth); ImageJ check skipped")

MACRO = r"""
args = split(getArgument(), "|");
open(args[0]);
roiManager("Open", args[1]);
run("Set Measurements...", "area centroid redirect=None decimal=6");
s = "name,type,area,x,y\n";
for (i = 0; i < roiManager("count"); i++) {
    roiManager("select", i);
    List.setMeasurements;
    s = s + Roi.getName + "," + selectionType() + "," + List.getValue("Area") + ","
          + d2s(List.getValue("X"), 6) + "," + d2s(List.getValue("Y"), 6) + "\n";
}
File.saveString(s, args[2]);
"""


def imagej_measure(photo: Path, roi_zip: Path, work: Path) -> pd.DataFrame:
    macro, out, home = work / "rois.ijm", work / "ij.csv", work / "ijhome"
    macro.write_text(MACRO)
    home.mkdir(exist_ok=True)
    cmd = ["java", "-Xmx1g", f"-Duser.home={home}", "-jar", str(IJ_JAR), "-ijpath", str(home), "-batch",
           str(macro), f"{photo}|{roi_zip}|{out}"]
    if not os.environ.get("DISPLAY"):
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", *cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.is_file(), f"ImageJ wrote nothing (exit {r.returncode}): {r.stderr[-500:]}"
    return pd.read_csv(out)


@needs_imagej
@pytest.mark.parametrize("mode", [[], ["--pixel"]], ids=["subpixel", "pixel"])
def test_imagej_opens_the_roi_set_on_the_photo(tmp_path, mode):
    photo = tmp_path / "p.jpg"
    write_photo(make_photo(px_per_mm=10.0, seed=43, size=(900, 700), n_kernels=14, cluster_fraction=0.3,
                           noise_sd=2.0), photo)
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["measure", str(photo), "--out", str(out), "-q", "--imagej-rois", *mode])
    assert r.exit_code == 0, r.output
    k = pd.read_csv(out / "kernels.csv")
    mm_per_px = float(pd.read_csv(out / "images.csv")["mm_per_px"].iloc[0])
    ij = imagej_measure(photo, out / "rois" / "p_jpg.zip", tmp_path)
    assert list(ij["name"].astype(str)) == [str(i) for i in k["kernel_id"]]
    assert (ij["type"] == 2).all()          # ImageJ's selectionType() of a polygon
    area_px = k["area_mm2"].to_numpy() / mm_per_px ** 2
    if mode:
        np.testing.assert_allclose(ij["area"], area_px, rtol=5e-5)
        np.testing.assert_allclose(ij[["x", "y"]], k[["x_px", "y_px"]], atol=2e-3)
    else:
        np.testing.assert_allclose(ij["area"], area_px, rtol=0.01)
        np.testing.assert_allclose(ij[["x", "y"]], k[["x_px", "y_px"]], atol=0.25)
        assert abs(np.mean(ij["x"] - k["x_px"])) < 0.05 and abs(np.mean(ij["y"] - k["y_px"])) < 0.05
