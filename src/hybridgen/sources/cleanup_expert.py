"""Scripted Hammer/Mug Cleanup expert: pull the drawer open, put the object in, push it shut.

The hand points down throughout. The drawer handle is worked like a hook: closed fingers
(thin across the bar, the hand's long axis along the bar) drop into the gap behind the bar
to pull, and push on its front to close, so the wide hand stays above the cabinet. The
object is carried over the open part of the drawer, turned so the hand's long axis runs
along the drawer's width (clear of its front panel and the cabinet), and let go just above
the floor. Goals follow the live drawer, so a drawer that moved is followed.
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from .. import geometry as G
from ..sim.interface import Simulator
from ..sim.objects.cabinet import SLIDE
from ..sim.objects.dims import CABINET as C
from ..sim.objects.dims import HAMMER, MUG
from .expert import Phase
from .pick_place import carry_and_seat, hold, wrap, yaw_of

_DOWN = np.array([0.0, 0.0, -1.0])
_FINGER_HALF = 0.011  # closed fingers' half thickness across the hand's long axis
_HOOK = C.handle_radius + (C.handle_standoff - C.handle_radius) / 2  # bar axis to the gap centre


def _down(closing_axis: np.ndarray) -> np.ndarray:
    """Hand pointing down with the fingers closing along ``closing_axis`` (grip-site x)."""
    x = np.array([closing_axis[0], closing_axis[1], 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(_DOWN, x), _DOWN], axis=1)


def _wrist(e: Simulator) -> float:
    """Panda joint 7 (the hand's turn about its pointing axis), range +-2.9 rad."""
    m = e.mj_model
    return float(e.mj_data.qpos[m.jnt_qposadr[m.joint("robot0_joint7").id]])


def _turn_cost(e: Simulator, turn: float) -> float:
    """Cost of turning the down-pointing hand by ``turn`` (rad, about world z).

    Joint 7 turns the hand about its downward axis, so the wrist moves by about -turn;
    an operator picks the turn that is short and leaves the wrist room for the next one.
    """
    q7 = _wrist(e) - turn
    return abs(turn) + 0.3 * abs(q7) + (10.0 if abs(q7) > 2.6 else 0.0)


def _nearest_down(axis: np.ndarray, eef: np.ndarray, e: Simulator) -> np.ndarray:
    """Of the two hands closing along +-``axis``, the shorter turn that keeps the wrist in range."""
    yaw = yaw_of(eef[:3, 0])
    sign = min((1.0, -1.0), key=lambda s: _turn_cost(e, wrap(yaw_of(s * axis) - yaw)))
    return _down(sign * axis)


def _cab(e: Simulator) -> np.ndarray:
    return e.object_pose("drawer")


def _opening(e: Simulator) -> float:
    return e.joint_qpos("drawer", SLIDE)


def _open_dir(e: Simulator) -> np.ndarray:
    """Unit direction the drawer slides out (cabinet -y)."""
    return -_cab(e)[:3, 1]


def _bar_at(e: Simulator, s: float) -> np.ndarray:
    """World position of the handle bar's centre with the drawer ``s`` metres open."""
    return e.site_pos("drawer", "handle") + _open_dir(e) * (s - _opening(e))


def _exposed_centre(e: Simulator) -> np.ndarray:
    """Centre of the part of the drawer's floor that is out of the cabinet (world)."""
    cab = _cab(e)
    centre = e.site_pos("drawer", "interior")
    y = float((centre - cab[:3, 3]) @ cab[:3, 1])  # interior centre along the cabinet's y
    hy = C.interior_half[1]
    back = min(y + hy, -C.half[1] - 0.005)
    return centre + cab[:3, 1] * ((y - hy + back) / 2 - y)


def _hand_on_bar(state: dict, key: str) -> Callable[[Simulator], np.ndarray]:
    """The working hand for the handle: long axis along the bar (cabinet x); chosen once per ``key``."""

    def rot(e: Simulator) -> np.ndarray:
        if key not in state:
            state[key] = _nearest_down(_cab(e)[:3, 0], e.eef_pose(), e)
        return state[key]

    return rot


def open_drawer(rng: np.random.Generator, state: dict) -> Iterator[Phase]:
    """Close the fingers, drop them behind the bar, pull to 0.13-0.14 m open, lift out."""
    target = rng.uniform(0.13, 0.14)
    above = rng.uniform(0.06, 0.09)
    hook = _HOOK + rng.uniform(-0.003, 0.003)
    depth = rng.uniform(0.003, 0.008)  # grip site below the bar axis
    rot = _hand_on_bar(state, "pull_rot")

    def behind_bar(s: float | None, dz: float, contact: bool = False):
        def goal(e: Simulator) -> np.ndarray:
            bar = _bar_at(e, _opening(e) if s is None else s)
            back = _FINGER_HALF + C.handle_radius if contact else hook
            return G.make_pose(bar - _open_dir(e) * back + [0, 0, dz], rot(e))

        return goal

    yield Phase("over_handle", behind_bar(None, above), 1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("into_gap", behind_bar(None, -depth), 1.0, pos_tol=0.003, rot_tol=0.04, speed=0.6, hold=1, noise_scale=0.3)
    yield Phase("pull", behind_bar(target + 0.01, -depth, contact=True), 1.0, pos_tol=0.004, rot_tol=0.06,
                speed=float(rng.uniform(0.5, 0.8)), noise_scale=0.5, max_steps=120, until=lambda e: _opening(e) >= target)
    yield hold("let_go_handle", 1.0, int(rng.integers(2, 6)))
    yield _up_to(state, "out_of_gap", rng.uniform(0.06, 0.08), 1.0)


def _up_to(state: dict, key: str, dz: float, gripper: float) -> Phase:
    """Straight up ``dz`` from where the hand is when the phase starts."""

    def goal(e: Simulator) -> np.ndarray:
        start = state.setdefault(key, e.eef_pose())
        return G.make_pose(start[:3, 3] + [0, 0, dz], start[:3, :3])

    return Phase(key, goal, gripper, pos_tol=0.01, rot_tol=0.2)


def _clear_of_drawer(state: dict, key: str, rng: np.random.Generator) -> Phase:
    """Up until the fingertips clear the drawer's front panel and handle."""
    z_rel = rng.uniform(0.17, 0.20)

    def goal(e: Simulator) -> np.ndarray:
        start = state.setdefault(key, e.eef_pose())
        return G.make_pose(np.array([start[0, 3], start[1, 3], _cab(e)[2, 3] + z_rel]), start[:3, :3])

    return Phase(key, goal, -1.0, pos_tol=0.015, rot_tol=0.2)


def close_drawer(rng: np.random.Generator, state: dict) -> Iterator[Phase]:
    """Closed fingers down in front of the bar, push it home, back away."""
    above = rng.uniform(0.17, 0.20)
    gap = rng.uniform(0.008, 0.015)
    depth = rng.uniform(0.003, 0.008)
    rot = _hand_on_bar(state, "push_rot")

    def before_bar(s: float | None, z: float | None, back: float):
        def goal(e: Simulator) -> np.ndarray:
            bar = _bar_at(e, _opening(e) if s is None else s)
            pos = bar + _open_dir(e) * back
            pos[2] = _cab(e)[2, 3] + z if z is not None else bar[2] - depth
            return G.make_pose(pos, rot(e))

        return goal

    front = C.handle_radius + _FINGER_HALF
    yield Phase("over_front", before_bar(None, above, front + gap), 1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase("down_front", before_bar(None, None, front + gap), 1.0, pos_tol=0.004, rot_tol=0.04, speed=0.6, noise_scale=0.3)
    yield Phase("push", before_bar(-0.01, None, front), 1.0, pos_tol=0.004, rot_tol=0.06, speed=float(rng.uniform(0.5, 0.8)),
                noise_scale=0.5, max_steps=150, until=lambda e: _opening(e) <= 0.002)
    yield hold("rest", 1.0, int(rng.integers(2, 5)))

    def away(e: Simulator) -> np.ndarray:
        start = state.setdefault("away", e.eef_pose())
        return G.make_pose(start[:3, 3] + _open_dir(e) * 0.04 + [0, 0, 0.04], start[:3, :3])

    yield Phase("away", away, 1.0, pos_tol=0.01, rot_tol=0.2, max_steps=40)


def _pick_at(obj: str, rng: np.random.Generator, point: Callable[[Simulator], np.ndarray], axis: Callable[[Simulator], np.ndarray],
             state: dict) -> Iterator[Phase]:
    """Over the drawer handle's height first, then open hand above ``point`` closing along ``axis``, descend, close.

    The first phase keeps the fingertips above the bar while the hand leaves the drawer,
    so it never hooks the bar on its way to the object.
    """
    above = rng.uniform(0.06, 0.10)
    high = C.handle_z + C.handle_radius + rng.uniform(0.04, 0.06)

    def at(dz: float):
        def goal(e: Simulator) -> np.ndarray:
            if f"rot_{obj}" not in state:
                state[f"rot_{obj}"] = _nearest_down(axis(e), e.eef_pose(), e)
            return G.make_pose(point(e) + [0, 0, dz], state[f"rot_{obj}"])

        return goal

    def over(e: Simulator) -> np.ndarray:
        g = at(above)(e)
        g[2, 3] = max(g[2, 3], _cab(e)[2, 3] + high)
        return g

    yield Phase(f"over_{obj}", over, -1.0, pos_tol=0.02, rot_tol=0.15)
    yield Phase(f"approach_{obj}", at(above), -1.0, pos_tol=0.01, rot_tol=0.08)
    yield Phase(f"descend_{obj}", at(0.0), -1.0, pos_tol=0.003, rot_tol=0.03, speed=0.6, hold=2, noise_scale=0.3)
    yield Phase(f"close_{obj}", at(0.0), 1.0, pos_tol=1.0, rot_tol=1.0, hold=int(rng.integers(10, 14)), max_steps=18, noise_scale=0.2)


def _seat_in_drawer(obj: str, centre_offset: float, rest_z: float, state: dict):
    """Seat function for ``carry_and_seat``: object x along the drawer's depth, centred on its open part.

    ``centre_offset``: the object's footprint centre along its own x from its origin.
    """

    def seat(e: Simulator) -> tuple[np.ndarray, float]:
        key = f"seat_yaw_{obj}"
        if key not in state:
            cur = yaw_of(e.object_pose(obj)[:3, 0])  # the hand turns with the held object
            opts = [yaw_of(_open_dir(e)), yaw_of(-_open_dir(e))]
            state[key] = min(opts, key=lambda y: _turn_cost(e, wrap(y - cur)))
        yaw = state[key]
        x_axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        pos = _exposed_centre(e) - x_axis * centre_offset
        pos[2] = e.site_pos("drawer", "interior")[2] + rest_z
        return pos, yaw

    return seat


def hammer_cleanup_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    state: dict = {}
    yield from open_drawer(rng, state)
    dx = rng.uniform(-0.015, 0.005)  # along the handle from its centre (the head is at +x)
    dz = rng.uniform(0.004, 0.008)  # fingertips clear of the table

    def grip_point(e: Simulator) -> np.ndarray:
        h = e.object_pose("hammer")
        return h[:3, 3] + h[:3, 0] * dx + [0, 0, dz]

    yield from _pick_at("hammer", rng, grip_point, lambda e: e.object_pose("hammer")[:3, 1], state)
    seat = _seat_in_drawer("hammer", (HAMMER.head_x + HAMMER.head_half - HAMMER.handle_length / 2) / 2, HAMMER.head_half, state)
    lift_z = env.table_height() + rng.uniform(0.17, 0.20)
    yield from carry_and_seat("hammer", rng, seat, release_above=rng.uniform(0.008, 0.016), lift_z=lift_z, state=state)
    yield _clear_of_drawer(state, "clear_drawer", rng)
    yield from close_drawer(rng, state)


def _mug_closing_axis(e: Simulator, max_tilt: float = np.deg2rad(55)) -> np.ndarray:
    """Fingers across the cup, at most ``max_tilt`` off square to its handle (mug x) so they miss it.

    Within that, as near the cabinet's x as allowed: the hand's long axis then points away
    from the open drawer's handle.
    """
    mug_y = yaw_of(e.object_pose("mug")[:3, 1])
    want = yaw_of(_cab(e)[:3, 0])
    off = (want - mug_y + np.pi / 2) % np.pi - np.pi / 2  # closing axes are lines: modulo pi
    yaw = mug_y + float(np.clip(off, -max_tilt, max_tilt))
    return np.array([np.cos(yaw), np.sin(yaw), 0.0])


def mug_cleanup_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    state: dict = {}
    yield from open_drawer(rng, state)
    dz = rng.uniform(0.045, 0.055)  # pads on the upper wall, the hand above the rim

    def grip_point(e: Simulator) -> np.ndarray:
        return e.object_pose("mug")[:3, 3] + [0, 0, dz]

    yield from _pick_at("mug", rng, grip_point, _mug_closing_axis, state)
    seat = _seat_in_drawer("mug", MUG.handle_reach / 2, 0.0, state)
    lift_z = env.table_height() + rng.uniform(0.20, 0.22)
    yield from carry_and_seat("mug", rng, seat, release_above=rng.uniform(0.006, 0.012), lift_z=lift_z, state=state)
    yield _clear_of_drawer(state, "clear_drawer", rng)
    yield from close_drawer(rng, state)
