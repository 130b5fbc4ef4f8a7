"""Render one picture of a mill run from its ParaView frames, with ParaView's pvbatch.

Reads RUN/vtk/particles.pvd and RUN/vtk/meshes.pvd (written by `ricedem simulate`), takes one
frame (default the last), cuts the mill open along the plane through the shaft axis facing the
camera, and draws the grains' spheres of the far half at their radius coloured by a point array
(default `speed`, m/s; `grain_wear_work_J` for the Archard wear work of each grain), the shaft,
screw and ribs whole in grey and the far half of the screen and housing as a wire frame.

    ricedem simulate --fidelity warm-fast --duration 0.15 --out /tmp/mill-run
    xvfb-run -a pvbatch benchmarks/render_mill_pvbatch.py /tmp/mill-run --time 0.1 --out docs/img/mill_pvbatch.png

(xvfb-run only where there is no display: Debian's pvbatch draws through X.) Runs under
ParaView's own Python; it needs nothing from ricemill.
"""
import argparse
import os
import sys

from paraview.simple import (Clip, ColorBy, CreateView, GetColorTransferFunction, GetScalarBar, PVDReader, Render,
                             SaveScreenshot, Show, Text, Threshold)

LABELS = {"speed": "grain speed (m/s)", "grain_wear_work_J": "grain wear work (J)",
          "wear_work_J": "sphere wear work (J)", "body": "grain id"}
MOVING = (0, 2)      # wall indices (scene order) drawn solid: shaft+screw (0-1) and ribs (2)
WIRE = (3, 4)        # screen and housing


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="run folder of `ricedem simulate` (with vtk/particles.pvd)")
    ap.add_argument("--out", default="mill_pvbatch.png", help="PNG to write")
    ap.add_argument("--color", default="speed", help="point array to colour the grains by (default speed)")
    ap.add_argument("--range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="colour range (default: 0 .. the frame's 99th percentile for speed, full range else)")
    ap.add_argument("--time", type=float, default=None, help="simulated time of the frame (default: the last)")
    ap.add_argument("--size", type=int, nargs=2, default=[480, 680], metavar=("W", "H"))
    ap.add_argument("--no-cut", action="store_true", help="draw the whole mill, not the half behind the axis")
    return ap.parse_args(argv)


def _cut(src, cut, whole_cells=False):
    """The half y > 0 (behind the shaft axis, seen from -y)."""
    if not cut:
        return src
    c = Clip(Input=src)
    c.ClipType = "Plane"
    c.ClipType.Origin = [0.0, 0.0, 0.0]
    c.ClipType.Normal = [0.0, 1.0, 0.0]
    c.Invert = 0                      # keep the side the normal points to
    c.Crinkleclip = int(whole_cells)  # points (vertex cells) are kept or dropped whole
    return c


def _walls(src, lo, hi):
    t = Threshold(Input=src)
    t.Scalars = ["CELLS", "wall"]
    t.LowerThreshold, t.UpperThreshold = lo, hi
    return t


def _percentile(src, name, q):
    from paraview import servermanager
    from vtkmodules.util.numpy_support import vtk_to_numpy
    import numpy as np
    d = servermanager.Fetch(src)
    if d.IsA("vtkMultiBlockDataSet"):
        d = d.GetBlock(0)
    a = vtk_to_numpy(d.GetPointData().GetArray(name))
    return float(np.percentile(a, q)) if a.size else 1.0, int(d.GetNumberOfPoints())


def main(argv=None):
    a = parse(sys.argv[1:] if argv is None else argv)
    vtk = os.path.join(a.run, "vtk")
    parts = PVDReader(FileName=os.path.join(vtk, "particles.pvd"))
    times = list(parts.TimestepValues) or [0.0]
    t = times[-1] if a.time is None else min(times, key=lambda x: abs(x - a.time))

    view = CreateView("RenderView")
    view.ViewSize = list(a.size)
    view.ViewTime = t
    view.OrientationAxesVisibility = 0
    view.Background = [1.0, 1.0, 1.0]
    try:                                   # ParaView >= 5.10: the background is a palette choice
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass

    grains = _cut(parts, not a.no_cut, whole_cells=True)
    grains.UpdatePipeline(t)
    disp = Show(grains, view)
    disp.SetRepresentationType("Point Gaussian")
    disp.ShaderPreset = "Sphere"
    disp.ScaleByArray = 1
    disp.SetScaleArray = ["POINTS", "radius"]
    disp.UseScaleFunction = 0
    disp.GaussianRadius = 1.0
    ColorBy(disp, ("POINTS", a.color))
    lut = GetColorTransferFunction(a.color)
    if not lut.ApplyPreset("Turbo", True):
        lut.ApplyPreset("Jet", True)
    hi_q, n_shown = _percentile(grains, a.color, 99.0 if a.color == "speed" else 100.0)
    lo, hi = a.range if a.range else (0.0, hi_q)
    lut.RescaleTransferFunction(lo, hi)
    lut.AutomaticRescaleRangeMode = "Never"
    disp.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.Title = LABELS.get(a.color, a.color)
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.1, 0.1, 0.1]
    bar.TitleFontSize, bar.LabelFontSize = 14, 12
    bar.AutomaticLabelFormat = 0
    bar.LabelFormat = bar.RangeLabelFormat = "%-#6.2g" if a.color != "speed" else "%-#6.1f"
    bar.WindowLocation = "Any Location"
    bar.Position = [0.80, 0.06]
    bar.ScalarBarLength = 0.35

    mpath = os.path.join(vtk, "meshes.pvd")
    if os.path.exists(mpath):
        meshes = PVDReader(FileName=mpath)
        solid = Show(_walls(meshes, *MOVING), view)             # the rotor whole

        solid.ColorArrayName = ["POINTS", ""]
        solid.DiffuseColor = solid.AmbientColor = [0.62, 0.64, 0.68]
        solid.Specular = 0.3
        wire = Show(_walls(_cut(meshes, not a.no_cut), *WIRE), view)
        wire.ColorArrayName = ["POINTS", ""]
        wire.SetRepresentationType("Wireframe")
        wire.AmbientColor = wire.DiffuseColor = [0.25, 0.25, 0.3]
        wire.LineWidth = 1.5
        wire.Opacity = 0.6

    label = Text(Text=f"vertical mill, t = {t:.3f} s: {n_shown} spheres in the back half")
    ld = Show(label, view)
    ld.Color = [0.1, 0.1, 0.1]
    ld.FontSize = 13
    ld.WindowLocation = "Upper Left Corner"

    Render(view)                      # paraview.simple resets the camera on a view's first render
    # seen from the front (-y), a little from the right and above; the mill's 0.17 m of height
    # (floor to the top of the ribs and above) fills the picture
    view.CameraFocalPoint = [0.004, 0.0, 0.080]
    view.CameraPosition = [0.004 + 0.13, -0.375, 0.080 + 0.11]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraViewAngle = 30.0
    SaveScreenshot(a.out, view, ImageResolution=list(a.size), CompressionLevel="9")
    print(f"{a.out}: frame t = {t:.6g} s of {len(times)}, colour {a.color} {lo:.4g} .. {hi:.4g}")


if __name__ == "__main__":
    main()
