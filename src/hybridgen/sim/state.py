"""Simulator state that restores exactly: flattened state, model XML, full physics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SimState:
    """A snapshot of the scene.

    ``flat`` is robosuite's flattened (time, qpos, qvel), the robomimic ``states`` row;
    ``physics`` is MuJoCo's mjSTATE_INTEGRATION vector (adds warm-start, ctrl, act...),
    needed for bit-exact replay; ``model_xml`` carries fixture poses that vary per scene.
    Without ``controller`` a restore is treated as an episode start (as robomimic files are).
    """

    flat: np.ndarray
    model_xml: str
    physics: np.ndarray | None = None
    controller: np.ndarray | None = None  # robosuite's Python-side memory: OSC nullspace joints + gripper command
