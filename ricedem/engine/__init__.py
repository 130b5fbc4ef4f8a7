"""Engine: the run's state, neighbour lists, kernels assembled from the scene's effects, the loop."""
from .errors import InstabilityError, TimeStepError
from .simulation import ContactSample, Simulation, WallInfo

__all__ = ["Simulation", "ContactSample", "WallInfo", "InstabilityError", "TimeStepError"]
