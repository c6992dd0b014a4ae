"""frankik in robosuite's frames: FK and IK checked against MuJoCo's grip site within 1 mm."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hybridgen import geometry as G

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def env():
    from hybridgen.sim import make_env

    e = make_env("square_d0")
    e.reset(0)
    yield e
    e.close()


def _site_pose(m, d) -> np.ndarray:
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "gripper0_right_grip_site")
    return G.make_pose(d.site_xpos[sid], d.site_xmat[sid].reshape(3, 3))


def _set_q(m, d, q) -> None:
    for i in range(7):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"robot0_joint{i + 1}")
        d.qpos[m.jnt_qposadr[jid]] = q[i]
    mujoco.mj_kinematics(m, d)


def test_fk_and_ik_match_mujoco(env):
    from hybridgen.planning import PandaIK

    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.mj_data.qpos
    mujoco.mj_kinematics(m, d)
    ik = PandaIK.from_mujoco(m, d)
    rng = np.random.default_rng(0)
    pos_err, rot_err, solved = [], [], 0
    for _ in range(30):
        q = rng.uniform(ik.q_min + 0.1, ik.q_max - 0.1)
        _set_q(m, d, q)
        site = _site_pose(m, d)
        fk = ik.fk(q)
        pos_err.append(np.linalg.norm(fk[:3, 3] - site[:3, 3]))
        rot_err.append(G.rotation_angle(fk[:3, :3], site[:3, :3]))
        q_ik = ik.solve(site, q + rng.normal(0, 0.05, 7))
        if q_ik is not None:
            _set_q(m, d, q_ik)
            assert np.linalg.norm(_site_pose(m, d)[:3, 3] - site[:3, 3]) < 1e-3
            solved += 1
    assert max(pos_err) < 1e-3 and np.degrees(max(rot_err)) < 0.1
    assert solved >= 27


def test_default_site_offset_matches_the_measured_one(env):
    from hybridgen.planning import PandaIK

    measured = PandaIK.from_mujoco(env.mj_model, env.mj_data).site
    default = PandaIK().site
    assert np.abs(measured[:3, 3] - default[:3, 3]).max() < 1e-3
    assert G.rotation_angle(measured[:3, :3], default[:3, :3]) < np.radians(0.1)


def test_square_transport_segment(env):
    from hybridgen.planning import PathPlanner
    from bench.planner_fixtures import square_segments

    segs = {s.name: s for s in square_segments(env, 1)}
    s = segs["transport"]
    res = PathPlanner().plan(s.start, s.goal, s.scene, constraints=s.constraints, keypoints=s.keypoints,
                             held_keypoints=s.held, gripper=s.gripper)
    assert res.success, res.reason
    assert res.max_constraint_cost <= 0.01 and res.min_clearance_interior >= 0.0
    assert res.ik_feasible and np.all(res.gripper == 1.0)


STRETCHED = [  # arm poses reached in a square_d0 source demo at the far peg (joint 2 near its 1.76 limit)
    [0.1, 1.345, 0.054, -0.526, -0.049, 1.969, 0.907],
    [0.105, 1.58, 0.044, -0.439, -0.053, 2.377, 0.914],
    [0.156, 1.704, -0.261, -0.445, -0.004, 3.046, 1.066],
]


def _ik(env):
    from hybridgen.planning import PandaIK

    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.mj_data.qpos
    mujoco.mj_kinematics(m, d)
    return PandaIK.from_mujoco(m, d)


def test_dense_scan_finds_stretched_poses_the_sampled_solve_misses(env):
    ik = _ik(env)
    missed = 0
    for q in map(np.array, STRETCHED):
        pose = ik.fk(q)
        missed += ik.solve(pose, samples=36, interval_deg=360.0) is None
        q_d = ik.solve(pose, samples=36, interval_deg=360.0, dense_deg=1.0)
        assert q_d is not None
        assert np.abs(ik.fk(q_d)[:3, 3] - pose[:3, 3]).max() < 1e-6
        assert G.rotation_angle(ik.fk(q_d)[:3, :3], pose[:3, :3]) < 1e-6
        assert np.all(q_d >= ik.q_min) and np.all(q_d <= ik.q_max)
    assert missed >= 2  # the narrow q7 window the dense scan exists for


def test_reachable_toward_keeps_reachable_goals_and_pulls_back_the_rest(env):
    ik = _ik(env)
    q0 = np.array(STRETCHED[0])
    anchor = ik.fk(np.array([0.0, 0.6, 0.0, -2.0, 0.0, 2.6, 0.785]))
    reach, frac = ik.reachable_toward(anchor, anchor, q0)
    assert frac == 1.0 and np.allclose(reach, anchor)
    far = anchor.copy()
    far[:3, 3] += np.array([0.6, 0.0, 0.0])  # 60 cm further out: beyond the arm
    assert ik.solve(far, q0, samples=36, interval_deg=360.0, dense_deg=1.0) is None
    pulled, frac = ik.reachable_toward(far, anchor, q0)
    assert 0.0 < frac < 1.0
    assert ik.solve(pulled, q0, samples=36, interval_deg=360.0, dense_deg=1.0) is not None
    expect = anchor[:3, 3] + frac * (far[:3, 3] - anchor[:3, 3])  # on the way from anchor, orientation kept
    assert np.linalg.norm(pulled[:3, 3] - expect) < 1e-9
    assert G.rotation_angle(pulled[:3, :3], anchor[:3, :3]) < 1e-9
    # bisection: a pose 2/256 of the way further is unreachable (to the 1/256 resolution of 8 halvings)
    nudged = anchor.copy()
    nudged[:3, 3] = anchor[:3, 3] + min(1.0, frac + 2 / 256) * (far[:3, 3] - anchor[:3, 3])
    assert ik.solve(nudged, q0, samples=36, interval_deg=360.0, dense_deg=1.0) is None
