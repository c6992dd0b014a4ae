"""One generation attempt: a pure function of (config, sources, attempt seed).

For each subtask: pick a source segment, carry its target poses into the scene (object-centric,
or grasp-relative while an object is held), stitch it to where the robot is, replan its R runs
if asked (HybridGen stage 1), and track it with delta actions recomputed from the live
end-effector pose plus arm noise. With the defaults this is exactly MimicGen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import geometry as G
from ..dataset.hdf5 import SourceDemo
from ..dataset.record import Episode, Recorder
from ..segmentation.boundaries import subtask_segments
from ..sim import Simulator
from .replan import ReplanContext, RRun, plan_run, settle_goal
from .config import ExecutionConfig, GenerationConfig
from .selection import Poses, make_strategy, select
from .transforms import grasp_drift, grasp_relative, least_stitch, object_centric, symmetric_frames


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
class Segment:
    """A chosen source segment carried into the scene: targets, gripper, D/R label per pose."""

    targets: np.ndarray  # (n, 4, 4)
    gripper: np.ndarray  # (n,)
    labels: np.ndarray  # (n,) S1
    source: int
    held: str | None
    held_path: np.ndarray | None = None  # (n, 4, 4) the source's achieved held-object poses, carried into the scene
    grasped: str | None = None  # what a gripper closing inside this segment picks up (the next subtask's load)


def attempt_seed(base_seed: int, index: int) -> int:
    """Seed of attempt ``index``: attempts are independent, so workers can split them."""
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1)[0])


def _labels(src: SourceDemo) -> np.ndarray:
    lab = src.extra.get("pose_labels")
    return np.asarray(lab, dtype="S1") if lab is not None else np.full(len(src), b"D", dtype="S1")


def choose_segment(
    env: Simulator, sources: list[SourceDemo], segments: list[list[tuple[int, int]]], k: int, cfg: GenerationConfig,
    rng: np.random.Generator, source: int | None = None,
) -> Segment:
    """Select a source for subtask ``k`` (or keep ``source``) and transform its segment to the scene now."""
    sub = env.task.subtasks[k]
    held = env.task.held_in(k)
    frames = ref_frames(env, sub.object_ref, cfg)
    i = source if source is not None else _select(env, sources, segments, k, cfg, rng, frames)
    s, e = segments[i][k]
    src = sources[i]
    src_ref = src.object_poses[sub.object_ref][s]
    carried = [_carry(src, s, e, held, src_ref, f, env, cfg) for f in frames]
    j = least_stitch(np.stack([c[0] for c in carried]), env.eef_pose()) if len(frames) > 1 else 0
    targets, ref_now = carried[j], frames[j]
    # where the source's held object went, carried into the scene (what the object servo tracks)
    held_path = object_centric(src.object_poses[held][s:e], src_ref, ref_now) if held else None
    grasped = env.task.held_in(k + 1) if k + 1 < len(env.task.subtasks) else None
    return Segment(targets, src.gripper_action[s:e, 0].astype(float), _labels(src)[s:e], i, held, held_path, grasped)


def ref_frames(env: Simulator, ref: str, cfg: GenerationConfig) -> np.ndarray:
    """(n, 4, 4) frames of the reference object now: just its pose, or (``--symmetry``) its n symmetric turns."""
    n = env.task.symmetry.get(ref, 1) if cfg.symmetry else 1
    return symmetric_frames(env.object_pose(ref), n)


def _carry(src: SourceDemo, s: int, e: int, held: str | None, src_ref: np.ndarray, ref_now: np.ndarray,
           env: Simulator, cfg: GenerationConfig) -> np.ndarray:
    """The source's targets [s, e) carried into the scene with the reference object at ``ref_now``."""
    if cfg.transform == "grasp_relative" and held:
        return grasp_relative(src.target_pose[s:e], src.eef_pose[s], src.object_poses[held][s], src_ref,
                              ref_now, env.eef_pose(), env.object_pose(held))
    return object_centric(src.target_pose[s:e], src_ref, ref_now)


def _select(env: Simulator, sources: list[SourceDemo], segments, k: int, cfg: GenerationConfig,
            rng: np.random.Generator, frames: np.ndarray | None = None) -> int:
    """The configured strategy's pick among the sources the execution checks admit for subtask ``k``."""
    sub, held, ex = env.task.subtasks[k], env.task.held_in(k), cfg.execution
    covers = [k] if cfg.select_src_per_subtask else range(k, len(env.task.subtasks))  # what this choice executes
    pool = rigid_sources(sources, segments, [(j, env.task.held_in(j)) for j in covers if env.task.held_in(j)], ex)
    if pool and ex.grasp_consensus is not None and k + 1 < len(env.task.subtasks) and not held:
        pool = consensus_grasp_sources(sources, segments, k, env.task.held_in(k + 1), pool, ex.grasp_consensus)
    strategy = make_strategy(cfg.selection_for(env.task), ex.grt_place_weight)
    now = Poses(env.eef_pose(), env.object_pose(sub.object_ref), env.object_pose(held) if held else None)
    cands = [_poses_at(sources[i], segments[i][k][0], sub.object_ref, held) for i in pool]
    return pool[select(strategy, now, cands, rng, cfg.top_k, frames, cfg.selection_ties)]


def _poses_at(src: SourceDemo, t: int, ref: str, held: str | None) -> Poses:
    return Poses(src.eef_pose[t], src.object_poses[ref][t], src.object_poses[held][t] if held else None)


def rigid_sources(sources: list[SourceDemo], segments, carried: list[tuple[int, str]], ex: ExecutionConfig) -> list[int]:
    """Sources whose segments ``carried`` = [(subtask, held object)] keep the object rigid in the hand.

    All sources if the check is off, nothing is carried, or no source passes.
    """
    everyone = list(range(len(sources)))
    if ex.max_grasp_drift is None or not carried:
        return everyone
    keep = [i for i in everyone if all(_rigid(sources[i], segments[i][k], held, ex) for k, held in carried)]
    return keep or everyone


def _rigid(src: SourceDemo, seg: tuple[int, int], held: str, ex: ExecutionConfig) -> bool:
    s, e = seg
    dp, da = grasp_drift(src.eef_pose[s:e], src.object_poses[held][s:e], src.gripper_action[s:e, 0] > 0)
    return dp <= ex.max_grasp_drift and np.degrees(da) <= ex.max_grasp_rot


def close_offset(src: SourceDemo, seg: tuple[int, int], obj: str) -> np.ndarray:
    """The hand's position in ``obj``'s frame when the gripper first closes in ``seg`` (its end if never)."""
    s, e = seg
    closed = np.flatnonzero(src.gripper_action[s:e, 0] > 0)
    t = s + int(closed[0]) if len(closed) else e - 1
    return (G.pose_inv(src.object_poses[obj][t]) @ src.eef_pose[t])[:3, 3]


def consensus_grasp_sources(sources: list[SourceDemo], segments, k: int, obj: str | None, pool: list[int], tol: float) -> list[int]:
    """Sources in ``pool`` whose grasp of ``obj`` at the end of subtask ``k`` has a neighbour within ``tol`` m.

    Grasps come in modes (one per way of holding the object), each shared by the stage-1 demos
    derived from one human demo; an isolated grasp is one that worked by luck. All of ``pool``
    if nothing is grasped, fewer than three sources, or no grasp has a neighbour.
    """
    if obj is None or len(pool) < 3:
        return pool
    p = np.stack([close_offset(sources[i], segments[i][k], obj) for i in pool])
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.diag(np.full(len(pool), np.inf))
    keep = [i for i, row in zip(pool, d) if row.min() <= tol]
    return keep or pool


def runs(labels: np.ndarray) -> list[tuple[bytes, int, int]]:
    """Maximal runs of equal labels as (label, start, end)."""
    if len(labels) == 0:
        return []
    cuts = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = np.concatenate([[0], cuts, [len(labels)]])
    return [(bytes(labels[a]), int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def gripper_events(gripper: np.ndarray, a: int, b: int) -> list[int]:
    """Indices in (a, b) where the commanded gripper opens or closes: an R run is split there."""
    closed = np.asarray(gripper[a:b]) > 0
    return [a + 1 + int(i) for i in np.flatnonzero(closed[1:] != closed[:-1])]


GRIP_HOLD = 10  # steps the hand holds at a gripper event inside an R run (the Panda's fingers close in about 10)
SERVO_CLIP = 0.02  # m: the object error the servo acts on is clipped to this (no lunges after a slip)


def _servo_target(target: np.ndarray, wanted_obj: np.ndarray, obj_now: np.ndarray, gain: float) -> np.ndarray:
    """Shift a hand target so the held object moves toward where the source's object actually was.

    Eq. 4 carries commanded poses; the arm lags them differently in the new scene (another arm
    configuration), and at insertion a few millimetres decide. Adding ``gain`` times the
    object's position error (clipped to ``SERVO_CLIP``) closes that loop on the object itself.
    """
    err = wanted_obj[:3, 3] - obj_now[:3, 3]
    n = float(np.linalg.norm(err))
    out = target.copy()
    out[:3, 3] += gain * err * min(1.0, SERVO_CLIP / max(n, 1e-12))
    return out


@dataclass(frozen=True)
class CatchUp:
    """While the arm is more than ``tol`` m behind a target, issue it once more (at most ``budget`` extra steps)."""

    budget: int
    tol: float


@dataclass(frozen=True)
class Servo:
    """Shift hand targets by ``gain`` times ``obj``'s error from ``path`` (its wanted poses, one per target)."""

    gain: float
    path: np.ndarray
    obj: str


class _Tracker:
    """Executes targets with MimicGen's action rule and logs labels beside the recorder."""

    def __init__(self, env: Simulator, rec: Recorder, noise: float, rng: np.random.Generator):
        self.env, self.rec, self.noise, self.rng = env, rec, noise, rng
        self.labels: list[bytes] = []

    def __call__(self, targets: np.ndarray, gripper, label: bytes, catch_up: CatchUp | None = None,
                 servo: Servo | None = None, noisy: bool = True) -> None:
        """Track ``targets``. With ``catch_up`` a lagging arm follows the path's shape instead of cutting
        across it late; with ``servo`` the held object, not only the hand, is steered to its path;
        ``noisy=False`` leaves the action noise off (MimicGen's stitch)."""
        grip = np.broadcast_to(np.asarray(gripper, dtype=float), (len(targets),))
        budget, t, repeated = (catch_up.budget if catch_up else 0), 0, False
        while t < len(targets):
            target, g = targets[t], grip[t]
            if servo is not None and g > 0:
                target = _servo_target(target, servo.path[t], self.env.object_pose(servo.obj), servo.gain)
            action = self.env.target_to_action(target, g)
            if noisy and self.noise > 0:
                action[:6] = np.clip(action[:6] + self.noise * self.rng.standard_normal(6), -1.0, 1.0)
            self.rec.record(action, target=target)
            self.env.step(action)
            self.rec.record_outcome(self.env.is_success())
            self.labels.append(label)
            if budget > 0 and not repeated and np.linalg.norm(self.env.eef_pose()[:3, 3] - target[:3, 3]) > catch_up.tol:
                budget, repeated = budget - 1, True
            else:
                t, repeated = t + 1, False


@dataclass
class _Executor:
    """Stitches, (re)plans and tracks the segments of one attempt, in order."""

    env: Simulator
    cfg: GenerationConfig
    track: _Tracker
    ctx: ReplanContext | None

    def segment(self, seg: Segment, last_target: np.ndarray, last_grip: float, seed: int) -> np.ndarray:
        """Execute one segment from where the last one ended; returns its last target pose."""
        cfg, track = self.cfg, self.track
        pieces = runs(seg.labels) if cfg.replan != "none" else [(b"D", 0, len(seg.targets))]
        for j, (lab, a, b) in enumerate(pieces):
            if lab == b"R":
                self._replan(seg, a, b, last_target, seed)
            else:
                if j == 0:  # MimicGen's stitch: interpolate from where the last segment ended, noise-free
                    interp = G.interpolate_poses(last_target, seg.targets[a], cfg.interpolation_steps)
                    hold = np.repeat(seg.targets[a : a + 1], cfg.fixed_steps, axis=0)
                    track(np.concatenate([interp, hold]), last_grip, b"R", noisy=cfg.interpolation_noise)
                track(seg.targets[a:b], seg.gripper[a:b], lab, *self._closed_loop(seg, a, b))
            last_target = track.rec.episode.target_pose[-1]
        return last_target

    def _replan(self, seg: Segment, a: int, b: int, start: np.ndarray, seed: int) -> None:
        """Plan R run a..b. A model may leave a grasp or release inside R (the paper's prompt calls
        grasping a skill), so at each gripper event the plan ends at the source's pose there, the
        hand holds while the fingers move, and the rest is planned with the new grip and load."""
        ctx = self.ctx if self.cfg.replan == "planner" else ReplanContext(None, [], None)
        cuts, held, end = [a, *gripper_events(seg.gripper, a, b), b], seg.held, None
        for i, (s, e) in enumerate(zip(cuts[:-1], cuts[1:])):
            if i > 0:  # the fingers move with the hand held where the planned approach ended
                held = seg.grasped if seg.gripper[s] > 0 else None
                self.track(np.repeat(end[None], GRIP_HOLD, axis=0), seg.gripper[s], b"R")
                start = self.track.rec.episode.target_pose[-1]
            goal = seg.targets[e] if e < len(seg.targets) else seg.targets[e - 1]
            event = None if e == b else ("grasp" if seg.gripper[e] > 0 else "release")
            run = RRun(start, goal, e - s, held, seg.targets[s:e], float(seg.gripper[s]), event, seg.grasped)
            self.track(plan_run(self.env, ctx, run, seed + i), seg.gripper[s], b"R")
            end = self._settle(ctx, run, seg.gripper[s])

    def _settle(self, ctx: ReplanContext, run: RRun, grip: float) -> np.ndarray:
        """Where the run ends: a grasp or release happens where its stage's sub-goal holds on the live
        keypoints, judged on arrival (objects dropped at reset may still be settling when the run is
        planned: a Square nut sits 6 cm above its resting place then); a short straight move gets there."""
        end = settle_goal(self.env, ctx, run).goal
        if end is not run.goal:
            last = self.track.rec.episode.target_pose[-1]
            n = int(np.ceil(np.linalg.norm(end[:3, 3] - last[:3, 3]) / ctx.planner.config.step_pos))
            if n > 0:
                self.track(G.interpolate_poses(last, end, n), grip, b"R")
        return end

    def _closed_loop(self, seg: Segment, a: int, b: int) -> tuple[CatchUp | None, Servo | None]:
        """The execution extras that act on poses a..b of ``seg`` (both only while an object is held)."""
        ex = self.cfg.execution
        catch = CatchUp(ex.catch_up, ex.catch_up_tol) if seg.held and ex.catch_up else None
        servo = Servo(ex.servo, seg.held_path[a:b], seg.held) if ex.servo and seg.held_path is not None else None
        return catch, servo


def run_attempt(
    env: Simulator, sources: list[SourceDemo], cfg: GenerationConfig, seed: int, cameras=(), ctx: ReplanContext | None = None,
) -> AttemptResult:
    """Reset to scene ``seed`` and generate one demo; success is the OR over all steps."""
    rng = np.random.default_rng(seed)
    env.reset(seed)
    segments = [subtask_segments(src, env.task, rng, snap=cfg.snap_boundaries) for src in sources]
    rec = Recorder(env, cameras=cameras)
    track = _Tracker(env, rec, cfg.action_noise, rng)
    executor = _Executor(env, cfg, track, ctx)
    last_target, last_grip = env.eef_pose(), -1.0
    inds: list[int] = []
    failed: int | None = None
    sub_steps: list[int] = []
    for k, sub in enumerate(env.task.subtasks):
        keep = inds[0] if inds and not cfg.select_src_per_subtask else None
        seg = choose_segment(env, sources, segments, k, cfg, rng, source=keep)
        inds.append(seg.source)
        before = len(rec.episode)
        last_target = executor.segment(seg, last_target, last_grip, seed + k)
        last_grip = float(seg.gripper[-1])
        sub_steps.append(len(rec.episode) - before)
        if failed is None and sub.term_signal is not None:
            sig = rec.episode.signals.get(sub.term_signal, [])[before:]
            if not any(sig) and not env.term_signals().get(sub.term_signal, 0):
                failed = k
    ep = rec.episode
    ep.src_demo_inds = inds
    ep.attrs["seed"] = seed
    ep.extra["pose_labels"] = np.asarray(track.labels, dtype="S1")
    return AttemptResult(rec.success_any, ep, inds, failed, len(ep), _reason(env, rec.success_any, failed), sub_steps)


def _reason(env: Simulator, ok: bool, failed: int | None) -> str:
    if ok:
        return ""
    if failed is not None:
        s = env.task.subtasks[failed]
        return f"subtask {failed} ({s.object_ref}:{s.term_signal}) signal never fired"
    last = env.task.subtasks[-1]
    return f"subtask {len(env.task.subtasks) - 1} ({last.object_ref}) ended without task success"
