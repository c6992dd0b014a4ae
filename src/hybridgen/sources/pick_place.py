"""Reusable expert phases: pick an object from above, carry it and seat it on a target.

The carry is closed loop on the held object's measured pose, so the same few phases
serve every pick-and-insert subtask (assembly pieces, objects into drawers).
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from .. import geometry as G
from ..sim.interface import Simulator
from .expert import Phase
from .square_expert import _down_rotation

SeatFn = Callable[[Simulator], tuple[np.ndarray, float]]  # -> (object centre when seated, object yaw)


def yaw_of(v: np.ndarray) -> float:
    return float(np.arctan2(v[1], v[0]))


def wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def nearest_yaw(current: float, target: float, period: float) -> float:
    """The yaw ``target + k * period`` closest to ``current`` (symmetric objects)."""
    return float(target + np.round((current - target) / period) * period)


def down_grasp(obj: np.ndarray, eef: np.ndarray, period: float = np.pi / 2) -> np.ndarray:
    """Gripper pointing down, fingers along an object axis (x rotated by k*period), nearest the wrist."""
    want = nearest_yaw(yaw_of(eef[:3, 0]), yaw_of(obj[:3, 0]), period)
    return _down_rotation(np.array([np.cos(want), np.sin(want), 0.0]))


def eef_for(e: Simulator, obj: str, obj_goal: np.ndarray) -> np.ndarray:
    """Grip-site goal that puts the held object at ``obj_goal`` given its live pose in the hand."""
    return obj_goal @ G.pose_inv(G.pose_inv(e.eef_pose()) @ e.object_pose(obj))


def hold(name: str, gripper: float, steps: int) -> Phase:
    return Phase(name, lambda e: e.eef_pose(), gripper, pos_tol=1.0, rot_tol=1.0, hold=steps, max_steps=steps + 2, noise_scale=0.2)


def rise(state: dict, key: str, dz: float, gripper: float, **kw) -> Phase:
    def goal(e: Simulator) -> np.ndarray:
        start = state.setdefault(key, e.eef_pose())
        return G.make_pose(start[:3, 3] + [0, 0, dz], start[:3, :3])

    return Phase(key, goal, gripper, pos_tol=0.01, rot_tol=0.2, **kw)


def pick(obj: str, rng: np.random.Generator, grasp_dz: float, rot: Callable[[Simulator], np.ndarray] | None = None,
         state: dict | None = None) -> Iterator[Phase]:
    """Approach above ``obj``, descend to ``grasp_dz`` above its origin, close."""
    state = {} if state is None else state
    approach_h = rng.uniform(0.05, 0.10)
    key = f"rot_{obj}"

    def at(dz: float):
        def goal(e: Simulator) -> np.ndarray:
            if key not in state:
                state[key] = rot(e) if rot is not None else down_grasp(e.object_pose(obj), e.eef_pose())
            return G.make_pose(e.object_pose(obj)[:3, 3] + [0, 0, dz], state[key])

        return goal

    yield Phase(f"approach_{obj}", at(approach_h), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase(f"descend_{obj}", at(grasp_dz), -1.0, pos_tol=0.002, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase(f"close_{obj}", at(grasp_dz), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)


def carry_and_seat(obj: str, rng: np.random.Generator, seat: SeatFn, release_above: float, lift_z: float,
                   state: dict | None = None) -> Iterator[Phase]:
    """Lift to ``lift_z``, carry over the seat, lower until ``release_above`` over it, let go, rise."""
    state = {} if state is None else state
    hover = rng.uniform(0.025, 0.05)
    k = f"seat_{obj}"

    def obj_at(dz: float):
        def goal(e: Simulator) -> np.ndarray:
            pos, yaw = seat(e)
            if k not in state:
                state[k] = yaw
            return eef_for(e, obj, G.make_pose(pos + [0, 0, dz], G.rot_z(state[k])))

        return goal

    def lifted(e: Simulator) -> np.ndarray:
        start = state.setdefault(f"lift_{obj}", e.eef_pose())
        return G.make_pose(np.array([start[0, 3], start[1, 3], lift_z]), start[:3, :3])

    def above(e: Simulator) -> np.ndarray:
        g = obj_at(0.0)(e)
        z = max(lift_z, g[2, 3] + hover)
        return G.make_pose(np.array([g[0, 3], g[1, 3], z]), g[:3, :3])

    yield Phase(f"lift_{obj}", lifted, 1.0, pos_tol=0.015, rot_tol=0.2)
    yield Phase(f"transport_{obj}", above, 1.0, pos_tol=0.01, rot_tol=0.08, servo=True)
    yield Phase(f"hover_{obj}", obj_at(release_above + hover * 0.5), 1.0, pos_tol=0.003, rot_tol=0.03, hold=int(rng.integers(1, 4)),
                servo=True, noise_scale=0.3)
    yield Phase(f"lower_{obj}", obj_at(release_above - 0.004), 1.0, pos_tol=0.002, rot_tol=0.04, speed=0.5, servo=True,
                noise_scale=0.3, max_steps=60, until=lambda e: e.object_pose(obj)[2, 3] < seat(e)[0][2] + release_above)
    yield hold(f"release_{obj}", -1.0, int(rng.integers(6, 10)))
    yield rise(state, f"retract_{obj}", 0.07, -1.0)
