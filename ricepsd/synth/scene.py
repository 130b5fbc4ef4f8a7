"""One synthetic photo: the scene (kernels, reference, distractors, debris on
a surface) laid out without overlaps, its exact truth, and its image through
the camera."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ricemill.jsonutil import to_jsonable

from ..synth_wear import kernel_axis, revolved_volume
from .backgrounds import background_colour, board_image, cast_shadow, paper_grain, scratch_layer
from .camera import light, sensor
from .kernels import break_outline, build_cluster, draw_size, kernel_local, kernel_outline, wear_kernels
from .materials import COLOURS
from .placement import Placer, inside, touches_border, visible_fraction
from .raster import SceneObject, composite, render_coverage
from .references import place_distractors, place_reference
from .shapes import ccw, polygon_truth, rotation, transform


@dataclass
class SynthPhoto:
    """A generated photo.

    ``image``: H x W x 3 uint8, **RGB** order.  ``truth``: one row per
    kernel (see :func:`make_photo`).  ``meta``: scale, reference object,
    debris, distractors, clusters and every parameter (JSON-serialisable).
    ``polygons``: the exact kernel outlines in pixel coordinates,
    ``polygons[kernel_id]`` an (N, 2) array of (x, y); :func:`coverage`
    turns one into an exact fractional mask."""
    image: np.ndarray
    truth: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)
    polygons: list = field(default_factory=list)
    jpeg_bytes: bytes | None = field(default=None, repr=False)


TRUTH_COLUMNS = [
    "kernel_id", "x_px", "y_px", "major_px", "minor_px", "feret_px",
    "min_feret_px", "area_px2", "major_mm", "minor_mm", "feret_mm",
    "min_feret_mm", "area_mm2", "angle_deg", "broken", "cluster_id",
    "touches_border", "major_ij_px", "minor_ij_px", "major_ij_mm",
    "minor_ij_mm", "feret_angle_deg", "perimeter_px", "solidity",
    "length_mm", "width_mm", "visible_fraction",
]


WEAR_COLUMNS = ["length0_mm", "width0_mm", "volume0_mm3", "volume_mm3", "wear_fraction"]


def make_photo(*, px_per_mm: float = 14.0, size: tuple[int, int] = (2000, 1500),
               n_kernels: int = 150, length_mm=(6.6, 0.35), width_mm=(2.2, 0.12),
               colour: str = "brown", broken_fraction: float = 0.0,
               broken_keep: str = "random", cluster_fraction: float = 0.0,
               max_overlap_mm: float = 0.1, max_cluster_size: int = 3,
               ref_shape: str | None = "square", ref_mm: float = 15.0,
               strip_width_mm: float = 5.0,
               illumination: float = 0.0, vignetting: float = 0.0,
               noise_sd: float = 0.0, blur_px: float = 0.0,
               jpeg_quality: int | None = None, n_debris: int = 0,
               border_kernels: int = 0, distractors: bool = False,
               shading: float = 0.15, brightness_sd: float = 0.04,
               background_texture: float = 2.0, background="dark",
               shadow: float = 0.0, shadow_angle_deg: float = 45.0,
               shadow_offset_mm: float = 0.3, shadow_blur_mm: float = 0.3,
               min_gap_mm: float = 0.5, wear_fraction=None, n_refs: int = 1,
               scratches: int = 0, grain: float = 0.0,
               n_vertices: int = 256, seed: int = 0) -> SynthPhoto:
    """Generate one synthetic photo of rice kernels with exact truth.

    Parameters (lengths in mm unless named ``_px``):

    - ``px_per_mm``: exact scale of the photo; ``size``: ``(W, H)`` pixels.
    - ``n_kernels``: total kernels, including clustered and border ones.
    - ``length_mm``, ``width_mm``: ``(mean, sd)`` of a normal distribution
      truncated at +-3 sd; ``length`` is the kernel's extent along its own
      axis and ``width`` across it, before breaking (see
      :func:`kernel_outline`; truth columns ``length_mm``, ``width_mm``).
    - ``colour``: ``"brown"`` (tan brown rice), ``"white"`` (milled) or an
      RGB tuple.  ``brightness_sd``: per-kernel brightness spread;
      ``shading``: relative darkening from kernel centre to edge.
    - ``wear_fraction``: ``None`` (default) or ``(mean, sd)``: kernels drawn
      from ``length_mm``/``width_mm`` are then worn by Firey's
      Gauss-curvature flow (:func:`wear_kernels`,
      :mod:`ricepsd.synth_wear`), each losing a fraction of its volume (as
      a body of revolution about its long axis) drawn from N(mean, sd)
      truncated at +-3 sd, rescaled so that the photo's kernels together
      lose exactly ``mean`` of their volume.  Adds the truth columns
      ``length0_mm, width0_mm`` (drawn size), ``volume0_mm3`` (drawn
      kernel), ``volume_mm3`` (the rendered outline), ``wear_fraction``
      (removed by wear), ``meta["wear"]`` and ``params["wear_fraction"]``.
    - ``broken_fraction``: fraction of kernels cut by a random chord (after
      wear; with ``wear_fraction`` the drawn and worn kernels do not
      depend on it); ``broken_keep``: ``"larger"``, ``"smaller"`` or
      ``"random"`` piece.
    - ``cluster_fraction``: fraction of kernels placed in touching clusters
      of 2 to ``max_cluster_size`` (default 3; sizes drawn with weights
      1/(s-1)^2, so mostly pairs), each kernel side by side with, end to end
      with or at an angle to one already in the cluster, overlapping by
      0 to ``max_overlap_mm`` (30 % exactly touching).  Free kernels keep at
      least ``min_gap_mm`` from each other and from other objects.
    - ``ref_shape``: ``"square"`` (white paper, side ``ref_mm``),
      ``"strip"`` (white paper ``ref_mm`` x ``strip_width_mm``), ``"disc"``
      (grey metallic coin of diameter ``ref_mm``) or ``None``; random angle
      and position, fully inside the frame.  ``n_refs``: that many references
      of that shape and size (two 100 mm ruler strips of a flatbed scan:
      ``ref_shape="strip", ref_mm=100, n_refs=2``), listed in
      ``meta["refs"]`` (``meta["ref"]`` is the first).
    - ``illumination``: gain falls linearly from 1 to ``1 - illumination``
      across the frame in a random direction; ``vignetting``: gain
      ``1 - vignetting * (r / r_corner)^2``.
    - ``blur_px``: Gaussian PSF sigma in pixels (applied before noise);
      ``noise_sd``: Gaussian sensor noise sd in grey levels (per channel);
      ``jpeg_quality``: encode/decode through JPEG at that quality.
    - ``n_debris``: bright dust specks, 0.1-0.28 mm across (at least 1.5 px),
      away from everything else; listed in ``meta["debris"]``.
    - ``border_kernels``: that many kernels cut by the image border (flag
      ``touches_border``; their truth is the whole kernel, with
      ``visible_fraction`` the part inside the frame).  All other objects
      stay at least ``min_gap_mm`` + 2 px inside the frame, so exactly these
      kernels touch the border.
    - ``distractors``: add a coin (not when ``ref_shape == "disc"``), a red
      bottle cap with a ring, and a cream label with dark text bars
      (``meta["distractors"]``).
    - ``background``: ``"dark"`` (default), ``"black_cloth"``,
      ``"blue_paper"`` or an RGB tuple; ``background_texture``: amplitude
      (grey levels) of its low-frequency unevenness.
    - ``scratches``: that many thin bright scratches on the surface, under
      every object (lines and arcs 0.3-30 mm long, 1-3 px wide, 10-150 grey
      levels at their brightest, fading in and out along their length, see
      :func:`ricepsd.synth.backgrounds.scratch_layer`; ``meta["scratches"]``);
      ``grain``: standard deviation (grey levels) of a fine surface grain,
      correlated over about a pixel.
    - ``shadow``: strength (0-1) of a soft shadow every object casts on the
      background, ``shadow_offset_mm`` towards ``shadow_angle_deg`` (image
      frame, y down), blurred by ``shadow_blur_mm``.
    - ``seed``: every random stream derives from it; kernel sizes and shapes
      do not change when only degradations are changed.

    ``truth`` columns (pixel units use the convention of the module
    docstring): ``kernel_id, x_px, y_px`` (centroid), ``major_px,
    minor_px`` (equal-second-moment ellipse), ``feret_px, min_feret_px,
    area_px2``, the same in mm, ``angle_deg``, ``broken``, ``cluster_id``
    (-1 if free), ``touches_border``, plus ``major_ij_*``/``minor_ij_*``
    (ImageJ's area-equalised ellipse), ``feret_angle_deg, perimeter_px,
    solidity, length_mm, width_mm`` (the kernel's extent along / across its
    own axis, after wear, before breaking), ``visible_fraction``; with
    ``wear_fraction`` also the columns listed there.
    """
    params = dict(px_per_mm=px_per_mm, size=list(size), n_kernels=n_kernels,
                  length_mm=list(np.atleast_1d(length_mm)), width_mm=list(np.atleast_1d(width_mm)),
                  colour=colour, broken_fraction=broken_fraction, broken_keep=broken_keep,
                  cluster_fraction=cluster_fraction, max_overlap_mm=max_overlap_mm,
                  max_cluster_size=max_cluster_size,
                  ref_shape=ref_shape, ref_mm=ref_mm, strip_width_mm=strip_width_mm,
                  illumination=illumination, vignetting=vignetting, noise_sd=noise_sd,
                  blur_px=blur_px, jpeg_quality=jpeg_quality, n_debris=n_debris,
                  border_kernels=border_kernels, distractors=distractors, shading=shading,
                  brightness_sd=brightness_sd, background_texture=background_texture,
                  background=background if isinstance(background, str) else list(background),
                  shadow=shadow, shadow_angle_deg=shadow_angle_deg,
                  shadow_offset_mm=shadow_offset_mm, shadow_blur_mm=shadow_blur_mm,
                  min_gap_mm=min_gap_mm, n_refs=n_refs, scratches=scratches, grain=grain,
                  n_vertices=n_vertices, seed=seed)
    if wear_fraction is not None:
        params["wear_fraction"] = [float(v) for v in np.atleast_1d(wear_fraction)]
    if px_per_mm <= 0:
        raise ValueError("px_per_mm must be positive")
    if ref_shape not in ("square", "strip", "disc", None):
        raise ValueError("ref_shape must be 'square', 'strip', 'disc' or None")
    if ref_shape is not None and not ref_mm > 0:
        raise ValueError("ref_mm must be positive")
    if int(n_refs) < 1:
        raise ValueError("n_refs must be at least 1")
    if int(scratches) < 0 or grain < 0:
        raise ValueError("scratches and grain must not be negative")
    W, H = int(size[0]), int(size[1])
    n_kernels = int(n_kernels)
    border_kernels = int(border_kernels)
    if border_kernels > n_kernels:
        raise ValueError("border_kernels exceeds n_kernels")
    ppm = float(px_per_mm)
    names = ["sizes", "shapes", "broken", "clusters", "place", "ref", "distract",
             "debris", "look", "light", "noise", "background", "wear", "scratches"]
    rngs = dict(zip(names, (np.random.default_rng(s)
                            for s in np.random.SeedSequence(seed).spawn(len(names)))))

    bg_col = background_colour(background)
    if isinstance(colour, str):
        if colour not in ("brown", "white"):
            raise ValueError("colour must be 'brown', 'white' or an RGB tuple")
        base_col = np.array(COLOURS[colour])
    else:
        base_col = np.asarray(colour, dtype=np.float64)

    # --- kernels in their own frames (mm) ---------------------------------
    Ls = draw_size(rngs["sizes"], length_mm, n_kernels)
    Ws = draw_size(rngs["sizes"], width_mm, n_kernels)
    Ws = np.minimum(Ws, 0.9 * Ls)
    is_broken = rngs["broken"].random(n_kernels) < broken_fraction
    local = []
    wear = None
    if wear_fraction is None:
        for k in range(n_kernels):
            local.append(kernel_local(rngs["shapes"], Ls[k], Ws[k], bool(is_broken[k]),
                                            broken_keep, n_vertices))
        Lt, Wt = Ls, Ws
    else:
        # outlines, wear fractions and worn outlines do not depend on
        # broken_fraction: the chords come from the wear stream, after the
        # fractions
        drawn = [kernel_outline(Ls[k], Ws[k], n_vertices=n_vertices, rng=rngs["shapes"])
                 for k in range(n_kernels)]
        worn, wear = wear_kernels(drawn, wear_fraction, rngs["wear"], n_vertices=n_vertices)
        Lt = np.array([np.ptp(p[:, 0]) for p in worn])
        Wt = np.array([np.ptp(p[:, 1]) for p in worn])
        axes = [kernel_axis(p)[:2] for p in drawn]
        vol = wear["volume"].copy()
        for k in range(n_kernels):
            p = worn[k]
            if is_broken[k]:
                p = break_outline(p, rngs["wear"], keep=broken_keep)
                vol[k] = revolved_volume(p, axes[k])
            local.append(p)

    gap_px = max(min_gap_mm * ppm, 3.0)
    margin = gap_px + 2.0
    placer = Placer(H, W, gap_px)
    rp = rngs["place"]
    objs: list[SceneObject] = []
    meta: dict[str, Any] = {"px_per_mm": ppm, "mm_per_px": 1.0 / ppm, "ref_shape": ref_shape,
                            "ref_mm": ref_mm if ref_shape else None, "seed": seed,
                            "size": [W, H], "coordinate_convention":
                            "x right (columns), y down (rows); pixel (row i, col j) "
                            "covers [j, j+1] x [i, i+1], centre (j+0.5, i+0.5)",
                            "params": params}

    # --- reference object ---------------------------------------------------
    if ref_shape is not None:
        refs = []
        for _ in range(int(n_refs)):
            obj, desc = place_reference(placer, ref_shape, ref_mm, strip_width_mm, ppm,
                                        margin + 2 * ppm, rngs["ref"])
            objs.append(obj)
            refs.append(desc)
        meta["ref"] = refs[0]
        if n_refs > 1:
            meta["refs"] = refs

    # --- distractors --------------------------------------------------------
    meta["distractors"] = []
    if distractors:
        more, meta["distractors"] = place_distractors(placer, ref_shape, ppm, margin + 2 * ppm,
                                                      rngs["distract"])
        objs += more

    # --- kernels --------------------------------------------------------------
    n_border = border_kernels
    n_clustered = int(round(cluster_fraction * n_kernels))
    n_clustered = min(n_clustered, n_kernels - n_border)
    if n_clustered == 1:
        n_clustered = 2 if n_kernels - n_border >= 2 else 0
    maxc = int(max_cluster_size)
    if maxc < 2:
        raise ValueError("max_cluster_size must be at least 2")
    if maxc == 2 and n_clustered % 2:
        n_clustered -= 1
    order = np.arange(n_kernels)
    # cluster sizes 2..max_cluster_size, weights 1/(s-1)^2 (mostly pairs)
    rc = rngs["clusters"]
    allowed = np.arange(2, maxc + 1)
    wts = 1.0 / (allowed - 1.0) ** 2
    wts /= wts.sum()
    groups = []
    remaining = n_clustered
    while remaining > 0:
        s = int(rc.choice(allowed, p=wts))
        if s >= remaining:
            s = remaining
        elif remaining - s == 1:
            s = s + 1 if s + 1 <= maxc else s - 1
        groups.append(s)
        remaining -= s
    kernel_records = [None] * n_kernels        # (poly_px, angle, centre_px, cluster_id)
    idx = 0
    clusters_meta = []
    # clusters first (they are the hardest to fit)
    for gid, gsize in enumerate(groups):
        ids = list(order[idx:idx + gsize])
        idx += gsize
        members = [(local[i], Lt[i], Wt[i]) for i in ids]
        group, contacts = build_cluster(rc, members, max_overlap_mm)
        for _ in range(2000):
            phi = rp.uniform(0, 2 * np.pi)
            c = np.array([rp.uniform(0, W), rp.uniform(0, H)])
            polys = [transform(g[0], phi, c / ppm, 1.0) * ppm for g in group]
            if inside(polys, W, H, margin) and placer.free(polys):
                placer.add(polys)
                break
        else:
            raise ValueError("could not place a touching cluster; enlarge size or lower n_kernels")
        for (gp, gang, gc), kid, poly in zip(group, ids, polys):
            centre = (rotation(phi) @ gc) * ppm + c
            kernel_records[kid] = (poly, gang + phi, centre, gid)
        clusters_meta.append({"cluster_id": gid, "kernel_ids": [int(i) for i in ids],
                              "contacts": [{"a": int(ids[ct["a"]]), "b": int(ids[ct["b"]]),
                                            "mode": ct["mode"], "overlap_mm": ct["overlap_mm"]}
                                           for ct in contacts]})
    # border kernels
    for _k in range(n_border):
        kid = int(order[idx])
        idx += 1
        for _ in range(5000):
            ang = rp.uniform(0, 2 * np.pi)
            side = int(rp.integers(0, 4))
            L = Lt[kid] * ppm
            off = rp.uniform(-0.3, 0.3) * L
            if side == 0:
                c = np.array([off, rp.uniform(L, H - L)])
            elif side == 1:
                c = np.array([W - off, rp.uniform(L, H - L)])
            elif side == 2:
                c = np.array([rp.uniform(L, W - L), off])
            else:
                c = np.array([rp.uniform(L, W - L), H - off])
            poly = transform(local[kid], ang, c / ppm) * ppm
            if not touches_border(poly, W, H):
                continue
            vf = visible_fraction(poly, W, H)
            if vf < 0.2 or vf > 0.98:
                continue
            if placer.free([poly]):
                placer.add([poly])
                kernel_records[kid] = (poly, ang, c, -1)
                break
        else:
            raise ValueError("could not place a border kernel")
    # free kernels
    for kid in order[idx:]:
        kid = int(kid)
        for _ in range(2000):
            ang = rp.uniform(0, 2 * np.pi)
            c = np.array([rp.uniform(0, W), rp.uniform(0, H)])
            poly = transform(local[kid], ang, c / ppm) * ppm
            if inside([poly], W, H, margin) and placer.free([poly]):
                placer.add([poly])
                kernel_records[kid] = (poly, ang, c, -1)
                break
        else:
            raise ValueError(f"could not place kernel {kid} of {n_kernels}; "
                             "enlarge size, lower n_kernels or min_gap_mm")

    # kernel appearance
    rl = rngs["look"]
    rows = []
    for kid in range(n_kernels):
        poly, ang, centre, gid = kernel_records[kid]
        bright = float(np.clip(rl.normal(1.0, brightness_sd), 0.75, 1.2))
        tint = rl.normal(0.0, 0.006 if colour != "brown" else 0.02, 3)
        col = tuple(np.clip(base_col * bright * (1.0 + tint), 0, 255))
        objs.append(SceneObject("kernel", poly, col,
                         frame=(centre[0], centre[1], ang, 0.5 * Lt[kid] * ppm, 0.5 * Wt[kid] * ppm),
                         shading=shading, style="kernel"))
        tr = polygon_truth(poly)
        tb = touches_border(poly, W, H)
        row = {
            "kernel_id": kid, "x_px": tr["cx"], "y_px": tr["cy"],
            "major_px": tr["major"], "minor_px": tr["minor"], "feret_px": tr["feret"],
            "min_feret_px": tr["min_feret"], "area_px2": tr["area"],
            "major_mm": tr["major"] / ppm, "minor_mm": tr["minor"] / ppm,
            "feret_mm": tr["feret"] / ppm, "min_feret_mm": tr["min_feret"] / ppm,
            "area_mm2": tr["area"] / ppm ** 2, "angle_deg": tr["angle_deg"],
            "broken": bool(is_broken[kid]), "cluster_id": int(gid), "touches_border": tb,
            "major_ij_px": tr["major_ij"], "minor_ij_px": tr["minor_ij"],
            "major_ij_mm": tr["major_ij"] / ppm, "minor_ij_mm": tr["minor_ij"] / ppm,
            "feret_angle_deg": tr["feret_angle_deg"], "perimeter_px": tr["perimeter"],
            "solidity": tr["solidity"], "length_mm": float(Lt[kid]), "width_mm": float(Wt[kid]),
            "visible_fraction": visible_fraction(poly, W, H) if tb else 1.0,
        }
        if wear is not None:
            row.update(length0_mm=float(Ls[kid]), width0_mm=float(Ws[kid]),
                       volume0_mm3=float(wear["volume0"][kid]), volume_mm3=float(vol[kid]),
                       wear_fraction=float(wear["fraction"][kid]))
        rows.append(row)
    truth = pd.DataFrame(rows, columns=TRUTH_COLUMNS + (WEAR_COLUMNS if wear is not None else []))

    # --- debris ---------------------------------------------------------------
    rdb = rngs["debris"]
    debris = []
    for _k in range(int(n_debris)):
        for _ in range(5000):
            dmm = rdb.uniform(max(0.10, 1.5 / ppm), max(0.28, 1.6 / ppm))
            r = 0.5 * dmm * ppm
            nv = int(rdb.integers(7, 13))
            t = np.sort(rdb.uniform(0, 2 * np.pi, nv))
            rad = r * rdb.uniform(0.75, 1.15, nv)
            c = np.array([rdb.uniform(0, W), rdb.uniform(0, H)])
            poly = c + np.column_stack([rad * np.cos(t), rad * np.sin(t)])
            if inside([poly], W, H, margin) and placer.free([poly]):
                placer.add([poly])
                break
        else:
            raise ValueError("could not place debris")
        b = rdb.uniform(0.85, 1.0)
        objs.append(SceneObject("debris", ccw(poly), tuple(np.array(COLOURS["dust"]) * b)))
        tr = polygon_truth(poly)
        debris.append({"x_px": tr["cx"], "y_px": tr["cy"], "area_px2": tr["area"],
                       "feret_mm": tr["feret"] / ppm})
    meta["n_debris"] = len(debris)
    meta["debris"] = debris
    meta["clusters"] = clusters_meta
    meta["n_kernels"] = n_kernels
    meta["n_border"] = int(truth["touches_border"].sum())
    meta["n_clustered"] = int((truth["cluster_id"] >= 0).sum())
    meta["n_broken"] = int(truth["broken"].sum())
    if wear is not None:
        meta["wear"] = {
            "process": "Firey (1974) Gauss-curvature flow v = c K of the kernel as a body "
                       "of revolution about its long axis",
            "volume_definition": "pi * integral |rho| dA over the outline (mean of its two "
                                 "halves revolved), rho = distance from the kernel's longest "
                                 "chord before wear",
            "wear_fraction": [float(v) for v in np.atleast_1d(wear_fraction)],
            "removed_volume_fraction": wear["removed_fraction"],
            "volume0_mm3": float(wear["volume0"].sum()),
            "volume_worn_mm3": float(wear["volume"].sum()),
        }

    # --- image formation ----------------------------------------------------------
    img = board_image(H, W, bg_col, background, background_texture, rngs["background"])
    if grain > 0 or scratches > 0:
        rs = rngs["scratches"]
        if grain > 0:
            img += paper_grain(H, W, grain, rs)[..., None]
        if scratches > 0:
            layer, meta["scratches"] = scratch_layer(H, W, int(scratches), ppm, rs)
            img += layer[..., None]
    bg_img = img.copy() if shadow > 0 else None
    alpha = np.zeros((H, W), dtype=np.float32) if shadow > 0 else None
    for obj in objs:
        composite(img, obj, alpha)
    if shadow > 0:
        cast_shadow(img, bg_img, alpha, shadow, shadow_angle_deg, shadow_offset_mm * ppm,
                    shadow_blur_mm * ppm)
    direction = light(img, illumination, vignetting, rngs["light"])
    if direction is not None:
        meta["illumination_direction_deg"] = direction
    out, jpeg_bytes = sensor(img, blur_px, noise_sd, jpeg_quality, rngs["noise"])
    return SynthPhoto(image=out, truth=truth, meta=to_jsonable(meta),
                      polygons=[kernel_records[k][0] for k in range(n_kernels)],
                      jpeg_bytes=jpeg_bytes)


def kernel_labels(photo: SynthPhoto, threshold: float = 0.5) -> np.ndarray:
    """Ideal label image: ``kernel_id + 1`` where a kernel covers at least
    ``threshold`` of a pixel, 0 elsewhere (in overlaps the kernel drawn
    later, i.e. on top, wins, as in the photo)."""
    H, W = photo.image.shape[:2]
    lab = np.zeros((H, W), dtype=np.int32)
    for kid, poly in enumerate(photo.polygons):
        cov, (r0, c0) = render_coverage(poly)
        ph, pw = cov.shape
        rs, cs = max(r0, 0), max(c0, 0)
        re, ce = min(r0 + ph, H), min(c0 + pw, W)
        if re <= rs or ce <= cs:
            continue
        m = cov[rs - r0:re - r0, cs - c0:ce - c0] >= threshold
        lab[rs:re, cs:ce][m] = kid + 1
    return lab


