"""One MimicGen generation attempt: a pure function of (config, sources, attempt seed).

For each subtask: pick a source segment, move its target poses with the reference object
(object-centric transform), stitch it to the previous segment by interpolation, and track
it with delta actions recomputed from the live end-effector pose plus arm noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import geometry as G
from ..config import GenerationConfig
from ..dataset.hdf5 import SourceDemo
from ..dataset.record import Episode, Recorder
from ..sim.env import SimEnv
from .segments import subtask_segments
from .selection import select_source


@dataclass
class AttemptResult:
    success: bool
    episode: Episode
    src_demo_inds: list[int]
    failed_subtask: int | None  # first subtask whose term signal never fired (None: all fired)
    steps: int
    reason: str = ""
    subtask_steps: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class Plan:
    """Target poses and gripper actions for one subtask, ready to track."""

    targets: np.ndarray  # (n, 4, 4)
    gripper: np.ndarray  # (n,)
    source: int


def attempt_seed(base_seed: int, index: int) -> int:
    """Seed of attempt ``index``: attempts are independent, so workers can split them."""
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1)[0])


def plan_subtask(
    env: SimEnv,
    sources: list[SourceDemo],
    segments: list[list[tuple[int, int]]],
    k: int,
    cfg: GenerationConfig,
    rng: np.random.Generator,
    last_target: np.ndarray,
    last_gripper: float,
) -> Plan:
    """Select a source for subtask ``k`` and transform + stitch its segment to the scene now."""
    sub = env.task.subtasks[k]
    ref_now = env.object_pose(sub.object_ref)
    starts = [segments[i][k][0] for i in range(len(sources))]
    if cfg.selection == "nearest_robot":
        cands = [sources[i].eef_pose[s] for i, s in enumerate(starts)]
        current = env.eef_pose()
    else:
        cands = [sources[i].object_poses[sub.object_ref][s] for i, s in enumerate(starts)]
        current = ref_now
    i = select_source(cfg.selection, rng, cands, current, cfg.top_k)
    s, e = segments[i][k]
    src = sources[i]
    targets = G.transform_relative(src.target_pose[s:e], src.object_poses[sub.object_ref][s], ref_now)
    grip = src.gripper_action[s:e, 0].astype(float)
    interp = G.interpolate_poses(last_target, targets[0], cfg.interpolation_steps)
    hold = np.repeat(targets[:1], cfg.fixed_steps, axis=0)
    stitch_grip = np.full(len(interp) + len(hold), last_gripper)
    return Plan(np.concatenate([interp, hold, targets]), np.concatenate([stitch_grip, grip]), i)


def track(env: SimEnv, rec: Recorder, plan: Plan, noise: float, rng: np.random.Generator) -> None:
    """Follow the plan with delta actions from the live pose; noise on the 6 arm dims only."""
    for target, grip in zip(plan.targets, plan.gripper):
        action = env.target_to_action(target, grip)
        if noise > 0:
            action[:6] = np.clip(action[:6] + noise * rng.standard_normal(6), -1.0, 1.0)
        rec.step(action, target=target)


def run_attempt(env: SimEnv, sources: list[SourceDemo], cfg: GenerationConfig, seed: int, cameras=()) -> AttemptResult:
    """Reset to scene ``seed`` and generate one demo; success is the OR over all steps."""
    rng = np.random.default_rng(seed)
    env.reset(seed)
    segments = [subtask_segments(src, env.task, rng) for src in sources]
    rec = Recorder(env, cameras=cameras)
    last_target, last_grip = env.eef_pose(), None
    inds: list[int] = []
    failed: int | None = None
    sub_steps: list[int] = []
    for k, sub in enumerate(env.task.subtasks):
        grip0 = last_grip if last_grip is not None else -1.0
        plan = plan_subtask(env, sources, segments, k, cfg, rng, last_target, grip0)
        inds.append(plan.source)
        before = len(rec.episode)
        track(env, rec, plan, cfg.action_noise, rng)
        sub_steps.append(len(rec.episode) - before)
        last_target, last_grip = plan.targets[-1], float(plan.gripper[-1])
        if failed is None and sub.term_signal is not None:
            sig = rec.episode.signals.get(sub.term_signal, [])[before:]
            if not any(sig) and not env.term_signals().get(sub.term_signal, 0):
                failed = k
    ep = rec.episode
    ep.src_demo_inds = inds
    ep.attrs["seed"] = seed
    ok = rec.success_any
    if ok:
        reason = ""
    elif failed is not None:
        s = env.task.subtasks[failed]
        reason = f"subtask {failed} ({s.object_ref}:{s.term_signal}) signal never fired"
    else:
        last = env.task.subtasks[-1]
        reason = f"subtask {len(env.task.subtasks) - 1} ({last.object_ref}) ended without task success"
    return AttemptResult(ok, ep, inds, failed, len(ep), reason, sub_steps)
