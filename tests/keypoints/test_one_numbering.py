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


def test_offline_run_resolves_the_bundled_keys_onto_the_extraction(tmp_path):
    """The offline oracle's program is rewritten to the extracted numbering: the image, keypoints.json,
    the program and the planner share one list (named keys on an extracted point within 1.5 cm, else appended)."""
    import json

    from hybridgen.config import RunConfig
    from hybridgen.generation.pipeline import analyze_run_sources, keypoint_context, keypoint_scene
    from hybridgen.keypoints.bundled import bundled_keypoints
    from hybridgen.cli import main

    src = tmp_path / "source.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--seed", "2", "--out", str(src)]) == 0
    cfg = RunConfig(task="square_d1", out=str(tmp_path / "run"), source=str(src))
    run = tmp_path / "run"
    run.mkdir()
    keypoint_scene(cfg, run, src)
    rec = json.loads((run / "keypoints.json").read_text())
    mapping = {int(k): v for k, v in rec["named_mapping"].items()}
    analyze_run_sources(cfg, src)
    ctx = keypoint_context(cfg, run, src)
    assert ctx.keypoints == list(read_proposal(run / "keypoints.json")) and len(ctx.keypoints) == len(rec["keypoints"])
    named = bundled_keypoints("square")
    for k in named:
        j = mapping[k.index]
        run_kp = ctx.keypoints[j]
        assert run_kp.body == k.body
        gap = np.linalg.norm(np.subtract(run_kp.point, k.point))
        assert gap == 0.0 if j in rec["named_added"] else gap <= 0.015
    assert set(rec["named_added"]) == set(range(len(ctx.keypoints) - len(rec["named_added"]), len(ctx.keypoints)))
    assert mapping[0] == 0 and mapping[1] not in rec["named_added"]  # the nut handle is a surface point
    assert mapping[2] in rec["named_added"]  # the nut's hole centre is not
    assert [s.grasp_keypoint for s in ctx.program.stages] == [mapping[1], -1, -1]
    assert ctx.program.origin.endswith("renumbered to the run's keypoints")
