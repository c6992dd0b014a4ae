"""Replannable Square segments in sampled scenes, for tests and ``bench/planner.py``.

Until source demos exist, two segments per scene stand in for the replannable parts of a
Square demo: *approach* (home -> 8 cm above the nut handle, gripper open) and *transport*
(nut grasped and lifted 3 cm -> nut 4 cm above the square peg, a "keep the nut level" path
constraint written in ReKep's format). The grasp is set kinematically (arm by IK, nut placed
rigidly in the closed gripper), so no physics runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .. import geometry as G
from .kinematics import PandaIK, joint_positions
from .scene import PlanningScene

DOWN = np.array([0.0, 0.0, -1.0])


def stage2_path_constraint1(end_effector, keypoints):
    """The nut stays level: the normal of its plane (keypoints 0, 1, 2) is vertical (sine of the tilt)."""
    n = np.cross(keypoints[1] - keypoints[0], keypoints[2] - keypoints[0])
    n = n / np.linalg.norm(n)
    return np.linalg.norm(np.cross(n, np.array([0.0, 0.0, 1.0])))


@dataclass
class Segment:
    name: str
    start: np.ndarray
    goal: np.ndarray
    scene: PlanningScene
    constraints: list
    keypoints: np.ndarray | None
    held: list[int]
    gripper: float


def make_square_env():
    """A robosuite NutAssemblySquare env with the Panda and the BASIC (OSC_POSE) controller, no rendering."""
    import logging

    import robosuite

    for name in ("robosuite_logs", "robosuite"):
        logging.getLogger(name).setLevel(logging.ERROR)
    return robosuite.make(
        "NutAssemblySquare", robots="Panda",
        controller_configs=robosuite.load_composite_controller_config(controller="BASIC", robot="Panda"),
        has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False,
    )


def _grasp_rot(nut_rot: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Gripper pointing down, site x across the handle (along nut y); of the two signs the one nearer ``current``."""
    cands = []
    for sign in (1.0, -1.0):
        x = sign * nut_rot[:, 1].copy()
        x[2] = 0.0
        x /= np.linalg.norm(x)
        cands.append(np.stack([x, np.cross(DOWN, x), DOWN], axis=1))
    return min(cands, key=lambda r: G.rotation_angle(r, current))


def _set_arm(model, data, q: np.ndarray) -> None:
    for i in range(7):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot0_joint{i + 1}")
        data.qpos[model.jnt_qposadr[jid]] = q[i]


def _set_free(model, data, joint: str, pose: np.ndarray) -> None:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    adr = model.jnt_qposadr[jid]
    data.qpos[adr : adr + 3] = pose[:3, 3]
    data.qpos[adr + 3 : adr + 7] = G.mat_to_quat_wxyz(pose[:3, :3])


def square_segments(env, seed: int) -> list[Segment]:
    """Reset to a seeded scene and build its approach and transport segments."""
    env.reset()
    m, d = env.sim.model._model, env.sim.data._data
    # robosuite's placement sampler has its own unseeded RNG: place the nut from ours (Square's D0 ranges)
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.115, 0.11], [-0.11, 0.225])
    nut_z = float(d.xpos[env.obj_body_id["SquareNut"]][2])
    _set_free(m, d, env.nuts[env.nut_id].joints[0], G.make_pose(np.array([*xy, nut_z]), G.rot_z(rng.uniform(0, 2 * np.pi))))
    mujoco.mj_kinematics(m, d)
    nut_bid = env.obj_body_id["SquareNut"]
    nut = G.make_pose(d.xpos[nut_bid], G.quat_wxyz_to_mat(d.xquat[nut_bid]))
    hid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, env.nuts[env.nut_id].important_sites["handle"])
    handle = d.site_xpos[hid].copy()
    peg = d.xpos[env.peg1_body_id].copy()
    table_z = float(env.table_offset[2])
    site = "gripper0_right_grip_site"
    home = PlanningScene.from_mujoco(m, d, ee_site=site, exclude_geoms=())
    rot = _grasp_rot(nut[:3, :3], home.ee_pose[:3, :3])
    pre = G.make_pose(handle + [0, 0, 0.08], rot)
    segs = [Segment("approach", home.ee_pose, pre, home, [], None, [], -1.0)]

    # grasped: EE at the handle, nut rigid in the hand, lifted 3 cm above the table
    ee_nut = G.pose_inv(G.make_pose(handle, rot)) @ nut
    lift = table_z + 0.03 - nut[2, 3] + 0.01
    grasp = G.make_pose(handle + [0, 0, max(lift, 0.0) + 0.0], rot)
    ik = PandaIK.from_mujoco(m, d)
    q = ik.solve(grasp, joint_positions(m, d), samples=36, interval_deg=360.0)
    goal = None
    if q is not None:
        _set_arm(m, d, q)
        _set_free(m, d, env.nuts[env.nut_id].joints[0], grasp @ ee_nut)
        for name, val in (("gripper0_right_finger_joint1", 0.02), ("gripper0_right_finger_joint2", -0.02)):
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = val
        mujoco.mj_kinematics(m, d)
        held = PlanningScene.from_mujoco(m, d, ee_site=site, held_bodies=[m.body(nut_bid).name])
        nut_now = grasp @ ee_nut
        yaw = np.arctan2(nut_now[1, 0], nut_now[0, 0])
        base = np.round(yaw / (np.pi / 2)) * (np.pi / 2)  # the peg is axis-aligned: any quarter turn fits
        goal = None
        for dyaw in sorted((base + k * np.pi / 2 - yaw for k in (-1, 0, 1, 2)), key=abs):
            nut_goal = G.make_pose(peg + [0, 0, 0.1 + 0.04 + 0.01], G.rot_z(dyaw) @ nut_now[:3, :3])
            cand = nut_goal @ G.pose_inv(ee_nut)
            if ik.solve(cand, q, samples=36, interval_deg=360.0) is not None:
                goal = cand
                break
    if q is not None and goal is not None:
        kp = (nut_now @ np.array([[0, 0, 0, 1], [0.03, 0, 0, 1], [0, 0.03, 0, 1.0]]).T).T[:, :3]
        segs.append(Segment("transport", held.ee_pose, goal, held, [stage2_path_constraint1], kp, [0, 1, 2], 1.0))
    return segs
