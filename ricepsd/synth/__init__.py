"""Synthetic photographs of rice kernels with exact ground truth.

The generator imitates the seed paper's set-up (kernels spread on a dark
surface beside a 15 x 15 mm white paper square, phone camera looking straight
down, no flash) and writes, for every kernel, the exact geometry of the
polygon it rendered.  The truth is computed from the polygon itself, never
from the raster, so a measuring program can be scored against it.

Coordinate convention (used everywhere in this package, in the truth tables
and in ``meta``):

* ``x`` runs along image columns (to the right), ``y`` along rows (down).
* Pixel ``(row i, column j)`` is the unit square ``[j, j+1] x [i, i+1]``; its
  centre is at ``(x, y) = (j + 0.5, i + 0.5)``.  A centroid computed from
  pixel centres this way is directly comparable with ``x_px, y_px``.  To get
  array-index coordinates (cv2 / scikit-image ``regionprops``, where the
  centre of pixel ``j`` is ``j``), subtract 0.5.
* ``angle_deg`` is the orientation of the major axis in ``[0, 180)``,
  counter-clockwise **as seen on the screen** from the +x axis (ImageJ's
  convention; because y points down, this is ``-atan`` of the image-frame
  slope).

Shape measures (all exact for the polygon):

* ``area``: shoelace area.
* ``major``/``minor``: axes of the equal-second-moment ellipse, i.e. the
  ellipse whose normalised central second moments ``mu_pq / A`` equal the
  polygon's.  With ``mu20, mu02, mu11`` the central moments (area integrals)
  and ``A`` the area, the eigenvalues of the normalised moment matrix are
  ``l1,2 = (mu20 + mu02 +- sqrt((mu20 - mu02)^2 + 4 mu11^2)) / (2 A)``, and an
  ellipse with semi-axes ``a, b`` has ``l1 = a^2 / 4``, ``l2 = b^2 / 4``, so
  ``major = 4 sqrt(l1) = 2 sqrt(2 (mu20 + mu02 + sqrt(...)) / A)`` and
  ``minor = 4 sqrt(l2)``.  This ellipse does not in general have the area of
  the shape.
* ``major_ij``/``minor_ij``: what ImageJ's *Fit Ellipse* reports: the same
  axis ratio, rescaled so that ``pi/4 * major_ij * minor_ij = A``
  (ImageJ's ``EllipseFitter`` "equalises areas").  For an exact ellipse the
  two conventions agree; for a rice outline ``major_ij`` is typically 1-2 %
  smaller than ``major``.
* ``feret``: maximum caliper (largest distance between two vertices of the
  convex hull); ``min_feret``: minimum caliper width (rotating calipers).

Rendering is by exact area coverage: each polygon's coverage of every pixel
is computed analytically (signed-area accumulation, as in font rasterisers),
so the summed coverage equals the polygon area to rounding error, and object
colours are blended with the background in proportion to coverage.

Modules, by concern (each imports only those above it):

* :mod:`.shapes`: polygons and their exact geometry;
* :mod:`.kernels`: kernel outlines, broken kernels, size draws, wear, clusters;
* :mod:`.raster`: the exact-coverage rasteriser and compositing;
* :mod:`.placement`: non-overlapping placement, border tests;
* :mod:`.materials`: the RGB colours of the materials and surfaces;
* :mod:`.backgrounds`: the surface under the kernels and the shadows on it;
* :mod:`.references`: the reference object and the distractors;
* :mod:`.camera`: light, blur, noise, 8 bits, JPEG;
* :mod:`.scene`: :func:`make_photo` (one photo and its truth), :func:`kernel_labels`;
* :mod:`.files`: :func:`write_photo`, :func:`read_truth`;
* :mod:`.samples`: the shipped sample set and the hard cases;
* :mod:`.cli`: ``python -m ricepsd.synth``.
"""
from __future__ import annotations

from .cli import main
from .files import read_truth, write_photo
from .kernels import break_outline, kernel_outline, wear_kernels
from .materials import BACKGROUNDS, COLOURS
from .raster import coverage, render_coverage
from .samples import (AFTER_PROCESSES, SAMPLE_BROKEN_FRACTION, SAMPLE_SEED, SAMPLE_WEAR_FRACTION,
                      SCAN_18MP, hard_case_specs, make_sample_set, sample_set_specs)
from .scene import TRUTH_COLUMNS, WEAR_COLUMNS, SynthPhoto, kernel_labels, make_photo
from .shapes import (convex_hull, ellipse_polygon, feret_diameters, polygon_area, polygon_truth,
                     polygons_intersect, rectangle_polygon)

__all__ = [
    "SynthPhoto",
    "kernel_outline",
    "break_outline",
    "ellipse_polygon",
    "rectangle_polygon",
    "polygon_area",
    "polygon_truth",
    "feret_diameters",
    "convex_hull",
    "coverage",
    "render_coverage",
    "kernel_labels",
    "polygons_intersect",
    "make_photo",
    "wear_kernels",
    "write_photo",
    "read_truth",
    "sample_set_specs",
    "hard_case_specs",
    "make_sample_set",
    "COLOURS",
    "BACKGROUNDS",
    "TRUTH_COLUMNS",
    "WEAR_COLUMNS",
    "SAMPLE_SEED",
    "SAMPLE_WEAR_FRACTION",
    "SAMPLE_BROKEN_FRACTION",
    "AFTER_PROCESSES",
    "SCAN_18MP",
    "main",
]
