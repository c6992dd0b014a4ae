"""The per-step record of an episode: what robomimic stores plus MimicGen's datagen info.

Each step logs the state *before* the action, the observation it was taken from, the action,
and the datagen info (eef pose, object poses, term signals, commanded target pose, gripper
action), so that any saved demo can serve as a source for further generation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..sim.interface import Simulator


@dataclass
class Episode:
    """One demonstration in memory, written as ``data/demo_i`` by :mod:`hybridgen.dataset.hdf5`."""

    model_xml: str
    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    obs: dict[str, list[np.ndarray]] = field(default_factory=dict)
    eef_pose: list[np.ndarray] = field(default_factory=list)
    target_pose: list[np.ndarray] = field(default_factory=list)
    gripper_action: list[float] = field(default_factory=list)
    object_poses: dict[str, list[np.ndarray]] = field(default_factory=dict)
    signals: dict[str, list[int]] = field(default_factory=dict)
    success: bool = False
    attrs: dict = field(default_factory=dict)
    src_demo_inds: list[int] = field(default_factory=list)
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # more datagen_info keys (e.g. pose_labels)

    def __len__(self) -> int:
        return len(self.actions)

    def arrays(self) -> dict[str, np.ndarray]:
        """Stacked arrays keyed by their HDF5 path inside ``data/demo_i``."""
        n = len(self)
        out: dict[str, np.ndarray] = {
            "actions": np.asarray(self.actions, dtype=np.float64).reshape(n, -1),
            "states": np.asarray(self.states, dtype=np.float64).reshape(n, -1),
            "rewards": np.asarray(self.rewards, dtype=np.float64).reshape(n),
            "dones": _dones(n, self.success),
            "datagen_info/eef_pose": np.asarray(self.eef_pose).reshape(n, 4, 4),
            "datagen_info/target_pose": np.asarray(self.target_pose).reshape(n, 4, 4),
            "datagen_info/gripper_action": np.asarray(self.gripper_action, dtype=np.float64).reshape(n, 1),
        }
        for k, v in self.obs.items():
            out[f"obs/{k}"] = np.asarray(v)
        for k, v in self.object_poses.items():
            out[f"datagen_info/object_poses/{k}"] = np.asarray(v).reshape(n, 4, 4)
        for k, v in self.signals.items():
            out[f"datagen_info/subtask_term_signals/{k}"] = np.asarray(v, dtype=np.int64).reshape(n)
        for k, v in self.extra.items():
            out[f"datagen_info/{k}"] = np.asarray(v)
        if self.src_demo_inds:
            out["src_demo_inds"] = np.asarray(self.src_demo_inds, dtype=np.int64)
        return out


def _dones(n: int, success: bool) -> np.ndarray:
    d = np.zeros(n, dtype=np.int64)
    if n and success:
        d[-1] = 1
    return d


class Recorder:
    """Logs every executed step of a :class:`~hybridgen.sim.Simulator` for robomimic/MimicGen.

    It never steps the simulator: the executor calls :meth:`record` before its action,
    steps, then :meth:`record_outcome` (:func:`hybridgen.execution.execute` does all three).
    ``cameras`` lists (name, height, width) to render into ``obs/<name>_image`` each step;
    leave empty for the fast low-dim path.
    """

    def __init__(self, env: Simulator, cameras: tuple[tuple[str, int, int], ...] = (), full: bool = True):
        self._env = env
        self.cameras = cameras
        self.full = full
        self.episode = Episode(model_xml=env.model_xml())
        self.success_any = False

    def record(self, action: np.ndarray, target: np.ndarray | None = None) -> None:
        """Log the step about to execute ``action``: the state and observation it is taken from.

        ``target`` is the planned target pose (generation stores it noise-free, as MimicGen
        does); by default the pose the action itself commands.
        """
        env, ep = self._env, self.episode
        eef = env.eef_pose()
        ep.states.append(env.flat_state())
        ep.actions.append(np.array(action, dtype=float))
        ep.eef_pose.append(eef)
        ep.target_pose.append(env.action_to_target(action, eef) if target is None else np.asarray(target))
        ep.gripper_action.append(float(action[-1]))
        for name, pose in env.object_poses().items():
            ep.object_poses.setdefault(name, []).append(pose)
        for sig, val in env.term_signals().items():
            ep.signals.setdefault(sig, []).append(val)
        if self.full:
            for k, v in env.low_dim_obs().items():
                ep.obs.setdefault(k, []).append(v)
            for cam, h, w in self.cameras:
                ep.obs.setdefault(f"{_short(cam)}_image", []).append(env.render(cam, h, w).rgb)

    def record_outcome(self, success: bool) -> bool:
        """Log whether the step just executed solved the task (its reward); returns ``success``.

        The episode counts as a success once any step did (MimicGen's rule).
        """
        ok = bool(success)
        self.episode.rewards.append(float(ok))
        self.success_any |= ok
        self.episode.success = self.success_any
        return ok


def _short(cam: str) -> str:
    return "robot0_eye_in_hand" if cam in ("eye_in_hand", "robot0_eye_in_hand") else cam
