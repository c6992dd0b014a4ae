"""Success tests and subtask term signals, by name (task specs refer to them as strings).

Each check takes the raw robosuite environment; this module is part of the sim layer.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

Check = Callable[[object], bool]
_CHECKS: dict[str, Check] = {}


def check(name: str) -> Callable[[Check], Check]:
    def deco(fn: Check) -> Check:
        _CHECKS[name] = fn
        return fn

    return deco


def get_check(name: str) -> Check:
    from ..errors import TaskError

    try:
        return _CHECKS[name]
    except KeyError:
        raise TaskError(f"unknown check {name!r}; known: {', '.join(sorted(_CHECKS))}") from None


@check("square_nut_on_peg")
def square_nut_on_peg(env) -> bool:
    """robosuite's own test: nut centred on the peg (3 cm in x/y), low on it, gripper away."""
    return bool(env._check_success())


def _nut(env, name: str):
    """robosuite's nut object by name: ``env.nut_id`` exists only in the single-nut envs."""
    return next(n for n in env.nuts if n.name == name)


@check("grasp_square_nut")
def grasp_square_nut(env) -> bool:
    """Both finger pads touch the square nut (robosuite's grasp test)."""
    return bool(env._check_grasp(gripper=env.robots[0].gripper["right"], object_geoms=_nut(env, "SquareNut")))


@check("grasp_round_nut")
def grasp_round_nut(env) -> bool:
    """Both finger pads touch the round nut (robosuite's grasp test)."""
    return bool(env._check_grasp(gripper=env.robots[0].gripper["right"], object_geoms=_nut(env, "RoundNut")))


@check("square_nut_inserted")
def square_nut_inserted(env) -> bool:
    """Square nut down around its peg (robosuite's ``on_peg``), held or not: ends the carry."""
    pos = env.sim.data.body_xpos[env.obj_body_id["SquareNut"]]
    return bool(env.on_peg(pos, env.nut_to_id["square"]))


@check("nuts_on_pegs")
def nuts_on_pegs(env) -> bool:
    """robosuite's NutAssembly test: every nut on its own peg and the gripper away from each."""
    return bool(env.single_object_mode == 0 and env._check_success())


def gripper_object_distance(env, body_id: int) -> float:
    site = env.robots[0].eef_site_id["right"]
    return float(np.linalg.norm(env.sim.data.site_xpos[site] - env.sim.data.body_xpos[body_id]))


# ---------------------------------------------------------------------------------------------
# Procedural tasks (HybridTable): the env exposes grasping(), site_pos(), joint_qpos().

def _register_grasp(obj: str) -> None:
    @check(f"grasp_{obj}")
    def _grasp(env, obj=obj) -> bool:
        return bool(env.grasping(obj))

    _grasp.__doc__ = f"Both finger pads touch the {obj}."


for _obj in ("needle", "coffee_pod"):
    _register_grasp(_obj)


def _body_pose(env, name: str) -> tuple[np.ndarray, np.ndarray]:
    bid = env.obj_body_id[name]
    return np.array(env.sim.data.body_xpos[bid]), np.array(env.sim.data.body_xmat[bid]).reshape(3, 3)


def rod_ring_crossing(env) -> tuple[float, float, float]:
    """Needle rod vs. ring: (tip depth past the ring plane, base depth, radial offset at crossing).

    Depths are signed along the ring axis with the tip's side positive; the radial offset
    is where the rod's line crosses the ring plane (inf when it is parallel to it).
    """
    tip, base = env.site_pos("needle", "tip"), env.site_pos("needle", "rod_base")
    centre = env.site_pos("tripod", "ring")
    axis = _body_pose(env, "tripod")[1][:, 0]
    s_tip, s_base = float((tip - centre) @ axis), float((base - centre) @ axis)
    if s_tip < 0:
        s_tip, s_base = -s_tip, -s_base
    if abs(s_tip - s_base) < 1e-9:
        return s_tip, s_base, float("inf")
    p = base + (tip - base) * (s_base / (s_base - s_tip))
    off = p - centre
    radial = float(np.linalg.norm(off - (off @ axis) * axis))
    return s_tip, s_base, radial


@check("needle_through_ring")
def needle_through_ring(env) -> bool:
    """The rod crosses the ring's plane inside the ring with its tip at least 1 cm through."""
    from .objects.dims import NEEDLE, TRIPOD

    s_tip, s_base, radial = rod_ring_crossing(env)
    return bool(s_tip >= 0.01 and s_base <= 0.0 and radial < TRIPOD.ring_inner - 0.5 * NEEDLE.rod_radius)


def pod_in_holder(env) -> bool:
    """Pod upright, centred in the holder (within the clearance) and resting on its floor."""
    from .objects.dims import COFFEE, POD

    pod, pod_rot = _body_pose(env, "coffee_pod")
    _, rot = _body_pose(env, "coffee_machine")
    rel = rot.T @ (pod - env.site_pos("coffee_machine", "holder"))
    radial = float(np.hypot(rel[0], rel[1]))
    upright = float(pod_rot[:, 2] @ rot[:, 2]) > np.cos(np.deg2rad(15))
    bottom = rel[2] - POD.half_height
    return bool(upright and radial < COFFEE.holder_inner - POD.radius + 0.002 and -0.003 < bottom < 0.006)


def lid_angle(env) -> float:
    return env.joint_qpos("coffee_machine", "lid_hinge")


@check("coffee_pod_inserted_lid_closed")
def coffee_pod_inserted_lid_closed(env) -> bool:
    """Pod seated in the holder and the lid closed to below 15 degrees."""
    return bool(pod_in_holder(env) and lid_angle(env) < np.deg2rad(15))


# Coffee Preparation: mug on the machine's mug area, pod from the drawer into the holder.

# MimicGen's ``_check_mug_placement``: the mug's z axis within 1e-3 (cosine distance, 2.56 deg) of
# the world's and the mug touching the plate; where on the plate is not tested.
MUG_UPRIGHT_COS_DIST = 1e-3


def mug_placed(env) -> bool:
    """Mug upright and touching the machine's drip plate (MimicGen's placement test, held or not)."""
    _, rot = _body_pose(env, "mug")
    return bool(1.0 - rot[2, 2] < MUG_UPRIGHT_COS_DIST and env.geom_touches("coffee_machine", "mug_plate", "mug"))


@check("mug_on_machine")
def mug_on_machine(env) -> bool:
    """The mug placed (above) and let go of.

    MimicGen's signal also waits for the lid to open past 2.08 rad (its lid starts closed), which
    comes after the release; ours starts open at Coffee's 2 pi / 3, where MimicGen's stands once
    opened, so the release stands in for the opening and the subtask still ends after the hand lets go.
    """
    return bool(mug_placed(env) and not env.grasping("mug"))


@check("coffee_prepared")
def coffee_prepared(env) -> bool:
    """Mug placed on the drip plate, pod seated in the holder and the lid closed below 15 degrees (MimicGen's task test)."""
    return bool(mug_placed(env) and coffee_pod_inserted_lid_closed(env))


_register_grasp("mug")


for _obj in ("piece_1", "piece_2"):
    _register_grasp(_obj)


@check("piece_1_in_base")
def piece_1_in_base(env) -> bool:
    """piece_1 upright, centred in the base's socket (within its clearance) and down on its floor."""
    from .objects.dims import ASSEMBLY as A

    pos, rot = _body_pose(env, "piece_1")
    _, base_rot = _body_pose(env, "base")
    rel = base_rot.T @ (pos - env.site_pos("base", "socket"))
    upright = float(rot[:, 2] @ base_rot[:, 2]) > np.cos(np.deg2rad(10))
    bottom = rel[2] - A.p1_half[2]
    return bool(upright and max(abs(rel[0]), abs(rel[1])) < A.socket_inner - A.p1_half[0] + 0.002 and -0.003 < bottom < 0.004)


@check("piece_2_on_piece_1")
def piece_2_on_piece_1(env) -> bool:
    """piece_2's hole around piece_1's peg and piece_2 resting on piece_1's top."""
    from .objects.dims import ASSEMBLY as A

    pos, _ = _body_pose(env, "piece_2")
    _, rot1 = _body_pose(env, "piece_1")
    rel = rot1.T @ (pos - env.site_pos("piece_1", "peg_base"))
    bottom = rel[2] - A.p2_half_h
    return bool(np.hypot(rel[0], rel[1]) < A.p2_hole - A.peg_radius + 0.002 and -0.003 < bottom < 0.004)


@check("three_piece_assembled")
def three_piece_assembled(env) -> bool:
    """Both insertions hold at once: piece_1 in the socket and piece_2 on piece_1's peg."""
    return piece_1_in_base(env) and piece_2_on_piece_1(env)


# ---------------------------------------------------------------------------------------------
# Hammer / Mug Cleanup: the cabinet object is named "drawer"; its tray slides on joint "slide".
DRAWER_OPEN = 0.12  # m pulled out: the open interior then takes a hammer head or a mug
DRAWER_CLOSED = 0.01


@check("drawer_open")
def drawer_open(env) -> bool:
    """The drawer is pulled out at least DRAWER_OPEN."""
    from .objects.cabinet import drawer_opening

    return drawer_opening(env) >= DRAWER_OPEN


def _points_in_drawer(env, points) -> bool:
    from .objects.cabinet import in_interior

    return all(in_interior(env, p) for p in points)


def _closed_with(env, points) -> bool:
    from .objects.cabinet import drawer_opening

    return bool(drawer_opening(env) <= DRAWER_CLOSED and _points_in_drawer(env, points))


def hammer_points(env) -> list[np.ndarray]:
    """Handle end, handle centre and head centre of the hammer (world)."""
    from .objects.dims import HAMMER

    pos, rot = _body_pose(env, "hammer")
    return [pos + rot[:, 0] * dx for dx in (-HAMMER.handle_length / 2, 0.0, HAMMER.head_x)]


def mug_points(env) -> list[np.ndarray]:
    """Bottom centre, rim centre and handle bar of the mug (world)."""
    return [_body_pose(env, "mug")[0], env.site_pos("mug", "rim"), env.site_pos("mug", "handle")]


for _obj in ("hammer", "mug"):
    _register_grasp(_obj)


@check("hammer_in_closed_drawer")
def hammer_in_closed_drawer(env) -> bool:
    """Drawer closed (within 1 cm) with the whole hammer inside its interior box."""
    return _closed_with(env, hammer_points(env))


@check("mug_in_closed_drawer")
def mug_in_closed_drawer(env) -> bool:
    """Drawer closed (within 1 cm) with the whole mug inside its interior box."""
    return _closed_with(env, mug_points(env))
