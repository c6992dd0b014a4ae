"""Scripted Coffee Preparation expert: mug onto the machine, drawer open, pod into the holder, lid shut.

The mug is taken round its body from above, fingers across it (the handle between them
stays out of the way) and set down on the drip plate turned so the hand's long axis runs
along the machine's front, clear of the pedestal and the open lid (leaning back, as in Coffee).
The drawer is hooked open as in the cleanup tasks; the pod is picked from the drawer with the
hand's long axis along the drawer's width, then Coffee's insertion and lid sweep finish the task.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from .. import geometry as G
from ..sim.interface import Simulator
from ..sim.objects.dims import COFFEE
from .cleanup_expert import open_drawer
from .expert import Phase
from .fine_expert import insert_pod_close_lid
from .pick_place import carry_and_seat, nearest_yaw, wrap, yaw_of
from .square_expert import _down_rotation


def _down_nearest(axis: np.ndarray, eef: np.ndarray) -> np.ndarray:
    """Hand pointing down, fingers closing along +-``axis``, whichever turns the wrist less."""
    yaw = yaw_of(eef[:3, 0])
    sign = 1.0 if abs(wrap(yaw_of(axis) - yaw)) <= abs(wrap(yaw_of(-axis) - yaw)) else -1.0
    return _down_rotation(sign * np.asarray(axis, dtype=float))


def _mug_grasp_rot(e: Simulator, max_tilt: float) -> np.ndarray:
    """Fingers across the mug (its y); the farther the mug, the more the hand leans out to reach it.

    A Panda pointing straight down runs into its elbow limit about 0.76 m from its base;
    leaning the approach away from the robot (about the finger axis, so the fingers still
    close level) pulls the wrist back by ~10 cm * sin(tilt). It leans toward the handle's
    side of the mug when that faces away, else less, as the low edge of the hand then
    passes over the handle.
    """
    mug = e.object_pose("mug")
    mx, my = mug[:3, 0], mug[:3, 1]
    out = mug[:3, 3] - e.robot_base_pose()[:3, 3]
    out[2] = 0.0
    dist = float(np.linalg.norm(out))
    side = 1.0 if mx @ out >= 0 else -1.0
    tilt = max_tilt * float(np.clip((dist - 0.64) / 0.1, 0.0, 1.0))
    if side < 0:
        tilt = min(tilt, np.deg2rad(12))
    z = np.array([0.0, 0.0, -np.cos(tilt)]) + side * np.sin(tilt) * mx
    x = _down_nearest(my, e.eef_pose())[:3, 0]
    return np.stack([x, np.cross(z, x), z], axis=1)


def pick_mug(rng: np.random.Generator, state: dict) -> Iterator[Phase]:
    """Above the mug, down round its upper body (fingers along the mug's y, across the handle), close."""
    grasp_dz = rng.uniform(0.047, 0.053)  # grip site above the mug's bottom; the rim is at 0.07
    above = grasp_dz + rng.uniform(0.06, 0.10)
    max_tilt = np.deg2rad(rng.uniform(22, 28))

    def at(dz: float):
        def goal(e: Simulator) -> np.ndarray:
            if "mug_rot" not in state:
                state["mug_rot"] = _mug_grasp_rot(e, max_tilt)
            return G.make_pose(e.object_pose("mug")[:3, 3] + [0, 0, dz], state["mug_rot"])

        return goal

    yield Phase("approach_mug", at(above), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend_mug", at(grasp_dz), -1.0, pos_tol=0.003, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close_mug", at(grasp_dz), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)


def _mug_seat(e: Simulator) -> tuple[np.ndarray, float]:
    """Mug origin on the plate's site; its y (the finger axis) along the machine's x, the handle in or out."""
    machine = e.object_pose("coffee_machine")
    yaw = nearest_yaw(yaw_of(e.object_pose("mug")[:3, 0]), yaw_of(machine[:3, 1]), np.pi)
    return e.site_pos("coffee_machine", "mug_area"), yaw


def pick_pod(rng: np.random.Generator, state: dict) -> Iterator[Phase]:
    """Above the pod in the open drawer, down, close; the hand's long axis along the drawer's width."""
    above = rng.uniform(0.10, 0.13)  # fingertips come over the drawer's front panel, not through it
    grasp_dz = rng.uniform(0.004, 0.009)  # grip site above the pod centre: fingers on its top half

    def at(dz: float):
        def goal(e: Simulator) -> np.ndarray:
            if "pod_rot" not in state:
                state["pod_rot"] = _down_nearest(e.object_pose("drawer")[:3, 0], e.eef_pose())
            return G.make_pose(e.object_pose("coffee_pod")[:3, 3] + [0, 0, dz], state["pod_rot"])

        return goal

    yield Phase("approach_pod", at(above), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("descend_pod", at(grasp_dz), -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase("close_pod", at(grasp_dz), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)


def coffee_prep_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    table_z = env.table_height()
    state: dict = {}
    yield from pick_mug(rng, state)
    yield from carry_and_seat("mug", rng, _mug_seat, release_above=rng.uniform(0.003, 0.007), lift_z=table_z + rng.uniform(0.11, 0.14),
                              state=state)
    yield from open_drawer(rng, state)
    yield from pick_pod(rng, state)
    carry_h, drop_depth = rng.uniform(0.05, 0.08), rng.uniform(0.010, 0.016)
    push_r = rng.uniform(0.70, 0.85) * 2 * COFFEE.lid_half[1]
    yield from insert_pod_close_lid(rng, state, carry_h, drop_depth, push_r)
