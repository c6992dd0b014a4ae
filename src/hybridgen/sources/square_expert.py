"""Scripted nut expert (Square, NutAssembly): grasp the handle across its width, carry, turn, drop on peg."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from .. import geometry as G
from ..sim.interface import Simulator
from .expert import Phase

_DOWN = np.array([0.0, 0.0, -1.0])


def _handle_pos(env: Simulator, nut: str = "square_nut") -> np.ndarray:
    """World position of a nut's handle site (``nut``: logical name in the task spec)."""
    return env.site_pos(nut, "handle")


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


# Wrist (joint 7) bookkeeping for multi-pick tasks: with the hand pointing down, a yaw turn
# of the hand by d moves joint 7 by about -1.3 d (measured); near its +-2.9 rad limit the OSC
# can no longer turn the hand and the arm drifts.
_WRIST_PER_YAW = -1.3
_WRIST_SAFE = 2.4


def _wrist_angle(env: Simulator) -> float:
    return float(env.joint_positions()[-1])


def _wrist_penalty(wrist: float, turn: float) -> float:
    return 10.0 if abs(wrist + _WRIST_PER_YAW * turn) > _WRIST_SAFE else 0.0


def _yaw(rot: np.ndarray) -> float:
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def _wrapped(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _safe_grasp_rotation(nut: np.ndarray, current: np.ndarray, wrist: float) -> np.ndarray:
    """Of the two grasps across the handle, the smaller hand turn that keeps the wrist in range."""
    opts = [_down_rotation(sign * nut[:3, 1]) for sign in (1.0, -1.0)]

    def cost(rot: np.ndarray) -> float:
        turn = _wrapped(_yaw(rot) - _yaw(current[:3, :3]))
        return abs(turn) + _wrist_penalty(wrist, turn)

    return min(opts, key=cost)


def _down_rotation(finger_axis: np.ndarray) -> np.ndarray:
    x = finger_axis.copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(_DOWN, x), _DOWN], axis=1)


def _peg_yaw_goal(nut: np.ndarray, peg: np.ndarray, step: float = np.pi / 2, wrist: float | None = None) -> float:
    """Nut yaw that lines its hole up with the peg (a multiple of ``step`` from the peg's).

    Of the candidates, prefer a small turn and the handle (nut +x) pointing back toward the
    robot, as an operator would, which keeps the hand inside the Panda's reach.
    ``wrist`` (joint 7 now) makes the choice careful, for tasks that go on after this nut:
    the handle toward the robot whenever the wrist's range allows the turn, never away. At
    the pegs' distance a hand beside or past the peg leaves the arm at full reach, where the
    elbow can fold onto its joint limit and the OSC cannot pull the hand back (measured).
    """
    nut_yaw = _yaw(nut)
    peg_yaw = _yaw(peg)
    k0 = np.round((nut_yaw - peg_yaw) / step)
    span = 1 if wrist is None else int(np.ceil(np.pi / step))
    cands = [peg_yaw + (k0 + d) * step for d in range(-span, span + 1)]

    def cost(y: float) -> float:
        c = abs(y - nut_yaw) + 0.6 * np.cos(y)
        if wrist is not None:
            c += 1.4 * np.cos(y) + (10.0 if np.cos(y) > 0.1 else 0.0) + _wrist_penalty(wrist, y - nut_yaw)
        return c

    return float(min(cands, key=cost))


def square_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    """Square: the square nut onto the square peg (its hole fits every quarter turn)."""
    return nut_phases(env, rng, "square_nut", "square_peg")


def nut_phases(
    env: Simulator, rng: np.random.Generator, nut: str, peg: str, yaw_step: float = np.pi / 2, last: bool = True,
    careful: bool = False,
) -> Iterator[Phase]:
    """One nut onto one peg, with per-demo variation: approach height, via point, lift height, speed.

    ``yaw_step``: the hole's symmetry. ``last=False``: another pick follows, so the hand
    backs off toward the robot instead of waiting for task success. ``careful``: grasp and
    turn choices that keep the arm inside its joint limits for what follows (multi-pick tasks).
    """
    approach_h = rng.uniform(0.05, 0.12)
    grasp_dz = rng.uniform(-0.004, 0.004)
    lift_z = rng.uniform(1.0, 1.07)
    via = rng.uniform([-0.06, -0.06, 0.0], [0.06, 0.06, 0.06])
    hover_h = rng.uniform(0.06, 0.10)

    state: dict = {}

    def wrist(e: Simulator) -> float | None:
        return _wrist_angle(e) if careful else None

    def above_handle(e: Simulator) -> np.ndarray:
        if "grasp_rot" not in state:
            pose, eef = e.object_pose(nut), e.eef_pose()
            if careful:
                state["grasp_rot"] = _safe_grasp_rotation(pose, eef, _wrist_angle(e))
            else:
                state["grasp_rot"] = _grasp_rotation(pose, eef)
        rot = state["grasp_rot"]
        return G.make_pose(_handle_pos(e, nut) + [0, 0, approach_h], rot)

    def at_handle(e: Simulator) -> np.ndarray:
        return G.make_pose(_handle_pos(e, nut) + [0, 0, grasp_dz], state["grasp_rot"])

    yield Phase("approach", above_handle, -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend", at_handle, -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close", at_handle, 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 15)), max_steps=20, noise_scale=0.2)

    def eef_for_nut(e: Simulator, nut_goal: np.ndarray) -> np.ndarray:
        # closed loop: the nut's pose in the hand is measured live, so slip is corrected
        nut_in_eef = G.pose_inv(e.eef_pose()) @ e.object_pose(nut)
        return nut_goal @ G.pose_inv(nut_in_eef)

    def lifted(e: Simulator) -> np.ndarray:
        eef = e.eef_pose()
        start = state.setdefault("lift_from", eef.copy())
        return G.make_pose(np.array([start[0, 3], start[1, 3], lift_z]), start[:3, :3])

    def nut_over_peg(height: float, extra=np.zeros(3)):
        def goal(e: Simulator) -> np.ndarray:
            peg_pose = e.object_pose(peg)
            yaw = state.setdefault("nut_yaw", _peg_yaw_goal(e.object_pose(nut), peg_pose, yaw_step, wrist(e)))
            pos = np.array([peg_pose[0, 3], peg_pose[1, 3], height]) + extra
            return eef_for_nut(e, G.make_pose(pos, G.rot_z(yaw)))

        return goal

    def via_goal(e: Simulator) -> np.ndarray:
        nut_pose, peg_pose = e.object_pose(nut), e.object_pose(peg)
        yaw = state.setdefault("nut_yaw", _peg_yaw_goal(nut_pose, peg_pose, yaw_step, wrist(e)))
        mid = state.setdefault("via", 0.5 * (nut_pose[:3, 3] + peg_pose[:3, 3]))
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
        until=lambda e: e.object_pose(nut)[2, 3] < 0.845,
        max_steps=80,
        servo=True,
    )
    yield Phase("release", lambda e: e.eef_pose(), -1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(6, 10)), max_steps=12)

    def retreat(e: Simulator) -> np.ndarray:
        start = state.setdefault("retreat_from", e.eef_pose())
        return G.make_pose(start[:3, 3] + [0, 0, 0.10], start[:3, :3])

    if last:
        yield Phase("retreat", retreat, -1.0, pos_tol=0.01, rot_tol=0.2, until=lambda e: e.is_success(), max_steps=40)
    else:
        yield from _clear_of_peg(env, rng, state)


def _clear_of_peg(env: Simulator, rng: np.random.Generator, state: dict) -> Iterator[Phase]:
    """Lift the fingers off the nut, then pull back toward the robot with the fingers pitched back.

    At the pegs' distance the arm is near full reach; pulling a hand that points straight
    down back (or up) can fold the Panda's elbow onto its joint limit (joint 4 at -0.07 rad),
    where the OSC can no longer bring it back (measured). Pitching the fingers toward the
    robot while retreating bent the elbow instead.
    """
    rise = float(rng.uniform(0.025, 0.04))
    back = rng.uniform([0.18, -0.03, 0.0], [0.25, 0.03, 0.01])
    pitch = float(rng.uniform(0.25, 0.4))

    def up(e: Simulator) -> np.ndarray:
        start = state.setdefault("retreat_from", e.eef_pose())
        return G.make_pose(start[:3, 3] + [0, 0, rise], start[:3, :3])

    def away(e: Simulator) -> np.ndarray:
        start = state["retreat_from"]
        out = start[:3, 3] - e.robot_base_pose()[:3, 3]
        out[2] = 0.0
        out /= np.linalg.norm(out)
        tilt = G.axisangle_to_mat(pitch * np.cross([0.0, 0.0, 1.0], out))
        pos = start[:3, 3] - back[0] * out + [0, back[1], rise + back[2]]
        return G.make_pose(pos, tilt @ start[:3, :3])

    yield Phase("retreat", up, -1.0, pos_tol=0.008, rot_tol=0.2, max_steps=30)
    yield Phase("back", away, -1.0, pos_tol=0.02, rot_tol=0.1, max_steps=60)
