"""ReplanContext holds the one keypoint type and still travels to worker processes."""

from __future__ import annotations

import pickle

import numpy as np

from hybridgen.constraints.bundled import bundled_program_text
from hybridgen.keypoints.bundled import bundled_keypoints
from hybridgen.constraints.program import parse_program
from hybridgen.generation.replan import ReplanContext
from hybridgen.keypoints.keypoint import END_EFFECTOR


class _Scene:
    """Hand and object poses, as a Simulator reports them."""

    def __init__(self, rng: np.random.Generator):
        self.poses = {}
        for body in (END_EFFECTOR, "square_nut", "square_peg"):
            pose = np.eye(4)
            pose[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
            pose[:3, 3] = rng.normal(size=3)
            self.poses[body] = pose

    def eef_pose(self) -> np.ndarray:
        return self.poses[END_EFFECTOR]

    def object_pose(self, name: str) -> np.ndarray:
        return self.poses[name]


def test_bundled_context_pickles_with_its_keypoints_and_program():
    ctx = ReplanContext.from_bundled("square", parse_program(bundled_program_text("square"), origin="offline:square"))
    back = pickle.loads(pickle.dumps(ctx))
    assert back.keypoints == ctx.keypoints == list(bundled_keypoints("square"))
    assert back.program.source_text == ctx.program.source_text and back.program.origin == "offline:square"
    assert back.ee_index == 0 and back.held_indices("square_nut") == [0, 1, 2, 5] and back.held_indices(None) == [0]
    scene = _Scene(np.random.default_rng(0))
    kp = back.world_keypoints(scene)
    assert kp.shape == (6, 3)
    assert all(np.array_equal(kp[i], k.world(scene.poses)) for i, k in enumerate(back.keypoints))
