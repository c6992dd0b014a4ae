"""Keypoints attached to MuJoCo bodies, so they follow objects into new scenes.

A keypoint found on the nut in the source scene must sit at the same place on the nut
after the nut has been moved, and travel with the gripper once the nut is grasped.
Storing each point in its body's frame gives both for free: world positions are
recomputed from the body poses of whatever sim state is asked about.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import KeypointError


@dataclass(frozen=True)
class Keypoint:
    """One numbered keypoint; ``local`` is its position in ``body``'s frame."""

    index: int
    world: np.ndarray
    pixel: tuple[int, int]  # (u, v) = (column, row) in the proposal image
    body: str
    body_id: int
    local: np.ndarray
    score: float = 1.0
    label: str = ""  # logical object name ("end_effector", "square_nut", ...) when known

    def to_dict(self) -> dict:
        """JSON-ready record (what ``hybridgen keypoints --json`` writes)."""
        return {
            "index": self.index,
            "world": [round(float(v), 6) for v in self.world],
            "pixel": [int(self.pixel[0]), int(self.pixel[1])],
            "body": self.body,
            "object": self.label,
            "body_frame": [round(float(v), 6) for v in self.local],
            "score": round(float(self.score), 6),
        }


@dataclass(frozen=True)
class KeypointSet:
    """Numbered keypoints (0 = end-effector) and how they were found."""

    keypoints: tuple[Keypoint, ...]
    source: str  # "mask" or "clip:<model>"
    camera: str
    image_size: tuple[int, int]  # (height, width)
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.keypoints)

    @property
    def world(self) -> np.ndarray:
        """(N, 3) positions in the scene they were proposed in."""
        return np.array([k.world for k in self.keypoints]).reshape(-1, 3)

    @property
    def bodies(self) -> list[str]:
        return [k.body for k in self.keypoints]

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "camera": self.camera,
            "image_size": list(self.image_size),
            "keypoints": [k.to_dict() for k in self.keypoints],
            **({"meta": self.meta} if self.meta else {}),
        }


def body_pose(model, data, body_id: int) -> np.ndarray:
    """4x4 world pose of a body at the current (forwarded) ``data``."""
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(data.xmat[body_id]).reshape(3, 3)
    pose[:3, 3] = data.xpos[body_id]
    return pose


def to_body_frame(model, data, body_id: int, point_world: np.ndarray) -> np.ndarray:
    """Position of a world point in a body's frame (inverse rigid transform)."""
    pose = body_pose(model, data, body_id)
    return pose[:3, :3].T @ (np.asarray(point_world, float) - pose[:3, 3])


def world_positions(kps: KeypointSet, model, data) -> np.ndarray:
    """(N, 3) keypoint world positions for the state currently in ``data`` (after mj_forward)."""
    out = np.empty((len(kps), 3))
    for i, k in enumerate(kps.keypoints):
        if not 0 <= k.body_id < model.nbody:
            raise KeypointError(f"keypoint {k.index}: body id {k.body_id} not in this model ({model.nbody} bodies)")
        pose = body_pose(model, data, k.body_id)
        out[i] = pose[:3, :3] @ k.local + pose[:3, 3]
    return out


def positions_from_poses(kps: KeypointSet, poses: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 3) positions for hypothetical body poses {body name: 4x4}, e.g. a grasped nut in the planner.

    Keypoints whose body is missing from ``poses`` keep their proposal-time position
    (static bodies such as the peg or the table).
    """
    out = np.empty((len(kps), 3))
    for i, k in enumerate(kps.keypoints):
        if k.body in poses:
            pose = np.asarray(poses[k.body], float)
            out[i] = pose[:3, :3] @ k.local + pose[:3, 3]
        else:
            out[i] = k.world
    return out


def positions_at_state(kps: KeypointSet, env, state) -> np.ndarray:
    """(N, 3) positions for a saved sim state of a ``hybridgen.sim`` env; the env's state is restored."""
    current = env.get_state()
    try:
        env.set_state(state)
        return world_positions(kps, env.mj_model, env.mj_data)
    finally:
        env.set_state(current)
