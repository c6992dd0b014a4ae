"""One executed step: the executor owns ``env.step``; the recorder only records around it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .dataset.record import Recorder
    from .sim.interface import Simulator


def execute(env: Simulator, rec: Recorder, action: np.ndarray, target: np.ndarray | None = None) -> bool:
    """Record the pre-step record, apply ``action``, record the outcome; returns task success now."""
    rec.record(action, target)
    env.step(action)
    return rec.record_outcome(env.is_success())
