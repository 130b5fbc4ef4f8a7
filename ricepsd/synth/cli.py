"""``python -m ricepsd.synth``: regenerate the sample set or make one photo."""
from __future__ import annotations

import argparse

from .files import write_photo
from .materials import BACKGROUNDS
from .samples import AFTER_PROCESSES, make_sample_set
from .scene import make_photo


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ricepsd.synth",
                                 description="synthetic rice photos with exact truth")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("samples", help="regenerate the shipped sample set")
    s.add_argument("--out", default="sample_images")
    s.add_argument("--after-process", default="worn", choices=AFTER_PROCESSES,
                   help="worn: the shipped set (kernels worn by 8 %% of their volume); "
                        "broken: the same, with 25 %% of the after kernels broken")
    p = sub.add_parser("photo", help="make one photo")
    p.add_argument("path")
    p.add_argument("--px-per-mm", type=float, default=14.0)
    p.add_argument("--size", type=int, nargs=2, default=(2000, 1500), metavar=("W", "H"))
    p.add_argument("--n-kernels", type=int, default=150)
    p.add_argument("--length-mm", type=float, nargs=2, default=(6.6, 0.35))
    p.add_argument("--width-mm", type=float, nargs=2, default=(2.2, 0.12))
    p.add_argument("--colour", default="brown", choices=["brown", "white"])
    p.add_argument("--broken-fraction", type=float, default=0.0)
    p.add_argument("--wear-fraction", type=float, nargs=2, default=None, metavar=("MEAN", "SD"),
                   help="wear the kernels by this volume fraction (Firey's flow)")
    p.add_argument("--cluster-fraction", type=float, default=0.0)
    p.add_argument("--ref-shape", default="square", choices=["square", "strip", "disc", "none"])
    p.add_argument("--ref-mm", type=float, default=15.0)
    p.add_argument("--illumination", type=float, default=0.0)
    p.add_argument("--vignetting", type=float, default=0.0)
    p.add_argument("--noise-sd", type=float, default=0.0)
    p.add_argument("--blur-px", type=float, default=0.0)
    p.add_argument("--jpeg-quality", type=int, default=None)
    p.add_argument("--n-debris", type=int, default=0)
    p.add_argument("--border-kernels", type=int, default=0)
    p.add_argument("--distractors", action="store_true")
    p.add_argument("--broken-keep", default="random", choices=["larger", "smaller", "random"])
    p.add_argument("--max-cluster-size", type=int, default=3)
    p.add_argument("--strip-width-mm", type=float, default=5.0)
    p.add_argument("--n-refs", type=int, default=1, help="number of references of --ref-shape")
    p.add_argument("--scratches", type=int, default=0, help="thin bright scratches on the background")
    p.add_argument("--grain", type=float, default=0.0, help="fine grain of the background (sd, grey levels)")
    p.add_argument("--background", default="dark", choices=sorted(BACKGROUNDS))
    p.add_argument("--shadow", type=float, default=0.0)
    p.add_argument("--shading", type=float, default=0.15)
    p.add_argument("--exif-orientation", type=int, default=None, choices=range(1, 9))
    p.add_argument("--polygons", action="store_true", help="also write <stem>.polygons.npz")
    p.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.cmd == "samples":
        for path in make_sample_set(a.out, a.after_process):
            print(path)
        return 0
    photo = make_photo(px_per_mm=a.px_per_mm, size=tuple(a.size), n_kernels=a.n_kernels,
                       length_mm=tuple(a.length_mm), width_mm=tuple(a.width_mm),
                       colour=a.colour, broken_fraction=a.broken_fraction,
                       cluster_fraction=a.cluster_fraction,
                       ref_shape=None if a.ref_shape == "none" else a.ref_shape,
                       ref_mm=a.ref_mm, illumination=a.illumination, vignetting=a.vignetting,
                       noise_sd=a.noise_sd, blur_px=a.blur_px, jpeg_quality=a.jpeg_quality,
                       n_debris=a.n_debris, border_kernels=a.border_kernels,
                       distractors=a.distractors, broken_keep=a.broken_keep,
                       max_cluster_size=a.max_cluster_size, strip_width_mm=a.strip_width_mm,
                       n_refs=a.n_refs, scratches=a.scratches, grain=a.grain,
                       background=a.background, shadow=a.shadow, shading=a.shading,
                       wear_fraction=None if a.wear_fraction is None else tuple(a.wear_fraction),
                       seed=a.seed)
    print(write_photo(photo, a.path, exif_orientation=a.exif_orientation,
                      polygons=a.polygons))
    return 0


