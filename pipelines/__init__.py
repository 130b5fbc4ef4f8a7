"""pipelines: photos + DEM -> evidence -> verdict -> report (``ricemill validate``).

Public API::

    from pipelines import Options, validate
    res = validate(Options(before="b", after="a", dem=["sweep"], out="report"))
    res["verdict"]["dominant_mechanism"]      # abrasion | fragmentation | inconclusive

The pure parts work on arrays: :mod:`pipelines.evidence` (the numbers with
their uncertainty), :mod:`pipelines.verdict` (the written rules),
:mod:`pipelines.wear` (wear geometry).  :mod:`pipelines.synthetic` writes
inputs with known answers.
"""
from .errors import InputError
from .validate import Options, check
from .validate import run as validate

__all__ = ["Options", "validate", "check", "InputError"]
