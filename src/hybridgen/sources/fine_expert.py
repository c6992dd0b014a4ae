"""Scripted experts for the fine insertion tasks: Threading (needle through ring) and Coffee.

Both grasp from above with the gripper pointing down and steer the *held object's*
measured pose (closed loop, so slip in the hand is corrected) as an operator watching
the object would.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from .. import geometry as G
from ..sim.interface import Simulator
from ..sim.objects.dims import COFFEE, NEEDLE, POD
from .cleanup_expert import _FINGER_HALF
from .expert import Phase
from .pick_place import eef_for as _eef_for
from .pick_place import hold as _hold
from .pick_place import rise as _rise
from .pick_place import wrap as _wrap
from .pick_place import yaw_of as _yaw
from .square_expert import _down_rotation


# --------------------------------------------------------------------------- threading
def _ring(e: Simulator) -> tuple[np.ndarray, np.ndarray]:
    """Ring centre and unit axis (tripod body x) in the world."""
    return e.site_pos("tripod", "ring"), e.object_pose("tripod")[:3, 0]


def _threading_plan(e: Simulator) -> dict:
    """Travel direction through the ring and the grasp side that keeps wrist turns small."""
    needle = e.object_pose("needle")
    centre, axis = _ring(e)
    d = axis if (centre - needle[:3, 3]) @ axis > 0 else -axis
    goal_yaw = _yaw(d)
    eef_yaw = _yaw(e.eef_pose()[:3, 0])
    needle_yaw = _yaw(needle[:3, 0])
    best = min(
        (abs(_wrap(needle_yaw + s * np.pi / 2 - eef_yaw)) + abs(_wrap(goal_yaw + s * np.pi / 2 - eef_yaw)), s) for s in (1.0, -1.0)
    )
    return {"d": d, "goal_yaw": goal_yaw, "side": best[1]}


def threading_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    """Approach the handle, grasp, lift, line the rod up with the ring axis, push through."""
    approach_h = rng.uniform(0.05, 0.10)
    grasp_dx = rng.uniform(-0.012, 0.0)
    grasp_dz = rng.uniform(-0.002, 0.003)
    lift_dz = rng.uniform(0.03, 0.06)
    pre = rng.uniform(0.03, 0.05)
    depth = rng.uniform(0.025, 0.035)
    state: dict = {}

    def grasp_pose(e: Simulator, dz: float) -> np.ndarray:
        plan = state.setdefault("plan", _threading_plan(e))
        needle = e.object_pose("needle")
        rot = state.setdefault("grasp_rot", _down_rotation(plan["side"] * needle[:3, 1]))
        return G.make_pose(needle[:3, 3] + grasp_dx * needle[:3, 0] + [0, 0, dz], rot)

    yield Phase("approach", lambda e: grasp_pose(e, approach_h), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend", lambda e: grasp_pose(e, grasp_dz), -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close", lambda e: grasp_pose(e, grasp_dz), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)

    def lifted(e: Simulator) -> np.ndarray:
        start = state.setdefault("lift_from", e.eef_pose())
        centre, _ = _ring(e)
        return G.make_pose(np.array([start[0, 3], start[1, 3], centre[2] + lift_dz]), start[:3, :3])

    def needle_at(offset: float, dz: float = 0.0):
        """Needle goal: rod along the travel direction, tip ``offset`` metres past the ring plane."""

        def goal(e: Simulator) -> np.ndarray:
            d, yaw = state["plan"]["d"], state["plan"]["goal_yaw"]
            centre, _ = _ring(e)
            origin = centre + d * (offset - NEEDLE.rod_end) + [0, 0, dz]
            return _eef_for(e, "needle", G.make_pose(origin, G.rot_z(yaw)))

        return goal

    yield Phase("lift", lifted, 1.0, pos_tol=0.015, rot_tol=0.2)
    yield Phase("transport", needle_at(-pre - 0.04, lift_dz * 0.5), 1.0, pos_tol=0.02, rot_tol=0.15, servo=True)
    yield Phase("align", needle_at(-pre), 1.0, pos_tol=0.003, rot_tol=0.03, hold=int(rng.integers(1, 4)), servo=True, noise_scale=0.4)
    yield Phase("thread", needle_at(depth), 1.0, pos_tol=0.003, rot_tol=0.05, speed=float(rng.uniform(0.4, 0.7)), servo=True,
                noise_scale=0.3, max_steps=100)
    yield _hold("hold", 1.0, int(rng.integers(4, 9)))


# --------------------------------------------------------------------------- coffee
def _machine(e: Simulator) -> np.ndarray:
    return e.object_pose("coffee_machine")


def _lid_tip_target(e: Simulator, theta: float, r: float, h: float) -> np.ndarray:
    """World point on the lid's outer side at angle ``theta``: radius r from the hinge, h off the face."""
    m = _machine(e)
    hinge = np.asarray(COFFEE.hinge)
    c, s = np.cos(theta), np.sin(theta)
    local = hinge + np.array([0.0, r * c - (2 * COFFEE.lid_half[2] + h) * s, r * s + (2 * COFFEE.lid_half[2] + h) * c])
    return m[:3, :3] @ local + m[:3, 3]


_EDGE_PUSH_FROM = 1.62  # rad: above this the lid leans back and the finger pushes its top edge
_EDGE_BELOW = 0.012  # the edge touches the fingers this far above the grip site


def _behind_edge(e: Simulator, theta: float, back: float) -> np.ndarray:
    """Grip site ``back`` behind (machine -y) the lid's outer front corner at angle ``theta``, a little below it."""
    m = _machine(e)
    c, s = np.cos(theta), np.sin(theta)
    r, t = 2 * COFFEE.lid_half[1] + 0.001, 2 * COFFEE.lid_half[2]
    corner = np.asarray(COFFEE.hinge) + np.array([0.0, r * c - t * s, r * s + t * c])
    return m[:3, :3] @ (corner + np.array([0.0, -back, -_EDGE_BELOW])) + m[:3, 3]


def _behind_lid_edge(hand_rot) -> Iterator[Phase]:
    """Down behind the top edge of the lid, open at reset past upright (it leans back over the housing side)."""
    gap = 0.006

    def at(dz: float):
        return lambda e: G.make_pose(_behind_edge(e, COFFEE.lid_open, _FINGER_HALF + gap) + [0, 0, dz], hand_rot(e))

    yield Phase("over_lid", at(0.06), 1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("behind_lid", at(0.0), 1.0, pos_tol=0.004, rot_tol=0.05, speed=0.6, noise_scale=0.4)


def _hinge_hand_rot(e: Simulator, state: dict) -> np.ndarray:
    """Fingers along the hinge axis (machine x), the sign nearer the wrist yaw at first call."""
    if "rot" not in state:
        mx = _machine(e)[:3, 0]
        eef_yaw = _yaw(e.eef_pose()[:3, 0])
        sign = 1.0 if abs(_wrap(_yaw(mx) - eef_yaw)) <= abs(_wrap(_yaw(-mx) - eef_yaw)) else -1.0
        state["rot"] = _down_rotation(sign * mx)
    return state["rot"]


def coffee_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    """Grasp the pod from above, drop it into the holder, then sweep the lid shut from behind."""
    approach_h = rng.uniform(0.05, 0.10)
    grasp_dz = rng.uniform(0.004, 0.009)  # grip site above the pod centre: fingers on its top half
    carry_h = rng.uniform(0.05, 0.08)
    drop_depth = rng.uniform(0.010, 0.016)
    push_r = rng.uniform(0.70, 0.85) * 2 * COFFEE.lid_half[1]
    state: dict = {}

    def at_pod(dz: float):
        return lambda e: G.make_pose(e.object_pose("coffee_pod")[:3, 3] + [0, 0, dz], _hinge_hand_rot(e, state))

    yield Phase("approach", at_pod(approach_h), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend", at_pod(grasp_dz), -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close", at_pod(grasp_dz), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)
    yield from insert_pod_close_lid(rng, state, carry_h, drop_depth, push_r)


def insert_pod_close_lid(rng: np.random.Generator, state: dict, carry_h: float, drop_depth: float, push_r: float) -> Iterator[Phase]:
    """With the pod in the hand: lift, carry over the holder, lower it in, let go, sweep the lid shut.

    Shared by Coffee and Coffee Preparation; the hand turns to fingers-along-the-hinge on the way.
    The lid stands open past ``_EDGE_PUSH_FROM`` (MimicGen's 2 pi / 3), leaning back over where a
    finger would push its face, so the sweep starts at its top edge and goes on to its face.
    """

    def hand_rot(e: Simulator) -> np.ndarray:
        return _hinge_hand_rot(e, state)

    holder_top = COFFEE.rim_z + POD.half_height

    def pod_over_holder(z_above_rim: float):
        def goal(e: Simulator) -> np.ndarray:
            m = _machine(e)
            pos = m[:3, :3] @ [0.0, COFFEE.holder_y, holder_top + z_above_rim] + m[:3, 3]
            return _eef_for(e, "coffee_pod", G.make_pose(pos, m[:3, :3]))

        return goal

    def lifted(e: Simulator) -> np.ndarray:
        start = state.setdefault("lift_from", e.eef_pose())
        z = _machine(e)[2, 3] + holder_top + carry_h + 0.02
        return G.make_pose(np.array([start[0, 3], start[1, 3], z]), start[:3, :3])

    def pod_goal_rot_free(z_above_rim: float):
        # only the position matters for a cylinder: keep the hand's rotation, move the pod
        def goal(e: Simulator) -> np.ndarray:
            g = pod_over_holder(z_above_rim)(e)
            return G.make_pose(g[:3, 3], hand_rot(e))

        return goal

    yield Phase("lift", lifted, 1.0, pos_tol=0.015, rot_tol=0.2)
    yield Phase("transport", pod_goal_rot_free(carry_h), 1.0, pos_tol=0.01, rot_tol=0.1, servo=True)
    yield Phase("hover", pod_goal_rot_free(0.012), 1.0, pos_tol=0.002, rot_tol=0.03, hold=int(rng.integers(1, 4)), servo=True, noise_scale=0.3)
    yield Phase("lower", pod_goal_rot_free(-drop_depth), 1.0, pos_tol=0.002, rot_tol=0.05, speed=0.5, servo=True, noise_scale=0.3, max_steps=60)
    yield _hold("release", -1.0, int(rng.integers(6, 10)))
    yield _rise(state, "retract", 0.06, -1.0)

    yield from _behind_lid_edge(hand_rot)

    def sweep(e: Simulator) -> np.ndarray:
        # the hand leads the lid by a fixed angle: it follows the lid down as it gives way
        angle = e.joint_qpos("coffee_machine", "lid_hinge")
        if angle > _EDGE_PUSH_FROM:  # leaning back: only the top edge faces a finger coming from behind
            return G.make_pose(_behind_edge(e, angle - 0.3, _FINGER_HALF - 0.002), hand_rot(e))
        theta = max(angle - 0.35, -0.15)
        return G.make_pose(_lid_tip_target(e, theta, push_r, 0.004), hand_rot(e))

    yield Phase("close_lid", sweep, 1.0, pos_tol=0.004, rot_tol=0.08, until=lambda e: e.is_success(), max_steps=120, noise_scale=0.5)
    yield _rise(state, "leave", 0.05, 1.0, max_steps=30)
