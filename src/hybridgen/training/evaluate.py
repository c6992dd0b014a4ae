"""Policy rollouts in our simulator layer: success rate and per-episode outcomes.

A checkpoint is robomimic's (``policy_from_checkpoint`` rebuilds the policy); the scene is ours:
:func:`hybridgen.sim.make_env` of the task with the training dataset's ``env_args`` kwargs. Each
episode resets to a seeded scene, feeds the policy the observation keys it was trained on (camera
images rendered at the training size, frame-stacked for BC-Transformer and Diffusion Policy as
robomimic's ``FrameStackWrapper`` does), and runs until success or the task's horizon.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import HybridGenError, TrainingError
from .backend import robomimic_modules

# evaluation scenes: far from the seeds collection and generation draw from
EVAL_SEED_BASE = 900_000_000
IMAGE_SUFFIX = "_image"
_CKPT_KEYS = ("model", "config", "algo_name", "shape_metadata", "env_metadata")


def episode_seed(seed: int, index: int) -> int:
    """Scene seed of evaluation episode ``index`` under ``--seed seed``."""
    return EVAL_SEED_BASE + 10_000 * int(seed) + int(index)


def camera_of(obs_key: str) -> str:
    """``agentview_image`` -> ``agentview``; ``robot0_eye_in_hand_image`` -> ``robot0_eye_in_hand``."""
    return obs_key[: -len(IMAGE_SUFFIX)]


@dataclass
class EpisodeOutcome:
    index: int
    seed: int
    success: bool
    steps: int


@dataclass
class EvalResult:
    """What ``hybridgen eval`` reports (and writes as JSON)."""

    task: str
    checkpoint: str
    episodes: int
    successes: int
    horizon: int
    seed: int
    seconds: float
    outcomes: list[EpisodeOutcome] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    def as_dict(self) -> dict:
        d = asdict(self)
        d["success_rate"] = self.success_rate
        return d

    def write(self, path: str | os.PathLike) -> None:
        tmp = Path(str(path) + ".tmp")
        tmp.write_text(json.dumps(self.as_dict(), indent=2))
        os.replace(tmp, path)


@dataclass
class PolicyInputs:
    """What a policy reads: low-dim keys, camera keys with their (H, W), and the frame stack."""

    low_dim: tuple[str, ...]
    images: dict[str, tuple[int, int]]
    frame_stack: int

    @staticmethod
    def from_config(config: Any, shape_meta: dict) -> "PolicyInputs":
        mods = config.observation.modalities.obs
        shapes = shape_meta["all_shapes"]
        images = {k: (int(shapes[k][1]), int(shapes[k][2])) for k in mods.rgb}  # processed shape (C, H, W)
        return PolicyInputs(tuple(mods.low_dim), images, int(config.train.frame_stack))


@dataclass
class LoadedPolicy:
    """A robomimic ``RolloutPolicy`` with what a rollout needs to know about it."""

    policy: Any
    inputs: PolicyInputs
    env_meta: dict
    algo_name: str
    path: str = ""

    @property
    def task(self) -> str | None:
        return self.env_meta.get("hybridgen_task")


# ----------------------------------------------------------------------------- checkpoints
def read_checkpoint(path: str | os.PathLike) -> dict:
    """A robomimic checkpoint dict, or :class:`TrainingError` naming the file and what is wrong."""
    rm = robomimic_modules()
    p = Path(path)
    if not p.is_file():
        raise TrainingError(f"{p}: no such checkpoint file")
    try:
        ckpt = rm.torch.load(str(p), map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for a bad file
        raise TrainingError(f"{p}: not a torch checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(ckpt, dict):
        raise TrainingError(f"{p}: holds a {type(ckpt).__name__}, not a robomimic checkpoint dict")
    missing = [k for k in _CKPT_KEYS if k not in ckpt]
    if missing:
        raise TrainingError(f"{p}: not a robomimic checkpoint (missing key {missing[0]!r})")
    return ckpt


def load_policy(path: str | os.PathLike, ckpt: dict | None = None) -> LoadedPolicy:
    """Rebuild the trained policy of a checkpoint on the CPU (or the GPU when there is one)."""
    rm = robomimic_modules()
    ckpt = read_checkpoint(path) if ckpt is None else ckpt
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # robomimic narrates the obs spec
            policy, _ = rm.file_utils.policy_from_checkpoint(ckpt_dict=ckpt, device=_device(rm), verbose=False)
            config, _ = rm.file_utils.config_from_checkpoint(ckpt_dict=ckpt)
    except Exception as exc:  # noqa: BLE001 - a damaged config or state dict
        raise TrainingError(f"{path}: robomimic cannot rebuild the policy ({type(exc).__name__}: {exc})") from None
    inputs = PolicyInputs.from_config(config, ckpt["shape_metadata"])
    return LoadedPolicy(policy, inputs, dict(ckpt["env_metadata"]), str(ckpt["algo_name"]), str(path))


def _device(rm: Any) -> Any:
    return rm.torch.device("cuda" if rm.torch.cuda.is_available() else "cpu")


def check_task(env_meta: dict, task: str, where: str = "checkpoint") -> None:
    """The task must be the one the training data came from (``env_args['hybridgen_task']``)."""
    from ..tasks import get_task

    spec = get_task(task)
    trained = env_meta.get("hybridgen_task")
    if trained is not None and trained != task:
        raise TrainingError(
            f"{where}: trained on {trained!r} data (env_metadata['hybridgen_task']); --task {task!r} does not match"
        )
    env_name = env_meta.get("env_name")
    if env_name != spec.env_name:
        raise TrainingError(
            f"{where}: trained in env {env_name!r} (env_metadata['env_name']); task {task!r} runs {spec.env_name!r}"
        )


def make_eval_env(env_meta: dict, task: str) -> Any:
    """Our simulator for ``task`` with the training dataset's env kwargs (``env_meta['env_kwargs']``)."""
    from .. import sim

    kwargs = dict(env_meta.get("env_kwargs", {}))
    upgrade = getattr(sim, "upgrade_controller_config", None)
    if upgrade is not None and "controller_configs" in kwargs:
        kwargs["controller_configs"] = upgrade(kwargs["controller_configs"])
    return sim.make_env(task, **kwargs)


# ----------------------------------------------------------------------------- rollouts
class ObservationFeed:
    """Observations in the policy's format: selected keys, images rendered, frames stacked."""

    def __init__(self, env: Any, inputs: PolicyInputs):
        self.env, self.inputs = env, inputs
        self._history: deque = deque(maxlen=max(1, inputs.frame_stack))

    def _current(self) -> dict[str, np.ndarray]:
        low = self.env.low_dim_obs()
        ob = {k: np.asarray(low[k]) for k in self.inputs.low_dim}
        for key, (h, w) in self.inputs.images.items():
            ob[key] = self.env.render(camera_of(key), h, w).rgb
        return ob

    def reset(self) -> dict[str, np.ndarray]:
        ob = self._current()
        self._history.clear()
        for _ in range(self._history.maxlen):
            self._history.append(ob)  # pad with the first frame, like FrameStackWrapper
        return self._stacked()

    def step(self) -> dict[str, np.ndarray]:
        self._history.append(self._current())
        return self._stacked()

    def _stacked(self) -> dict[str, np.ndarray]:
        if self.inputs.frame_stack <= 1:
            return dict(self._history[-1])
        return {k: np.stack([h[k] for h in self._history]) for k in self._history[-1]}


def run_episode(
    policy: LoadedPolicy, env: Any, index: int, seed: int, horizon: int, on_frame: Callable[[Any], None] | None = None
) -> EpisodeOutcome:
    """One rollout from the seeded scene; success as soon as the task check passes."""
    env.reset(seed)
    feed = ObservationFeed(env, policy.inputs)
    policy.policy.start_episode()
    ob = feed.reset()
    for t in range(horizon):
        if on_frame is not None:
            on_frame(env)
        action = np.clip(np.asarray(policy.policy(ob), dtype=float).reshape(-1), -1.0, 1.0)
        try:
            env.step(action)
        except HybridGenError:  # a simulator blow-up ends the episode as a failure
            return EpisodeOutcome(index=index, seed=seed, success=False, steps=t + 1)
        if env.is_success():
            return EpisodeOutcome(index=index, seed=seed, success=True, steps=t + 1)
        ob = feed.step()
    return EpisodeOutcome(index=index, seed=seed, success=False, steps=horizon)


def evaluate_policy(
    policy: LoadedPolicy,
    env: Any,
    task: str,
    episodes: int,
    seed: int = 0,
    horizon: int | None = None,
    video: str | os.PathLike | None = None,
    video_episodes: int = 3,
    progress: bool = True,
) -> EvalResult:
    """``episodes`` rollouts; ``video`` records the first ``video_episodes`` of them (agentview)."""
    from ..tasks import get_task

    horizon = int(horizon or get_task(task).horizon)
    result = EvalResult(task=task, checkpoint=policy.path, episodes=episodes, successes=0, horizon=horizon,
                        seed=seed, seconds=0.0)
    frames: list[np.ndarray] = []
    t0 = time.perf_counter()
    bar = _bar(episodes, f"eval {task}", progress)
    with _single_thread():
        for i in range(episodes):
            grab = (lambda e: frames.append(e.render("agentview", 256, 256).rgb)) if video and i < video_episodes else None
            out = run_episode(policy, env, i, episode_seed(seed, i), horizon, grab)
            result.outcomes.append(out)
            result.successes += int(out.success)
            bar.update(1)
            bar.set_postfix(success=f"{result.successes}/{i + 1}")
    bar.close()
    result.seconds = time.perf_counter() - t0
    if video and frames:
        import imageio

        imageio.mimwrite(str(video), np.stack(frames), fps=20, macro_block_size=1)
    return result


def evaluate_checkpoint(
    checkpoint: str | os.PathLike,
    task: str,
    episodes: int = 50,
    seed: int = 0,
    video: str | os.PathLike | None = None,
    out_json: str | os.PathLike | None = None,
    horizon: int | None = None,
    progress: bool = True,
) -> EvalResult:
    """``hybridgen eval``: load, check the task against the checkpoint's dataset, roll out, write JSON."""
    if episodes < 1:
        raise TrainingError(f"--episodes must be at least 1 (got {episodes})")
    if horizon is not None and horizon < 1:
        raise TrainingError(f"--horizon must be at least 1 (got {horizon})")
    ckpt = read_checkpoint(checkpoint)
    check_task(ckpt["env_metadata"], task, str(checkpoint))
    policy = load_policy(checkpoint, ckpt)
    env = make_eval_env(policy.env_meta, task)
    try:
        result = evaluate_policy(policy, env, task, episodes, seed=seed, horizon=horizon, video=video, progress=progress)
    finally:
        env.close()
    if out_json:
        result.write(out_json)
    return result


@contextlib.contextmanager
def _single_thread():
    """One torch thread while rolling out: batch-1 inference gains nothing from more, and on a
    busy 2-core machine two threads made a BC-RNN step ~15x slower (67 ms vs 4 ms)."""
    torch = robomimic_modules().torch
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _bar(total: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, leave=False, dynamic_ncols=True)
