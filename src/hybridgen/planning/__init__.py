"""Planning stage: constrained path planning for replannable segments (paper Eq. 1).

``PathPlanner(PlannerConfig()).plan(start, goal, PlanningScene.from_mujoco(model, data, ...),
constraints=[f(end_effector, keypoints) -> cost], keypoints=..., held_keypoints=[...])``
returns a :class:`PlanResult` (targets at the control rate, cost terms, clearance, IK, timing).
HybridGen stage 1 calls :func:`plan_replannable` (``replan.py``): the same, with the scene read from the env.
"""

from .collision import AnalyticSDF, MujocoDistance, VoxelSDF
from .config import PlannerConfig
from .kinematics import PandaIK
from .planner import PathPlanner, PathProblem, PlanResult, plan_path, validate_path
from .replan import plan_replannable, program_path_constraints, world_keypoints
from .scene import PlanningScene

__all__ = [
    "AnalyticSDF",
    "MujocoDistance",
    "PandaIK",
    "PathPlanner",
    "PathProblem",
    "PlanResult",
    "PlannerConfig",
    "PlanningScene",
    "VoxelSDF",
    "plan_path",
    "plan_replannable",
    "program_path_constraints",
    "validate_path",
    "world_keypoints",
]
