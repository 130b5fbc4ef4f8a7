"""ricepsd: rice kernel sizes from photographs and their size distribution.

Public API::

    import ricepsd
    res = ricepsd.measure_images(["photos/"], out_dir="out")   # tables + summary
    res.kernels, res.images, res.psd, res.summary
    ricepsd.characteristic_sizes(sizes_mm)                     # D10, D30, D60, CU, CC
    ricepsd.analyze(rgb_array)                                 # one photo in memory
"""
try:
    from importlib.metadata import version as _v
    __version__ = _v("ricemill")
except Exception:  # pragma: no cover - not installed
    __version__ = "0.0.0"

from .api import MeasureResult, measure_images  # noqa: E402
from .core import MeasureOptions, analyze  # noqa: E402
from .distribution import binned_characteristic_sizes, characteristic_sizes, histogram, summarize  # noqa: E402

__all__ = ["measure_images", "MeasureResult", "analyze", "MeasureOptions", "characteristic_sizes",
           "binned_characteristic_sizes", "histogram", "summarize", "__version__"]
