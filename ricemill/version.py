"""The installed distribution's version, the one lookup every package's outputs record."""
from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=None)
def package_version(dist: str = "ricemill") -> str:
    """Version of an installed distribution ("unknown" when it is not installed, e.g. a
    source tree on sys.path without `pip install -e .`)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"
