"""The reference object (paper square, paper strip or metallic disc) and the
distractors (coin, bottle cap, label) that lie beside the kernels."""
from __future__ import annotations

import math

import numpy as np

from .materials import COLOURS
from .placement import Placer, place_rotated
from .raster import SceneObject
from .shapes import ellipse_polygon, rectangle_polygon

REF_SHAPES = ("square", "strip", "disc")


def place_reference(placer: Placer, ref_shape: str, ref_mm: float, strip_width_mm: float,
                    ppm: float, margin: float, rng: np.random.Generator
                    ) -> tuple[SceneObject, dict]:
    """Place one reference of ``ref_shape``; returns its object and its ``meta["ref"]`` entry."""
    if ref_shape == "square":
        ang, c, polys = place_rotated(placer, lambda a, c: [rectangle_polygon(ref_mm * ppm, ref_mm * ppm,
                                                                              angle=a, center=c)],
                                      "reference", rng, margin)
        obj = SceneObject("ref", polys[0], COLOURS["paper"])
        desc = {"shape": "square", "center_px": c, "corners_px": polys[0],
                "side_px": ref_mm * ppm, "angle_deg": math.degrees(-ang) % 90.0}
    elif ref_shape == "strip":
        ang, c, polys = place_rotated(placer, lambda a, c: [rectangle_polygon(ref_mm * ppm, strip_width_mm * ppm,
                                                                              angle=a, center=c)],
                                      "reference", rng, margin)
        obj = SceneObject("ref", polys[0], COLOURS["paper"])
        desc = {"shape": "strip", "center_px": c, "corners_px": polys[0],
                "length_px": ref_mm * ppm, "width_px": strip_width_mm * ppm,
                "width_mm": strip_width_mm, "angle_deg": math.degrees(-ang) % 180.0}
    else:
        r = 0.5 * ref_mm * ppm
        nv = max(256, int(2 * np.pi * r / 2))
        ang, c, polys = place_rotated(placer, lambda a, c: [ellipse_polygon(r, r, nv, angle=a, center=c)],
                                      "reference", rng, margin)
        obj = SceneObject("ref", polys[0], COLOURS["coin"], frame=(c[0], c[1], 0.0, r, r), style="coin")
        desc = {"shape": "disc", "center_px": c, "diameter_px": ref_mm * ppm, "n_vertices": nv}
    return obj, desc


def place_distractors(placer: Placer, ref_shape: str | None, ppm: float, margin: float,
                      rng: np.random.Generator) -> tuple[list[SceneObject], list[dict]]:
    """A dark metallic 22 mm coin (not beside a disc reference), a red 30 mm bottle
    cap with a white ring and a cream 30 x 16 mm label with dark text bars."""
    objs, descs = [], []
    items = []
    if ref_shape != "disc":
        items.append(("coin", 22.0, None))
    items += [("bottle_cap", 30.0, None), ("label", 30.0, 16.0)]
    for kind, a_mm, b_mm in items:
        if kind == "label":
            fn = (lambda a, c, a_mm=a_mm, b_mm=b_mm:
                  [rectangle_polygon(a_mm * ppm, b_mm * ppm, angle=a, center=c)])
        else:
            r = 0.5 * a_mm * ppm
            fn = lambda a, c, r=r: [ellipse_polygon(r, r, max(256, int(np.pi * r)), angle=a, center=c)]
        ang, c, polys = place_rotated(placer, fn, kind, rng, margin)
        if kind == "label":
            obj = SceneObject("distractor", polys[0], COLOURS["label"],
                              frame=(c[0], c[1], ang, 0.5 * a_mm * ppm, 0.5 * b_mm * ppm), style="label")
            desc = {"type": kind, "center_px": c, "length_mm": a_mm, "width_mm": b_mm,
                    "angle_deg": math.degrees(-ang) % 180.0, "corners_px": polys[0]}
        else:
            r = 0.5 * a_mm * ppm
            style = "coin" if kind == "coin" else "cap"
            colr = COLOURS["distractor_coin"] if kind == "coin" else COLOURS["cap"]
            obj = SceneObject("distractor", polys[0], colr, frame=(c[0], c[1], 0.0, r, r), style=style)
            desc = {"type": kind, "center_px": c, "diameter_mm": a_mm}
        objs.append(obj)
        descs.append(desc)
    return objs, descs
