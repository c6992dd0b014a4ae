"""The simulation layer: the only package that imports robosuite."""

from .env import CameraParams, Frame, SimEnv, make_env
from .state import SimState

__all__ = ["CameraParams", "Frame", "SimEnv", "SimState", "make_env"]
