"""Keypoints on the rendered robosuite Square scene: on task-object surfaces, and following the nut."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from hybridgen.keypoints import MujocoViewer, ProposalConfig, propose_keypoints, task_object_ids, world_positions

from .conftest import body_surface_distance

pytestmark = pytest.mark.sim

OBJECTS = {"square_nut": "SquareNut_main", "square_peg": "peg1"}
TEXT = "pick up the square nut and place it onto the square peg"


@pytest.fixture(scope="module")
def square():
    robosuite = pytest.importorskip("robosuite")
    env = robosuite.make("NutAssemblySquare", robots="Panda", has_renderer=False, has_offscreen_renderer=False,
                         use_camera_obs=False, hard_reset=False)
    env.reset()
    model, data = env.sim.model._model, env.sim.data._data
    viewer = MujocoViewer(model, 128, 128)
    obs = viewer.observe(data, "agentview")
    yield env, model, data, obs, viewer
    viewer.close()
    env.close()


def _nut_qpos(model, nut: int) -> int:
    return int(model.jnt_qposadr[model.body_jntadr[nut]])


def test_mask_keypoints_lie_on_task_objects(square):
    env, model, data, obs, _ = square
    ids = task_object_ids(model, OBJECTS)
    kps = propose_keypoints(obs, model, data, ids).keypoints
    assert kps.source == "mask"
    grip = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "gripper0_right_grip_site")]
    assert kps.detections[0].keypoint.body == "end_effector" and np.allclose(kps.detections[0].world, grip)
    rest = kps.detections[1:]
    assert {k.mujoco_body for k in rest} == {"SquareNut_main", "peg1"}
    assert {k.keypoint.body for k in rest} == {"square_nut", "square_peg"}
    for k in rest:
        d = body_surface_distance(model, data, k.body_id, k.world, group=1)
        assert d < 0.01, (k.keypoint.index, k.mujoco_body, d)
    json.dumps(kps.to_dict())


def test_keypoints_move_with_the_nut(square):
    env, model, data, obs, viewer = square
    ids = task_object_ids(model, OBJECTS)
    kps = propose_keypoints(obs, model, data, ids, ProposalConfig(bandwidth=0.02)).keypoints
    nut = ids["square_nut"]
    assert sum(k.body_id == nut for k in kps.detections) >= 2
    saved = env.sim.get_state().flatten()
    try:
        adr = _nut_qpos(model, nut)
        old_pos = data.xpos[nut].copy()
        new_pos = old_pos + np.array([0.08, -0.12, 0.0])
        theta = 0.7
        data.qpos[adr:adr + 3] = new_pos
        dq = np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])
        q = np.empty(4)
        mujoco.mju_mulQuat(q, dq, data.qpos[adr + 3:adr + 7].copy())
        data.qpos[adr + 3:adr + 7] = q
        mujoco.mj_forward(model, data)
        moved = world_positions(kps, model, data)
        rz = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
        for k, p0, p1 in zip(kps.detections, kps.world, moved):
            if k.body_id == nut:
                expected = rz @ (p0 - old_pos) + new_pos
                assert np.linalg.norm(p1 - expected) < 1e-6
                assert np.linalg.norm(p1 - p0) > 0.05
                assert body_surface_distance(model, data, nut, p1, group=1) < 0.01
            elif k.mujoco_body == "peg1":
                assert np.allclose(p1, p0)
        # a fresh proposal in the moved scene finds the nut where the bound keypoints went
        fresh = propose_keypoints(viewer.observe(data, "agentview"), model, data, ids).keypoints
        fresh_nut = np.array([k.world for k in fresh.detections if k.body_id == nut])
        moved_nut = moved[[k.body_id == nut for k in kps.detections]]
        assert np.linalg.norm(fresh_nut.mean(0) - moved_nut.mean(0)) < 0.06
    finally:
        env.sim.set_state_from_flattened(saved)
        env.sim.forward()


def test_clip_source_end_to_end_with_random_model(square):
    pytest.importorskip("open_clip")
    from hybridgen.keypoints import OpenClipDense

    env, model, data, obs, _ = square
    ids = task_object_ids(model, OBJECTS)
    enc = OpenClipDense("ViT-B-32", None)
    a = propose_keypoints(obs, model, data, ids, encoder=enc, text=TEXT, source_name="clip:ViT-B-32")
    b = propose_keypoints(obs, model, data, ids, encoder=enc, text=TEXT, source_name="clip:ViT-B-32")
    assert a.heatmap.shape == (128, 128) and np.isfinite(a.heatmap).all()
    assert np.array_equal(a.heatmap, b.heatmap) and a.keypoints.to_dict() == b.keypoints.to_dict()
    kps = a.keypoints
    # CLIP ranks the mask candidates (the same points), it does not propose other ones
    masks = propose_keypoints(obs, model, data, ids)
    assert kps.source == "clip:ViT-B-32" and a.candidates == masks.candidates and len(kps) == len(masks.keypoints)
    mask_pts = {tuple(np.round(p, 9)) for p in masks.keypoints.world[1:]}
    assert set(kps.bodies[1:]) <= {"SquareNut_main", "peg1"}
    for k in kps.detections[1:]:
        assert body_surface_distance(model, data, k.body_id, k.world, group=1) < 0.01
    scores = [k.score for k in kps.detections[1:]]
    assert scores == sorted(scores, reverse=True)
    assert sum(tuple(np.round(p, 9)) in mask_pts for p in kps.world[1:]) >= len(kps) - 2  # ties may pick another member


def test_run_keypoints_command_writes_png_and_json(tmp_path):
    sim = pytest.importorskip("hybridgen.sim")
    from PIL import Image

    from hybridgen.keypoints import positions_at_state
    from hybridgen.keypoints.command import run_keypoints

    env = sim.make_env("square_d0")
    try:
        rec = run_keypoints("square_d0", seed=3, out_png=tmp_path / "kp.png", out_json=tmp_path / "kp.json",
                            height=128, width=128, env=env)
        assert rec["source"] == "mask" and rec["keypoints"][0]["object"] == "end_effector"
        on_disk = json.loads((tmp_path / "kp.json").read_text())
        assert on_disk == json.loads(json.dumps(rec))
        for k in on_disk["keypoints"]:
            assert set(k) >= {"index", "world", "pixel", "body", "body_frame"}
        assert {k["body"] for k in on_disk["keypoints"][1:]} <= {"SquareNut_main", "peg1"}
        # the offline program's named keypoints placed in the same scene: peg top 10 cm above its origin
        named = on_disk["bundled"]
        assert [k["index"] for k in named] == list(range(6)) and named[3]["object"] == "square_peg"
        assert np.allclose(named[3]["world"], env.object_pose("square_peg")[:3, 3] + [0, 0, 0.1], atol=1e-6)
        assert np.asarray(Image.open(tmp_path / "kp.png")).shape == (128, 128, 3)
        # the body-bound keypoints of seed 3 are recovered from its saved state in another scene
        from hybridgen.keypoints.extract import extract_from_env

        env.reset(3)
        state = env.get_state()
        result, _ = extract_from_env(env, "agentview", 128, 128)
        env.reset(4)
        back = positions_at_state(result.keypoints, env, state)
        assert np.abs(back - result.keypoints.world).max() < 1e-6
        assert np.allclose(np.array([k["world"] for k in on_disk["keypoints"]]), result.keypoints.world, atol=1e-5)
    finally:
        env.close()
