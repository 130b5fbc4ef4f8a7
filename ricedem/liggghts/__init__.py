"""LIGGGHTS-PUBLIC path for large mills (issue 6): export a scene as an input deck
and read the deck's dumps back into the same tables as ``ricedem simulate``.

* :func:`export_scene` (``ricedem export liggghts SCENE --out DIR``) writes ``in.ricemill``,
  ``particles.data``, ``meshes/*.stl`` and ``ricemill_export.json`` (what the analysis needs);
* :func:`analyze_dir` (``ricedem analyze liggghts DIR``) parses the atom and contact dumps and
  writes regions.csv, porosity.csv, velocity_pdf.csv, timeseries.csv, grain_wear.csv,
  particles_final.csv and summary.json with the project's own statistics (ricedem.stats).

See docs/liggghts.md for the model mapping and the cross-check against ricedem.
"""
from .analyze import AnalyzeError, analyze_dir, read_dump_frames
from .export import ExportError, export_scene, find_liggghts

__all__ = ["ExportError", "AnalyzeError", "export_scene", "analyze_dir", "read_dump_frames",
           "find_liggghts"]
