"""The simulation layer: the only package that imports robosuite.

Callers type their simulator as :class:`Simulator` (the seam); :class:`SimEnv` implements it.
"""

from .env import CameraParams, Frame, SimEnv, make_env, upgrade_controller_config
from .interface import Simulator
from .state import SimState

__all__ = ["CameraParams", "Frame", "SimEnv", "SimState", "Simulator", "make_env", "upgrade_controller_config"]
