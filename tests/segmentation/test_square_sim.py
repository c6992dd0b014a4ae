"""Real Square demos from the simulator: physics labels, contact refinement, video rendering."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def demo():
    from hybridgen.sim import make_env
    from hybridgen.sources.collect import collect_one

    env = make_env("square_d0")
    for seed in range(4):
        ep = collect_one(env, seed)
        if ep.success:
            break
    assert ep.success, "the scripted expert failed 4 times"
    yield env, ep
    env.close()


def record_of(ep):
    from hybridgen.segmentation import DemoRecord

    return DemoRecord(
        eef_pose=np.asarray(ep.eef_pose), object_poses={k: np.asarray(v) for k, v in ep.object_poses.items()},
        gripper_action=np.asarray(ep.gripper_action), states=np.asarray(ep.states), model_xml=ep.model_xml,
        name="demo_0",
    )


def phases(rec):
    """Steps of the demo by what the nut is doing (from poses alone)."""
    nut = rec.object_poses["square_nut"][:, :3, 3]
    peg = rec.object_poses["square_peg"][:, :3, 3]
    closed = rec.gripper_action > 0
    close_step = int(np.argmax(closed))
    handle = nut + np.einsum("tij,j->ti", rec.object_poses["square_nut"][:, :3, :3], [0.054, 0.0, 0.0])
    held = closed & (np.linalg.norm(rec.eef_pose[:, :3, 3] - handle, axis=1) < 0.03)
    horizontal = np.linalg.norm((nut - peg)[:, :2], axis=1)
    lifted = (nut[:, 2] - nut[0, 2]) > 0.05
    transport = np.flatnonzero(closed & lifted & (horizontal > 0.12))
    on_peg = np.flatnonzero(held & (horizontal < 0.02) & ((nut - peg)[:, 2] < 0.08))  # nut below the peg top
    return close_step, transport, on_peg


def test_physics_labels_on_a_real_square_demo(demo) -> None:
    from hybridgen.segmentation.analyze import physics_labels
    from hybridgen.tasks import get_task

    env, ep = demo
    rec = record_of(ep)
    close_step, transport, on_peg = phases(rec)
    assert len(transport) > 10 and len(on_peg) > 3
    res = physics_labels(rec, get_task("square_d0"))
    d = res.labels == b"D"
    assert d[close_step: close_step + 8].all()  # grasp closure
    assert not d[transport].any()  # transport: R
    assert d[on_peg].all()  # insertion onto the peg: D
    assert not d[: max(0, close_step - 5)].any()  # approach: R
    refined = physics_labels(rec, get_task("square_d0"), env=env)
    assert refined.method == "physics+contacts"
    rd = refined.labels == b"D"
    assert rd[on_peg].all() and not rd[transport].any() and rd.sum() >= d.sum() - 5


def test_model_extents_match_the_family_table(demo) -> None:
    from hybridgen.segmentation import family_extents
    from hybridgen.segmentation.replay import model_extents

    env, ep = demo
    boxes = model_extents(env, ["square_nut", "square_peg"], np.asarray(ep.states[0]), ep.model_xml)
    table = family_extents("square")
    for name in boxes:
        np.testing.assert_allclose(boxes[name].center, table[name].center, atol=1e-3)
        np.testing.assert_allclose(boxes[name].half, table[name].half, atol=1e-3)


def test_render_demo_video_from_states(demo) -> None:
    from hybridgen.segmentation.replay import render_demo_video

    env, ep = demo
    states = np.asarray(ep.states)[::20]
    vid = render_demo_video(env, states, fps=20.0, model_xml=ep.model_xml, height=64, width=64)
    assert vid.frames.shape == (len(states), 64, 64, 3) and vid.fps == 20.0
    diffs = np.abs(np.diff(vid.frames.astype(int), axis=0)).mean(axis=(1, 2, 3))
    assert (diffs > 0).sum() >= len(states) // 2  # the robot moves between sampled states
    again = render_demo_video(env, states[:1], fps=20.0, model_xml=ep.model_xml, height=64, width=64)
    np.testing.assert_array_equal(again.frames[0], vid.frames[0])  # rendering a state is deterministic
