"""One call for HybridGen stage 1: plan a replannable (R) segment in the env's current scene.

    from hybridgen.planning.replan import plan_replannable, program_path_constraints

    res = plan_replannable(
        env,                      # a hybridgen.sim Simulator (planning reads its mj_model / mj_data / task)
        start, goal,              # (4, 4) world grip-site poses: where the robot is / the next D run's first target
        path_constraints=program.stages[stage - 1].paths,   # or any f(end_effector, keypoints) -> cost
        keypoints_world=kp,       # (K, 3) world keypoints *now*; index 0 = the end-effector
        held_indices=[1, 2, 5],   # keypoints on the held object (empty before the grasp)
        held_bodies=["square_nut"],   # task object names (or raw MuJoCo body names) held in the hand
        gripper=1.0,              # gripper action for every target (+1 closed, -1 open)
    )
    if res.success:
        for target in res.poses: env.step(env.target_to_action(target, res.gripper[0]))

The scene (obstacles, the gripper's and held object's collision proxies, the arm joints
for IK) is read from ``env.mj_model`` / ``env.mj_data`` at the call, so the env must be in
the state of the planning moment: the held object in the hand. Proxies and held keypoints
are taken relative to the grip site's *current* pose and re-expressed at ``start``, so a
robot that lags its last target by a few millimetres does not shift them.

Keypoints that move rigidly with the end-effector during the plan: ``held_indices`` plus
``ee_index`` (0, the hybridgen.keypoints convention: keypoint 0 is the end-effector); all
others stay where they are. Constraint-program functions
(:class:`hybridgen.constraints.program.Constraint`) get
``get_grasping_cost_by_keypoint_idx(i)`` = 0 when ``i`` is held, 1 otherwise (ReKep's
meaning); a program function that raises counts as violated (cost 1) at that sample and
the count is reported in ``result.info["constraint_errors"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import mujoco
import numpy as np

from .. import geometry as G
from ..constraints.errors import ConstraintError
from ..constraints.program import Constraint
from ..errors import PlanningError
from ..keypoints.keypoint import Keypoint, env_poses
from .config import PlannerConfig
from .kinematics import PandaIK
from .planner import PathConstraint, PathPlanner, PlanResult
from .scene import PlanningScene

if TYPE_CHECKING:
    from ..sim.interface import Simulator

EE_SITE = "gripper0_right_grip_site"
_PROGRAM_ERROR_COST = 1.0  # cost of a sample where a program function raised


def resolve_body(env: Simulator, name: str) -> str:
    """MuJoCo body name of a task object (``"square_nut"`` -> ``"SquareNut_main"``) or a raw body name."""
    task = getattr(env, "task", None)
    objects = getattr(task, "objects", {}) or {}
    body = objects.get(name, name)
    if mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_BODY, body) < 0:
        raise PlanningError(f"held body {name!r} is neither a task object nor a body of the model")
    return body


def planning_scene(env: Simulator, held_bodies: Iterable[str] = ()) -> PlanningScene:
    """The planner's snapshot of the env now: obstacles, gripper (+ held bodies) proxies, arm joints."""
    return PlanningScene.from_mujoco(
        env.mj_model, env.mj_data, ee_site=EE_SITE, held_bodies=[resolve_body(env, b) for b in held_bodies]
    )


class _ProgramConstraint:
    """A sandboxed program function as a plain ``f(end_effector, keypoints) -> cost`` with the grasp helper bound."""

    def __init__(self, constraint: Any, held: frozenset[int]):
        self.constraint, self.held, self.errors = constraint, held, 0
        self.__name__ = getattr(constraint, "name", "constraint")

    def grasp_cost(self, i: int) -> float:
        return 0.0 if i in self.held else 1.0

    def __call__(self, end_effector: np.ndarray, keypoints: np.ndarray) -> float:
        try:
            return float(self.constraint(end_effector, keypoints, grasp_cost=self.grasp_cost))
        except ConstraintError:
            self.errors += 1
            return _PROGRAM_ERROR_COST

    def evaluate(self, end_effectors: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
        """(n,) costs of a whole candidate path in one round trip to the program's sandbox process."""
        try:
            return np.asarray(self.constraint.evaluate(end_effectors, keypoints, grasp_cost=self.grasp_cost), dtype=float)
        except ConstraintError:
            self.errors += len(end_effectors)
            return np.full(len(end_effectors), _PROGRAM_ERROR_COST)


def _is_program_constraint(c: Any) -> bool:
    return isinstance(c, Constraint)


def program_path_constraints(program: Any, stage: int, held_indices: Sequence[int] = ()) -> list[PathConstraint]:
    """Path constraints of a program stage (1-based) as planner callables, grasp helper bound to ``held_indices``."""
    if not 1 <= stage <= program.num_stages:
        raise PlanningError(f"stage {stage} outside 1..{program.num_stages}")
    held = frozenset(int(i) for i in held_indices)
    return [_ProgramConstraint(c, held) for c in program.stages[stage - 1].paths]


def program_subgoal_constraints(stage: Any, held_indices: Sequence[int] = ()) -> list[PathConstraint]:
    """Sub-goal constraints of a program :class:`Stage` as callables, grasp helper bound to ``held_indices``."""
    held = frozenset(int(i) for i in held_indices)
    return [_ProgramConstraint(c, held) for c in stage.subgoals]


def world_keypoints(env: Simulator, key: Sequence[Keypoint], ee_pose: np.ndarray | None = None) -> np.ndarray:
    """(K, 3) world keypoints of a keypoint key (``bundled_keypoints(family)``), row = keypoint index.

    The hand's keypoints sit on the grip site (``ee_pose`` or ``env.eef_pose()``).
    """
    poses = env_poses(env, [k.body for k in key], ee_pose)
    out = np.zeros((len(key), 3))
    for k in key:
        out[k.index] = k.world(poses)
    return out


@dataclass
class ReplanProblem:
    """What :func:`plan_replannable` hands to the solver; solvers compared in a bench share one."""

    start: np.ndarray
    goal: np.ndarray
    scene: PlanningScene
    constraints: list[PathConstraint]
    keypoints: np.ndarray | None
    held: list[int]  # indices moving with the end-effector (held object + ee_index)
    gripper: float
    q_start: np.ndarray | None
    scene_s: float
    goal_kept: float = 1.0  # fraction of the way to the asked goal that is reachable (1: the goal itself)
    start_moved: bool = False  # the asked start was unreachable: the plan starts at the hand

    def kwargs(self) -> dict:
        return dict(constraints=self.constraints, keypoints=self.keypoints, held_keypoints=self.held, gripper=self.gripper)

    def constraint_errors(self) -> int:
        return sum(getattr(c, "errors", 0) for c in self.constraints)


def prepare_replannable(
    env: Simulator,
    start: np.ndarray,
    goal: np.ndarray,
    path_constraints: Sequence[Callable | Any] = (),
    keypoints_world: np.ndarray | None = None,
    held_indices: Sequence[int] = (),
    held_bodies: Iterable[str] = (),
    gripper: float = -1.0,
    ee_index: int | None = 0,
    cfg: PlannerConfig | None = None,
) -> ReplanProblem:
    """Scene snapshot, wrapped constraints, keypoints re-expressed at ``start`` and the IK seed (see module doc)."""
    t0 = time.perf_counter()
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    if start.shape != (4, 4) or goal.shape != (4, 4):
        raise PlanningError(f"start / goal must be 4x4 poses, got {start.shape} / {goal.shape}")
    scene = planning_scene(env, held_bodies)
    held_obj = [int(i) for i in held_indices]
    cons = [(_ProgramConstraint(c, frozenset(held_obj)) if _is_program_constraint(c) else c) for c in path_constraints]
    start, goal, q_start, kept, moved = _reachable_ends(scene, start, goal, cfg or PlannerConfig())
    kp, moving = None, []
    if keypoints_world is not None:
        kp = np.array(keypoints_world, dtype=float).reshape(-1, 3)
        bad = [i for i in held_obj if not 0 <= i < len(kp)]
        if bad:
            raise PlanningError(f"held keypoint indices {bad} out of range for {len(kp)} keypoints")
        moving = sorted(set(held_obj))
        # held keypoints ride with the hand: their pose relative to the grip site now, placed at start
        if moving:
            to_start = start @ G.pose_inv(scene.ee_pose)
            kp[moving] = kp[moving] @ to_start[:3, :3].T + to_start[:3, 3]
        if ee_index is not None and 0 <= ee_index < len(kp):
            kp[ee_index] = start[:3, 3]
            moving = sorted(set(moving) | {ee_index})
    elif held_obj:
        raise PlanningError("held_indices given without keypoints_world")
    return ReplanProblem(
        start, goal, scene, cons, kp, moving, float(gripper), q_start, time.perf_counter() - t0, kept, moved
    )


def _reachable_ends(
    scene: PlanningScene, start: np.ndarray, goal: np.ndarray, cfg: PlannerConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, float, bool]:
    """(start, goal, IK seed at start, fraction of the way to the goal kept, start moved to the hand).

    The ends of an R run are transformed OSC targets, which a demo may command beyond the arm's
    reach (saturated deltas at the far peg): with ``reach_ends`` an unreachable start becomes the
    hand's own pose and an unreachable goal the reachable pose nearest it on the way from start,
    so IK judges the path instead of refusing it (the D run after it still gets its targets).
    """
    if scene.base_pose is None:
        return start, goal, None, 1.0, False
    dense = cfg.ik_dense_deg or None
    ik = PandaIK(scene.base_pose, scene.site_offset)
    q_start, moved = None, False
    off = np.linalg.norm(scene.ee_pose[:3, 3] - start[:3, 3]) > 0.005 or G.rotation_angle(scene.ee_pose[:3, :3], start[:3, :3]) > 0.05
    if off:  # the arm is not at start (the robot lags its target, or the caller plans from elsewhere)
        q_start = ik.solve(start, scene.q, samples=36, interval_deg=360.0, dense_deg=dense)
        if q_start is None and cfg.reach_ends and scene.q is not None:
            start, moved = scene.ee_pose.copy(), True
    kept = 1.0
    seed = scene.q if q_start is None else q_start
    if cfg.reach_ends and seed is not None:
        goal, kept = ik.reachable_toward(goal, start, seed, dense or 1.0)
    return start, goal, q_start, kept, moved


def plan_replannable(
    env: Simulator,
    start: np.ndarray,
    goal: np.ndarray,
    path_constraints: Sequence[Callable | Any] = (),
    keypoints_world: np.ndarray | None = None,
    held_indices: Sequence[int] = (),
    held_bodies: Iterable[str] = (),
    gripper: float = -1.0,
    cfg: PlannerConfig | None = None,
    *,
    seed: int = 0,
    ee_index: int | None = 0,
) -> PlanResult:
    """Plan one replannable segment from ``start`` to ``goal`` in the env's current scene (see module doc).

    Returns the planner's :class:`PlanResult`: ``poses`` (N, 4, 4) control-rate targets after
    ``start`` ending at ``goal``, ``gripper`` (N,), ``success`` / ``reason``, the cost terms,
    clearance, IK feasibility and ``solve_time_s`` (the solver alone); ``info["scene_s"]``
    is the time spent reading the scene, ``info["wall_s"]`` the whole call. Infeasible
    segments (unreachable goal, violated constraint, collision) give ``success=False``;
    only inconsistent input raises :class:`~hybridgen.errors.PlanningError`.
    """
    t0 = time.perf_counter()
    prob = prepare_replannable(
        env, start, goal, path_constraints, keypoints_world, held_indices, held_bodies, gripper, ee_index, cfg
    )
    res = PathPlanner(cfg).plan(prob.start, prob.goal, prob.scene, q_start=prob.q_start, seed=seed, **prob.kwargs())
    errors = prob.constraint_errors()
    res.info.update(scene_s=prob.scene_s, wall_s=time.perf_counter() - t0, constraint_errors=errors,
                    goal_kept=prob.goal_kept, start_moved=prob.start_moved)
    if errors and res.success:
        res.reason = f"ok ({errors} constraint-program calls raised and counted as violated)"
    return res
