"""The contract of a `ricepsd measure` output folder: its files and their columns.

The writer (ricepsd/api.py) and the readers (pipelines/photos.py) import these names, so a
column cannot be renamed on one side only. docs/contracts.md describes them.
"""
from __future__ import annotations

KERNELS_CSV = "kernels.csv"        # one row per kernel
IMAGES_CSV = "images.csv"          # one row per photo
PSD_CSV = "psd.csv"                # the number-fraction size distribution
SUMMARY_JSON = "summary.json"      # D10, D30, D60, CU, CC and the run's settings
ROI_FOLDER = "rois"                # ImageJ ROI sets, one .zip per photo (--imagej-rois)

KERNEL_COLUMNS = ["image", "kernel_id", "x_px", "y_px", "major_mm", "minor_mm", "feret_mm",
                  "min_feret_mm", "area_mm2", "aspect", "solidity", "split", "angle_deg"]
IMAGE_COLUMNS = ["image", "status", "error", "mm_per_px", "ref_side_px", "n_kernels", "n_edge",
                 "n_debris", "n_rejected", "seconds", "n_ref_candidates", "ref_candidates", "ref_rel_uncertainty",
                 "overlay", "rois"]
# --metric NAME -> the kernels.csv column that measures a kernel's size
METRIC_COLUMN = {"major": "major_mm", "feret": "feret_mm"}
WIDTH_COLUMN = "minor_mm"
