"""Proposed keypoints bound to MuJoCo bodies, so they follow objects into new scenes.

A keypoint found on the nut in the source scene must sit at the same place on the nut
after the nut has been moved, and travel with the gripper once the nut is grasped.
Each :class:`~hybridgen.keypoints.keypoint.Keypoint` stores its point in its body's
frame; a :class:`Detection` adds where the proposal saw it, so world positions can be
recomputed from the MuJoCo body poses of whatever sim state is asked about.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import KeypointError
from .keypoint import Keypoint


@dataclass(frozen=True)
class Detection:
    """A keypoint as the proposal found it: its world position, pixel and MuJoCo body then.

    ``keypoint.body`` is the task object's name (``"end_effector"`` for 0, ``""`` for a
    point on a body that is no task object); ``mujoco_body`` / ``body_id`` is the model
    body its point is expressed in.
    """

    keypoint: Keypoint
    world: np.ndarray
    pixel: tuple[int, int]  # (u, v) = (column, row) in the proposal image
    mujoco_body: str
    body_id: int
    score: float = 1.0

    def world_in(self, pose: np.ndarray) -> np.ndarray:
        """(3,) world position with its MuJoCo body at ``pose`` (4x4)."""
        return self.keypoint.world({self.keypoint.body: pose})


@dataclass(frozen=True)
class KeypointSet:
    """Numbered keypoints (0 = end-effector) and how they were found."""

    detections: tuple[Detection, ...]
    source: str  # "mask" or "clip:<model>"
    camera: str
    image_size: tuple[int, int]  # (height, width)
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.detections)

    @property
    def keypoints(self) -> tuple[Keypoint, ...]:
        return tuple(d.keypoint for d in self.detections)

    @property
    def world(self) -> np.ndarray:
        """(N, 3) positions in the scene they were proposed in."""
        return np.array([d.world for d in self.detections]).reshape(-1, 3)

    @property
    def bodies(self) -> list[str]:
        """MuJoCo body of each keypoint."""
        return [d.mujoco_body for d in self.detections]

    def to_dict(self) -> dict:
        """JSON-ready record (what ``hybridgen keypoints --json`` writes)."""
        from .serialize import proposal_to_dict

        return proposal_to_dict(self)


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
    for i, d in enumerate(kps.detections):
        if not 0 <= d.body_id < model.nbody:
            raise KeypointError(f"keypoint {d.keypoint.index}: body id {d.body_id} not in this model ({model.nbody} bodies)")
        out[i] = d.world_in(body_pose(model, data, d.body_id))
    return out


def positions_from_poses(kps: KeypointSet, poses: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 3) positions for hypothetical MuJoCo body poses {body name: 4x4}, e.g. a grasped nut in the planner.

    Keypoints whose body is missing from ``poses`` keep their proposal-time position
    (static bodies such as the peg or the table).
    """
    out = np.empty((len(kps), 3))
    for i, d in enumerate(kps.detections):
        out[i] = d.world_in(poses[d.mujoco_body]) if d.mujoco_body in poses else d.world
    return out


def positions_at_state(kps: KeypointSet, env, state) -> np.ndarray:
    """(N, 3) positions for a saved sim state of a ``hybridgen.sim`` env; the env's state is restored."""
    current = env.get_state()
    try:
        env.set_state(state)
        return world_positions(kps, env.mj_model, env.mj_data)
    finally:
        env.set_state(current)
