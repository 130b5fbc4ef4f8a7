"""Loading a scene's plugin callables (a wall's ``builder``, an observer's ``factory``).

A scene file names them as ``module:function``. Scene files and run folders
are passed between people, and importing a module runs its code, so only
ricedem's own modules load by default; anything else needs an explicit
opt-in: ``ricedem simulate --allow-plugins`` or the environment variable
``RICEDEM_ALLOW_PLUGINS=1``. The refusal names both.
"""
from __future__ import annotations

import importlib
import os

ENV = "RICEDEM_ALLOW_PLUGINS"
OWN_PREFIX = "ricedem."


class PluginError(ValueError):
    """A plugin callable that cannot or may not be loaded."""


def allowed() -> bool:
    return os.environ.get(ENV, "").strip().lower() in ("1", "true", "yes")


def _own(module: str) -> bool:
    return module.startswith(OWN_PREFIX)


def builtin_hook(spec: str, name: str, what: str):
    """The attribute ``name`` (e.g. a ``check_params`` hook) of the module that ``spec`` names,
    when that is one of ricedem's own; None for code from outside ricedem (never imported here)
    or a module without it."""
    mod = str(spec).partition(":")[0]
    if not _own(mod):
        return None
    try:
        return getattr(importlib.import_module(mod), name, None)
    except ImportError as exc:
        raise PluginError(f"{what}: cannot load {spec!r}: {exc}") from None


def load_callable(spec: str, what: str):
    """The callable named ``module:function``; one line naming ``what`` when refused or missing."""
    mod, _, fn = str(spec).partition(":")
    if not (_own(mod) or allowed()):
        raise PluginError(f"{what}: {spec!r} is code from outside ricedem and is not run by default; if you "
                          f"trust this scene file, pass --allow-plugins or set {ENV}=1")
    try:
        return getattr(importlib.import_module(mod), fn)
    except (ImportError, AttributeError) as exc:
        raise PluginError(f"{what}: cannot load {spec!r}: {exc}") from None
