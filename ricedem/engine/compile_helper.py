"""The helper process of engine/warmup.py: `python -m ricedem.engine.compile_helper SCENE.pkl`
builds the pickled scene's simulation and calls its force kernels once, which compiles them
into Numba's on-disk cache for the process that started it."""
import pickle
import sys
from pathlib import Path

from .simulation import Simulation


def compile_forces(scene_file: str) -> None:
    with open(scene_file, "rb") as f:
        scene = pickle.load(f)
    Path(scene_file).unlink(missing_ok=True)
    Simulation(scene, threads=1).compute_forces()


if __name__ == "__main__":
    compile_forces(sys.argv[1])
