"""One extraction, one numbering: the planner's keypoint i in a new scene is the image's keypoint i.

The keypoints are extracted once in the source scene (what the model is shown); the
planner reads that list back and places each keypoint through its body frame.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hybridgen.generation.replan import ReplanContext
from hybridgen.keypoints.binding import body_pose
from hybridgen.keypoints.command import source_scene
from hybridgen.keypoints.serialize import read_proposal
from hybridgen.sim import make_env

pytestmark = pytest.mark.sim


def _in_body(env, body: str, world: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """A world point in the frame of MuJoCo body ``body`` in the env's scene now."""
    pose = body_pose(env.mj_model, env.mj_data, mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_BODY, body))
    return pose[:3, :3].T @ (np.asarray(world, dtype=float) - pose[:3, 3])


def test_planner_keypoint_i_is_image_keypoint_i_in_a_new_scene(tmp_path):
    env = make_env("square_d1")  # D1 places nut and peg anew in each scene
    try:
        env.reset(3)
        state = env.get_state()
        scene = source_scene(state.flat, state.model_xml, env, {"scene": "reset 3"})
        scene.write(tmp_path / "kp.png", tmp_path / "kp.json")
        drawn = scene.record["keypoints"]  # what the image shows, keypoint i at its pixel
        assert [d["index"] for d in drawn] == list(range(len(drawn))) and len(drawn) >= 3
        src_frame = {d["index"]: _in_body(env, d["body"], d["world"]) for d in drawn[1:]}
        nut_before = env.object_pose("square_nut")[:3, 3]
        ctx = ReplanContext(None, list(read_proposal(tmp_path / "kp.json")))
        env.reset(11)
        assert np.linalg.norm(env.object_pose("square_nut")[:3, 3] - nut_before) > 0.01  # a different scene
        planned = ctx.world_keypoints(env)
        assert len(planned) == len(drawn)
        np.testing.assert_allclose(planned[0], env.eef_pose()[:3, 3], atol=1e-9)  # 0 is the hand
        for d in drawn[1:]:
            i = d["index"]
            assert ctx.keypoints[i].body == d["object"]
            err = np.linalg.norm(_in_body(env, d["body"], planned[i]) - src_frame[i])
            assert err < 1e-3, (i, d["object"], err)
    finally:
        env.close()
