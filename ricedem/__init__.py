"""ricedem: a verified Numba DEM engine (spheres, multi-sphere clumps, Hertz-Mindlin, meshes).

Public API: `load_scene`, `Simulation`, `ContactSample`, `TriMesh` (see docs/engine_api.md).
"""
from .engine import ContactSample, InstabilityError, Simulation, TimeStepError, WallInfo
from .geometry import TriMesh
from .scene import Scene, SceneError, load_scene

__all__ = ["load_scene", "Scene", "SceneError", "Simulation", "ContactSample", "WallInfo",
           "TriMesh", "InstabilityError", "TimeStepError"]
