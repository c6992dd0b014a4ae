"""Every stage's frozen config in one place: the dataclasses the CLI builds its options from.

Each stage owns its config (``generation/config.py``, ``planning/config.py``, the run's
``RunConfig`` beside the pipeline); this index is for users and for ``cli.py``.
"""

from __future__ import annotations

from .generation.backends import ParallelConfig
from .generation.config import EXECUTION_MODES, REPLAN_MODES, TRANSFORMS, ExecutionConfig, GenerationConfig
from .generation.pipeline import RunConfig
from .generation.selection import STRATEGIES
from .planning.config import PlannerConfig

SELECTION_STRATEGIES = tuple(STRATEGIES)

__all__ = ["EXECUTION_MODES", "REPLAN_MODES", "SELECTION_STRATEGIES", "TRANSFORMS", "ExecutionConfig",
           "GenerationConfig", "ParallelConfig", "PlannerConfig", "RunConfig"]
