"""The keypoint: a numbered point fixed in a body's frame.

Every keypoint in hybridgen (proposed in a scene, bundled with an offline program, read
back from a run's keypoints.json, handed to the planner) is one :class:`Keypoint`.
Storing the point in its body's frame is what lets it follow its object into new scenes
and ride with the hand once grasped; :meth:`Keypoint.world` is the one place the
body-frame-to-world formula is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..errors import KeypointError

END_EFFECTOR = "end_effector"  # the body name of the hand (keypoint 0 by convention)


@dataclass(frozen=True)
class Keypoint:
    """Keypoint ``index`` at ``point`` (metres) in the frame of ``body``.

    ``body`` is a task object name (``"square_nut"``) or :data:`END_EFFECTOR`; ``name``
    says what the point is (``"nut handle"``) where that is known.
    """

    index: int
    body: str
    point: tuple[float, float, float]
    name: str = ""

    def __post_init__(self) -> None:
        point = tuple(float(v) for v in np.asarray(self.point, dtype=float).reshape(-1))
        if len(point) != 3 or not all(math.isfinite(v) for v in point):
            raise KeypointError(f"keypoint {self.index}: point {self.point!r} is not 3 finite numbers")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "index", int(self.index))

    @property
    def on_hand(self) -> bool:
        """Whether the keypoint is the end-effector's (it moves with the hand, not an object)."""
        return self.body == END_EFFECTOR

    def world(self, poses: Mapping[str, np.ndarray]) -> np.ndarray:
        """(3,) world position for the body poses ``poses`` {body: 4x4 world pose}."""
        if self.body not in poses:
            raise KeypointError(f"keypoint {self.index}: no pose for its body {self.body!r}")
        pose = np.asarray(poses[self.body], dtype=float)
        return pose[:3, :3] @ np.asarray(self.point, dtype=float) + pose[:3, 3]


def world_points(keypoints: Sequence[Keypoint], poses: Mapping[str, np.ndarray]) -> np.ndarray:
    """(K, 3) world positions of ``keypoints`` in list order (each through :meth:`Keypoint.world`)."""
    return np.asarray([k.world(poses) for k in keypoints]).reshape(-1, 3)


def env_poses(env: Any, bodies: Iterable[str], ee_pose: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Poses of ``bodies`` in a ``hybridgen.sim`` env now: the grip site for the hand, else the object's body.

    ``ee_pose`` stands in for the grip site (a hypothetical hand pose); the env is only
    asked for the bodies named, so a keypoint-free hand is never looked up.
    """
    out: dict[str, np.ndarray] = {}
    for body in dict.fromkeys(bodies):
        if body == END_EFFECTOR:
            out[body] = env.eef_pose() if ee_pose is None else ee_pose
        else:
            out[body] = env.object_pose(body)
    return out


def end_effector_index(keypoints: Sequence[Keypoint]) -> int | None:
    """List position of the first hand keypoint (None without one)."""
    return next((i for i, k in enumerate(keypoints) if k.on_hand), None)
