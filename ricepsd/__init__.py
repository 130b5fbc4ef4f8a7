"""ricepsd: rice kernel sizes from photographs and their size distribution.

Public API::

    import ricepsd
    res = ricepsd.measure_images(["photos/"], out_dir="out")   # tables + summary
    res.kernels, res.images, res.psd, res.summary
    ricepsd.characteristic_sizes(sizes_mm)                     # D10, D30, D60, CU, CC
    ricepsd.analyze(rgb_array)                                 # one photo in memory

The attributes are imported on first use, so that ``import ricepsd.cli`` (and
``ricepsd --help``) does not load OpenCV, scikit-image, numba or pandas.
"""
from ricemill.version import package_version

__version__ = package_version()

_LAZY = {
    "measure_images": "api", "MeasureResult": "api",
    "analyze": "core", "MeasureOptions": "core",
    "characteristic_sizes": "distribution", "binned_characteristic_sizes": "distribution",
    "histogram": "distribution", "summarize": "distribution",
}

__all__ = ["measure_images", "MeasureResult", "analyze", "MeasureOptions", "characteristic_sizes",
           "binned_characteristic_sizes", "histogram", "summarize", "__version__"]


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'ricepsd' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
