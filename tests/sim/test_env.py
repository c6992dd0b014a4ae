"""The env interface against the real robosuite simulator."""

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.sim import make_env

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def env():
    e = make_env("square_d1")
    yield e
    e.close()


def test_same_seed_same_scene_and_ranges(env):
    env.reset(11)
    a = env.object_poses()
    env.reset(12)
    env.reset(11)
    b = env.object_poses()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-12)
    peg, nut = a["square_peg"][:3, 3], a["square_nut"][:3, 3]
    assert -0.1 - 1e-9 <= peg[0] <= 0.3 + 1e-9 and -0.2 - 1e-9 <= peg[1] <= 0.2 + 1e-9
    assert np.linalg.norm(peg[:2] - nut[:2]) >= 0.15


def test_round_peg_is_out_of_the_scene_and_nuts_land_where_placed():
    """MimicGen's Square D1/D2 remove the round peg; with it on the table, wide nut ranges dropped
    nuts onto it (one landed 40 cm away, turned 132 deg) and every transform then aimed at the old pose."""
    import mujoco

    from hybridgen.generation.attempt import attempt_seed

    env = make_env("square_d2")
    bid = mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_BODY, "peg2")
    moved = []
    for i in (107, 127, 131, 175):  # ablation seeds whose nut used to land on the round peg
        env.reset(attempt_seed(0, i))
        assert env.mj_data.xpos[bid][0] < -5.0
        start = env.object_pose("square_nut")
        for _ in range(10):
            env.step(env.target_to_action(env.eef_pose(), -1.0))
        end = env.object_pose("square_nut")
        moved.append((np.linalg.norm(end[:2, 3] - start[:2, 3]), G.rotation_angle(end[:3, :3], start[:3, :3])))
    assert max(m[0] for m in moved) < 1e-3 and max(m[1] for m in moved) < np.radians(1.0)
    xml = env.model_xml()
    env.close()
    assert 'name="peg2" pos="-10' in xml  # replays rebuild the same scene
    d0 = make_env("square_d0")
    assert abs(d0.mj_data.xpos[mujoco.mj_name2id(d0.mj_model, mujoco.mjtObj.mjOBJ_BODY, "peg2")][0]) < 1.0  # D0 keeps it
    d0.close()


def test_peg_pose_lives_in_model_xml(env):
    env.reset(3)
    peg = env.object_pose("square_peg")[:3, 3]
    xml = env.model_xml()
    assert f"{peg[0]:.4g}"[:5] in xml
    state = env.get_state()
    env.reset(4)
    env.set_state(state)
    np.testing.assert_allclose(env.object_pose("square_peg")[:3, 3], peg, atol=1e-7)


def test_target_action_round_trip(env):
    env.reset(0)
    cur = env.eef_pose()
    target = G.make_pose(cur[:3, 3] + [0.01, -0.02, 0.015], G.axisangle_to_mat([0.05, -0.1, 0.2]) @ cur[:3, :3])
    a = env.target_to_action(target, 1.0)
    assert a[-1] == 1.0 and np.all(np.abs(a[:6]) <= 1)
    back = env.action_to_target(a)
    assert np.linalg.norm(back[:3, 3] - target[:3, 3]) < 1e-9
    assert G.rotation_angle(back[:3, :3], target[:3, :3]) < 1e-9
    far = G.make_pose(cur[:3, 3] + [1.0, 0, 0], cur[:3, :3])
    assert env.target_to_action(far, -1)[0] == 1.0


def test_delta_action_moves_grip_site_toward_target(env):
    env.reset(0)
    start = env.eef_pose()
    target = G.make_pose(start[:3, 3] + [0.0, 0.0, 0.04], start[:3, :3])
    for _ in range(15):
        env.step(env.target_to_action(target, -1.0))
    assert np.linalg.norm(env.eef_pose()[:3, 3] - target[:3, 3]) < 0.005


def test_full_state_restore_makes_stepping_exact(env):
    env.reset(5)
    for _ in range(5):
        env.step(np.array([0.3, 0, 0, 0, 0, 0, -1]))
    snap = env.get_state()
    actions = [np.array([0.2, -0.1, 0.1, 0, 0, 0.1, -1])] * 20
    for a in actions:
        env.step(a)
    first = env.get_state().flat
    env.set_state(snap)
    for a in actions:
        env.step(a)
    assert np.abs(env.get_state().flat - first).max() < 1e-6


def test_render_rgb_depth_segmentation(env):
    env.reset(0)
    f = env.render("agentview", 64, 80, depth=True, segmentation=True)
    assert f.rgb.shape == (64, 80, 3) and f.rgb.dtype == np.uint8
    assert f.depth.shape == (64, 80) and 0.3 < float(np.median(f.depth)) < 3.0
    nut_body = env.body_id("square_nut")
    assert (f.seg == nut_body).sum() > 0
    # right way up: the table (bottom of the image) is nearer than the far wall (top)
    assert f.depth[-5:].mean() < f.depth[:5].mean()
    eye = env.render("eye_in_hand", 32, 32)
    assert eye.rgb.shape == (32, 32, 3)


def test_camera_projects_nut_onto_its_pixels(env):
    env.reset(0)
    h, w = 96, 96
    f = env.render("agentview", h, w, segmentation=True)
    cam = env.camera("agentview", h, w)
    p = env.object_pose("square_nut")[:3, 3]
    pc = G.pose_inv(cam.cam_to_world) @ np.append(p, 1.0)
    u, v = (cam.K @ (pc[:3] / pc[2]))[:2]
    vs, us = np.nonzero(f.seg == env.body_id("square_nut"))
    assert abs(u - us.mean()) < 3 and abs(v - vs.mean()) < 3


def test_success_false_at_reset_and_signals(env):
    env.reset(0)
    assert not env.is_success()
    assert env.term_signals() == {"grasp": 0}
    obs = env.low_dim_obs()
    assert obs["robot0_eef_pos"].shape == (3,) and obs["object"].ndim == 1
    np.testing.assert_allclose(obs["robot0_eef_pos"], env.eef_pose()[:3, 3], atol=1e-6)


def test_set_object_pose_puts_the_body_there_at_rest(env):
    import mujoco

    env.reset(4)
    env.mj_data.qvel[:] = 1.0
    pose = G.make_pose(np.array([-0.05, 0.1, 0.9]), G.rot_z(0.4))
    env.set_object_pose("square_nut", pose)
    mujoco.mj_kinematics(env.mj_model, env.mj_data)
    assert np.allclose(env.object_pose("square_nut"), pose, atol=1e-9)
    assert np.count_nonzero(env.mj_data.qvel == 0.0) == 6  # the nut's free joint only


def test_scene_queries_the_experts_use_match_the_raw_model(env):
    """The Simulator seam's expert queries read the same numbers the experts once read off robosuite."""
    import mujoco

    from hybridgen.errors import SimError
    from hybridgen.sim import Simulator

    assert isinstance(env, Simulator)
    env.reset(5)
    np.testing.assert_array_equal(env.flat_state(), env.get_state().flat)
    m, d = env.mj_model, env.mj_data
    q7 = d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "robot0_joint7")]]
    assert env.joint_positions().shape == (7,) and env.joint_positions()[-1] == q7
    handle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "SquareNut_handle_site")
    np.testing.assert_array_equal(env.site_pos("square_nut", "handle"), d.site_xpos[handle])
    assert env.table_height() == pytest.approx(0.82)
    with pytest.raises(SimError):
        env.joint_qpos("square_nut", "slide")
    table = make_env("hammer_cleanup_d0")
    table.reset(0)
    np.testing.assert_array_equal(table.site_pos("drawer", "handle"), table.env.site_pos("drawer", "handle"))
    assert table.joint_qpos("drawer", "slide") == table.env.joint_qpos("drawer", "slide")
    assert table.table_height() == float(table.env.table_offset[2])
    table.close()


def test_upgrade_controller_config_leaves_composite_configs_alone():
    from hybridgen.sim import upgrade_controller_config
    from hybridgen.sim.env import controller_config

    cfg = controller_config()
    assert upgrade_controller_config(cfg) is cfg and upgrade_controller_config(None) is None
