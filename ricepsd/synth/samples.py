"""The shipped sample set and the hard cases, as ``make_photo`` keyword sets."""
from __future__ import annotations

from pathlib import Path

from .files import write_photo
from .scene import make_photo


SAMPLE_SEED = 20240601

# The shipped experiment: 120 g of brown rice milled 60 s, 8 % of the mass
# removed (the seed paper's milling degree).  Per kernel the removed volume
# fraction has a 25 % coefficient of variation (an assumption: kernels
# spend unequal times in the abrasive zone); the photo's total is the mean.
SAMPLE_WEAR_FRACTION = (0.08, 0.02)
# share of broken kernels in the after set of ``after_process="broken"``
SAMPLE_BROKEN_FRACTION = 0.25
AFTER_PROCESSES = ("worn", "broken")


def sample_set_specs(after_process: str = "worn") -> list[tuple[str, str, dict]]:
    """(subfolder, file name, make_photo kwargs) of the shipped sample set.

    before: brown rice, length N(6.6, 0.35) mm, width N(2.2, 0.12) mm.
    after: milled white rice, kernels drawn from the same distribution
    (seeds of their own), then worn by Firey's Gauss-curvature flow with
    ``wear_fraction=SAMPLE_WEAR_FRACTION`` (8 % of the volume removed in
    each photo, N(0.08, 0.02) per kernel).  ``after_process="broken"``
    (not shipped) also breaks ``SAMPLE_BROKEN_FRACTION`` (25 %) of the worn
    kernels by a random chord (a random piece kept).  Three photos each,
    2400 x 1800 px, 14-18 px/mm, 150-170 kernels, a rotated 15 mm paper
    square, uneven light, vignetting, noise, slight blur, a few touching
    pairs/triples, a few dust specks, JPEG quality 88."""
    if after_process not in AFTER_PROCESSES:
        raise ValueError(f"after_process must be one of {', '.join(AFTER_PROCESSES)}")
    common = dict(size=(2400, 1800), ref_shape="square", ref_mm=15.0,
                  illumination=0.25, vignetting=0.15, noise_sd=2.5, blur_px=0.7,
                  jpeg_quality=88, cluster_fraction=0.06, n_debris=6, border_kernels=2,
                  length_mm=(6.6, 0.35), width_mm=(2.2, 0.12))
    after = dict(colour="white", wear_fraction=SAMPLE_WEAR_FRACTION)
    if after_process == "broken":
        after["broken_fraction"] = SAMPLE_BROKEN_FRACTION
    shots = [(16.0, 170), (14.0, 160), (18.0, 150)]
    specs = []
    for sub, extra, off in (("before", dict(colour="brown"), 0), ("after", after, 100)):
        for k, (ppm, n) in enumerate(shots):
            kw = dict(common, px_per_mm=ppm, n_kernels=n, seed=SAMPLE_SEED + off + k, **extra)
            specs.append((sub, f"{sub}_{k + 1}.jpg", kw))
    return specs


# A flatbed scan of paddy rice on a scratched black board: 300 dpi, 5100 x 3500
# px (17.9 MP, 432 x 296 mm), two white 100 x 10 mm ruler strips as the
# reference, 300 kernels of N(8.8, 0.5) x N(2.6, 0.15) mm, 3000 scratches and a
# fine grain on the board, a scanner's slight blur and noise, JPEG quality 90.
SCAN_18MP = dict(px_per_mm=300 / 25.4, size=(5100, 3500), n_kernels=300,
                 length_mm=(8.8, 0.5), width_mm=(2.6, 0.15), ref_shape="strip", ref_mm=100.0,
                 strip_width_mm=10.0, n_refs=2, scratches=3000, grain=1.5,
                 noise_sd=2.0, blur_px=0.7, jpeg_quality=90)


def hard_case_specs() -> dict[str, dict]:
    """``make_photo`` keyword sets for the cases issue 2 asks the measuring
    side to handle (for benchmarks and tests; each has its own seed)."""
    real = dict(illumination=0.3, vignetting=0.2, noise_sd=3.0, blur_px=0.8, jpeg_quality=85)
    base = dict(size=(2000, 1500), n_kernels=150, **real)
    return {
        "separated_14ppm": dict(base, px_per_mm=14.0, seed=101),
        "separated_12ppm_white": dict(base, px_per_mm=12.0, colour="white", seed=102),
        "low_res_7ppm": dict(base, px_per_mm=7.0, size=(1200, 900), n_kernels=120, seed=103),
        "clusters": dict(base, px_per_mm=14.0, cluster_fraction=0.5, seed=104),
        "clusters_7ppm": dict(base, px_per_mm=7.0, size=(1200, 900), n_kernels=120,
                              cluster_fraction=0.5, seed=105),
        "broken": dict(base, px_per_mm=14.0, broken_fraction=0.3, colour="white", seed=106),
        "debris_border": dict(base, px_per_mm=14.0, n_debris=20, border_kernels=8, seed=107),
        "distractors": dict(base, px_per_mm=10.0, n_kernels=120, distractors=True, seed=108),
        "ref_strip": dict(base, px_per_mm=14.0, ref_shape="strip", ref_mm=50.0,
                          strip_width_mm=8.0, seed=109),
        "ref_disc": dict(base, px_per_mm=14.0, ref_shape="disc", ref_mm=24.0, seed=110),
        "no_ref": dict(base, px_per_mm=14.0, ref_shape=None, seed=111),
        "blue_paper_shadow": dict(base, px_per_mm=14.0, colour="white", background="blue_paper",
                                  shadow=0.5, illumination=0.5, broken_fraction=0.2,
                                  cluster_fraction=0.1, ref_shape=None, seed=112),
        "clean_20ppm": dict(size=(2000, 1500), n_kernels=150, px_per_mm=20.0, shading=0.0,
                            brightness_sd=0.0, background_texture=0.0, seed=113),
        "speed_12mp": dict(real, size=(4000, 3000), px_per_mm=20.0, n_kernels=300,
                           cluster_fraction=0.1, seed=114),
        "scan_18mp_scratched": dict(SCAN_18MP, seed=115),
    }


def make_sample_set(out, after_process: str = "worn") -> list[Path]:
    """Write the sample set under ``out`` (before/, after/):
    ``after_process="worn"`` is the shipped set, ``"broken"`` the same with
    a quarter of the after kernels broken (see :func:`sample_set_specs`)."""
    out = Path(out)
    paths = []
    for sub, name, kw in sample_set_specs(after_process):
        photo = make_photo(**kw)
        paths.append(write_photo(photo, out / sub / name))
    return paths


