"""Stage-1 replanning of the replannable (R) runs of a source segment.

The planner gets the path constraints of the program stage the robot is in, the task
keypoints in the live scene (those on the held object ride with the end-effector), and a
snapshot of the scene for collisions. A failed plan falls back to the transformed source
poses of that run, and is counted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .. import geometry as G
from ..constraints.errors import ConstraintError
from ..constraints.program import ConstraintProgram, Stage, parse_program
from ..keypoints.bundled import bundled_keypoints
from ..keypoints.keypoint import END_EFFECTOR, Keypoint, end_effector_index, env_poses, world_points
from ..planning import PathPlanner
from ..planning.replan import plan_replannable, program_subgoal_constraints
from ..planning.subgoal import refine_goal, subgoal_cost
from ..sim.interface import Simulator


@dataclass
class ReplanContext:
    """What stage 1 needs beyond the sources: the constraint program, keypoints and planner."""

    program: ConstraintProgram | None
    keypoints: list[Keypoint]  # in program numbering: list position = keypoint index
    planner: object | None = None  # hybridgen.planning.PathPlanner; None -> linear interpolation
    calls: int = 0
    failures: int = 0
    seconds: float = 0.0
    reasons: dict[str, int] = field(default_factory=dict)
    subgoals: dict[str, int] = field(default_factory=dict)  # runs ending at a grasp/release: met / moved / unmet

    def __reduce__(self):
        """Picklable for worker processes: the program travels as its checked source text."""
        text = self.program.source_text if self.program is not None else None
        origin = self.program.origin if self.program is not None else None
        cfg = getattr(self.planner, "config", None) if self.planner is not None else None
        return (_rebuild, (text, origin, self.keypoints, self.planner is not None, cfg))

    def snapshot(self) -> tuple[int, int, float]:
        return self.calls, self.failures, self.seconds

    @staticmethod
    def from_bundled(family: str, program: ConstraintProgram | None, planner=None) -> "ReplanContext":
        return ReplanContext(program, list(bundled_keypoints(family)), planner)

    def world_keypoints(self, env: Simulator) -> np.ndarray:
        """(K, 3) keypoints in the env's scene now (the hand's at the grip site)."""
        return world_points(self.keypoints, env_poses(env, [END_EFFECTOR, *(k.body for k in self.keypoints)]))

    def held_indices(self, held: str | None) -> list[int]:
        """Keypoints that move with the hand while carrying ``held``: the hand's and those on ``held``."""
        return [i for i, kp in enumerate(self.keypoints) if kp.on_hand or (held and kp.body == held)]

    def stage_for_run(self, env: Simulator, held: str | None, goal: np.ndarray) -> Stage | None:
        """The program stage an R run ending at ``goal`` belongs to (multi-stage programs).

        Carrying ``held``: the stage after the grasp of a keypoint on ``held`` (its transport).
        Carrying nothing: among the stages where nothing is held, the one whose sub-goal is
        cheapest with the end-effector at ``goal`` (the approach the run ends in); stages whose
        sub-goal ignores the end-effector (pull, push, close) are not approaches.
        """
        if self.program is None:
            return None
        stages = list(self.program.stages)
        if held is not None:
            for i, s in enumerate(stages[:-1]):
                if s.is_grasp and s.grasp_keypoint < len(self.keypoints) and self.keypoints[s.grasp_keypoint].body == held:
                    return stages[i + 1]
            return self.stage_for(True)
        kp = self.world_keypoints(env)
        costs = [(c, s.index) for s in _free_stages(stages) if (c := _approach_cost(s, goal[:3, 3], kp, self.ee_index)) is not None]
        return stages[min(costs)[1] - 1] if costs else None

    def stage_at_event(self, event: str, obj: str | None) -> Stage | None:
        """The stage whose grasp (``event`` "grasp") or release ("release") is of a keypoint on ``obj``."""
        if self.program is None or obj is None:
            return None
        for s in self.program.stages:
            k = s.grasp_keypoint if event == "grasp" else s.release_keypoint
            if 0 <= k < len(self.keypoints) and self.keypoints[k].body == obj:
                return s
        return None

    def count_subgoal(self, outcome: str) -> None:
        self.subgoals[outcome] = self.subgoals.get(outcome, 0) + 1

    @property
    def ee_index(self) -> int | None:
        return end_effector_index(self.keypoints)

    def stage_for(self, holding: bool) -> Stage | None:
        """Before a grasp: the program's grasp stage; while holding: the stage after it."""
        if self.program is None:
            return None
        stages = list(self.program.stages)
        grasp = next((i for i, s in enumerate(stages) if s.is_grasp), None)
        if grasp is None:
            return stages[0] if stages else None
        idx = grasp + 1 if holding else grasp
        return stages[idx] if idx < len(stages) else None


def linear_path(start: np.ndarray, goal: np.ndarray, n: int) -> np.ndarray:
    """``n`` poses from just after ``start`` up to ``goal`` (ablation b: no planner)."""
    n = max(1, n)
    return np.concatenate([G.interpolate_poses(start, goal, n - 1), goal[None]])


@dataclass(frozen=True)
class RRun:
    """One replannable run: from ``start`` to ``goal`` in about ``steps`` steps, what is held, the source's poses.

    The gripper is one value for the whole run: the executor splits a source's R run at its
    gripper events, so a grasp happens at the end of a planned approach, not never. ``event``
    says what happens at the run's end ("grasp" of ``grasped``, "release" of ``held``, or None:
    an expert-dependent run begins there).
    """

    start: np.ndarray
    goal: np.ndarray
    steps: int
    held: str | None
    fallback: np.ndarray  # the transformed source poses, used when the planner fails
    gripper: float
    event: str | None = None
    grasped: str | None = None


def settle_goal(env: Simulator, ctx: ReplanContext, run: RRun) -> RRun:
    """Judge (and with ``subgoal_ends="move"`` meet) the stage's sub-goal where a run ends in a grasp or release.

    The end is the source's event pose transformed to this scene; the stage's sub-goal
    constraints (the hand at the handle, the nut down the peg) judge it on the live keypoints.
    "check" (the default) counts met / unmet and keeps the demonstrated pose; "move" lets
    :func:`hybridgen.planning.subgoal.refine_goal` move it (the paper's literal reading: on a
    model-style program whose grasp keypoint was a nut part 7.7 cm from the handle, "move" made
    2/20 square_d0 attempts and "check" 14/20). A run that ends where an expert-dependent run
    begins keeps its end: the expert segment's first pose.
    """
    cfg = getattr(ctx.planner, "config", None)
    if run.event is None or ctx.program is None or cfg is None or cfg.subgoal_ends == "off":
        return run
    stage = ctx.stage_at_event(run.event, run.grasped if run.event == "grasp" else run.held)
    if stage is None or not stage.subgoals:
        ctx.count_subgoal("none")
        return run
    moving = [i for i in ctx.held_indices(run.held) if not ctx.keypoints[i].on_hand]
    cons = program_subgoal_constraints(stage, moving)
    scene = (ctx.world_keypoints(env), moving, env.eef_pose(), ctx.ee_index)
    if cfg.subgoal_ends == "check":
        cost, res = subgoal_cost(cons, run.goal, *scene), None
    else:
        res = refine_goal(run.goal, cons, *scene, cfg.subgoal_tol, cfg.subgoal_max_shift)
    if any(c.errors for c in cons):
        ctx.count_subgoal("error")
        return run
    if res is None:
        ctx.count_subgoal("met" if cost <= cfg.subgoal_tol else "unmet")
        return run
    ctx.count_subgoal("met" if not res.refined else ("moved" if res.met(cfg.subgoal_tol) else "unmet"))
    return replace(run, goal=res.goal) if res.refined else run


def plan_run(env: Simulator, ctx: ReplanContext, run: RRun, seed: int) -> np.ndarray:
    """Targets for one R run (goal excluded: the D run begins there).

    A constraint program that raised, hit a sandbox limit or is quarantined fails the plan: the run
    falls back to the transformed source poses, the program is quarantined for the rest of the run
    (its later calls are refused at once), and the reason is counted like any planner failure.
    """
    if ctx.planner is None:
        return linear_path(run.start, run.goal, run.steps)[:-1] if run.steps > 1 else run.goal[None]
    if ctx.program is not None and ctx.program.quarantined:
        return _failed(ctx, "constraint program quarantined", run)
    stage = ctx.stage_for_run(env, run.held, run.goal)
    held_idx = [i for i in ctx.held_indices(run.held) if not ctx.keypoints[i].on_hand]
    t0 = time.perf_counter()
    res = plan_replannable(
        env, run.start, run.goal, stage.paths if stage else (), ctx.world_keypoints(env), held_idx,
        [run.held] if run.held else [], run.gripper, ctx.planner.config, seed=seed,
        ee_index=ctx.ee_index,
    )
    ctx.seconds += time.perf_counter() - t0
    errors = int(res.info.get("constraint_errors", 0) or 0)
    if errors and ctx.program is not None:
        ctx.program.quarantine(f"{errors} calls raised or hit a limit during planning")
        return _failed(ctx, "constraint program error (quarantined)", run)
    if not res.success:
        return _failed(ctx, res.reason, run)
    ctx.calls += 1
    poses = np.asarray(res.poses)
    if res.info.get("goal_kept", 1.0) < 1.0:  # the plan stops short of a target beyond reach: keep its end
        return poses
    return poses[:-1] if len(poses) > 1 else poses


def _failed(ctx: ReplanContext, reason: str, run: RRun) -> np.ndarray:
    """Count a failed (or refused) plan and fall back to the run's transformed source poses."""
    ctx.calls += 1
    ctx.failures += 1
    ctx.reasons[reason] = ctx.reasons.get(reason, 0) + 1
    return run.fallback


def _free_stages(stages: list[Stage]) -> list[Stage]:
    """Stages during which nothing is held (a grasp stage is free: it ends with the grasp)."""
    out, held = [], -1
    for s in stages:
        if held < 0:
            out.append(s)
        if s.grasp_keypoint >= 0:
            held = s.grasp_keypoint
        if s.release_keypoint >= 0:
            held = -1
    return out


def _approach_cost(stage: Stage, ee: np.ndarray, keypoints: np.ndarray, ee_index: int | None) -> float | None:
    """Sub-goal cost with the end-effector at ``ee``; None when it does not depend on the end-effector."""
    if not stage.subgoals:
        return None
    kp, moved = keypoints.copy(), keypoints.copy()
    if ee_index is not None:
        kp[ee_index], moved[ee_index] = ee, ee + 0.1
    try:
        here = sum(c(ee, kp) for c in stage.subgoals)
        there = sum(c(ee + 0.1, moved) for c in stage.subgoals)
    except ConstraintError:
        return None
    return float(here) if abs(here - there) > 1e-6 else None


def _rebuild(text, origin, keypoints, has_planner, planner_cfg) -> ReplanContext:  # noqa: ANN001
    program = parse_program(text, origin) if text is not None else None
    planner = PathPlanner(planner_cfg) if has_planner else None
    return ReplanContext(program, list(keypoints), planner)
