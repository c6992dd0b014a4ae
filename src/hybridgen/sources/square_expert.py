"""Scripted Square expert: grasp the nut handle across its width, carry, turn, drop on peg."""

from __future__ import annotations

from typing import Iterator

import mujoco
import numpy as np

from .. import geometry as G
from ..sim.env import SimEnv
from .expert import Phase

_DOWN = np.array([0.0, 0.0, -1.0])


def _handle_pos(env: SimEnv) -> np.ndarray:
    e = env.env
    site = e.nuts[e.nut_id].important_sites["handle"]
    sid = mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_SITE, site)
    return np.array(env.mj_data.site_xpos[sid])


def _grasp_rotation(nut: np.ndarray, current: np.ndarray, max_turn: float = np.deg2rad(150)) -> np.ndarray:
    """Gripper pointing down with its finger axis (site x) across the handle (nut y).

    An operator keeps one habitual hand orientation relative to the handle (so the nut
    sits the same way in every demo's hand) and only flips to the symmetric grasp when
    the habitual one would need an awkward wrist turn of more than ``max_turn``.
    """
    habitual = _down_rotation(nut[:3, 1])
    if G.rotation_angle(habitual, current[:3, :3]) <= max_turn:
        return habitual
    best = None
    for sign in (1.0, -1.0):
        rot = _down_rotation(sign * nut[:3, 1])
        ang = G.rotation_angle(rot, current[:3, :3])
        if best is None or ang < best[0]:
            best = (ang, rot)
    return best[1]


def _down_rotation(finger_axis: np.ndarray) -> np.ndarray:
    x = finger_axis.copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(_DOWN, x), _DOWN], axis=1)


def _peg_yaw_goal(nut: np.ndarray, peg: np.ndarray) -> float:
    """Nut yaw that lines its square hole up with the peg (a multiple of pi/2 from the peg's).

    Of the four, prefer a small turn and the handle (nut +x) pointing back toward the
    robot, as an operator would, which keeps the hand inside the Panda's reach.
    """
    nut_yaw = np.arctan2(nut[1, 0], nut[0, 0])
    peg_yaw = np.arctan2(peg[1, 0], peg[0, 0])
    k0 = np.round((nut_yaw - peg_yaw) / (np.pi / 2))
    cands = [peg_yaw + (k0 + d) * np.pi / 2 for d in (-1, 0, 1)]
    return float(min(cands, key=lambda y: abs(y - nut_yaw) + 0.6 * np.cos(y)))


def square_phases(env: SimEnv, rng: np.random.Generator) -> Iterator[Phase]:
    """Phases with per-demo variation: approach height, via point, lift height, descent speed."""
    approach_h = rng.uniform(0.05, 0.12)
    grasp_dz = rng.uniform(-0.004, 0.004)
    lift_z = rng.uniform(1.0, 1.07)
    via = rng.uniform([-0.06, -0.06, 0.0], [0.06, 0.06, 0.06])
    hover_h = rng.uniform(0.06, 0.10)

    state: dict = {}

    def above_handle(e: SimEnv) -> np.ndarray:
        nut = e.object_pose("square_nut")
        rot = state.setdefault("grasp_rot", _grasp_rotation(nut, e.eef_pose()))
        return G.make_pose(_handle_pos(e) + [0, 0, approach_h], rot)

    def at_handle(e: SimEnv) -> np.ndarray:
        return G.make_pose(_handle_pos(e) + [0, 0, grasp_dz], state["grasp_rot"])

    yield Phase("approach", above_handle, -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend", at_handle, -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close", at_handle, 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 15)), max_steps=20, noise_scale=0.2)

    def eef_for_nut(e: SimEnv, nut_goal: np.ndarray) -> np.ndarray:
        # closed loop: the nut's pose in the hand is measured live, so slip is corrected
        nut_in_eef = G.pose_inv(e.eef_pose()) @ e.object_pose("square_nut")
        return nut_goal @ G.pose_inv(nut_in_eef)

    def lifted(e: SimEnv) -> np.ndarray:
        eef = e.eef_pose()
        start = state.setdefault("lift_from", eef.copy())
        return G.make_pose(np.array([start[0, 3], start[1, 3], lift_z]), start[:3, :3])

    def nut_over_peg(height: float, extra=np.zeros(3)):
        def goal(e: SimEnv) -> np.ndarray:
            nut = e.object_pose("square_nut")
            peg = e.object_pose("square_peg")
            yaw = state.setdefault("nut_yaw", _peg_yaw_goal(nut, peg))
            pos = np.array([peg[0, 3], peg[1, 3], height]) + extra
            return eef_for_nut(e, G.make_pose(pos, G.rot_z(yaw)))

        return goal

    def via_goal(e: SimEnv) -> np.ndarray:
        nut = e.object_pose("square_nut")
        peg = e.object_pose("square_peg")
        yaw = state.setdefault("nut_yaw", _peg_yaw_goal(nut, peg))
        mid = state.setdefault("via", 0.5 * (nut[:3, 3] + peg[:3, 3]))
        pos = np.array([mid[0], mid[1], lift_z - 0.03]) + via
        return eef_for_nut(e, G.make_pose(pos, G.rot_z(yaw)))

    peg_top = 0.85 + 0.1  # peg body z + half height
    yield Phase("lift", lifted, 1.0, pos_tol=0.015, rot_tol=0.2)
    yield Phase("transport", via_goal, 1.0, pos_tol=0.03, rot_tol=0.3, servo=True)
    yield Phase("hover", nut_over_peg(peg_top + hover_h), 1.0, pos_tol=0.004, rot_tol=0.03, hold=int(rng.integers(0, 4)), servo=True)
    yield Phase(
        "insert",
        nut_over_peg(0.83),
        1.0,
        speed=float(rng.uniform(0.4, 0.7)),
        until=lambda e: e.object_pose("square_nut")[2, 3] < 0.845,
        max_steps=80,
        servo=True,
    )
    yield Phase("release", lambda e: e.eef_pose(), -1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(6, 10)), max_steps=12)

    def retreat(e: SimEnv) -> np.ndarray:
        start = state.setdefault("retreat_from", e.eef_pose())
        return G.make_pose(start[:3, 3] + [0, 0, 0.10], start[:3, :3])

    yield Phase("retreat", retreat, -1.0, pos_tol=0.01, rot_tol=0.2, until=lambda e: e.is_success(), max_steps=40)
