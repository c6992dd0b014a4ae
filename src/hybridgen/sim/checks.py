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


@check("grasp_square_nut")
def grasp_square_nut(env) -> bool:
    """Both finger pads touch the nut (robosuite's grasp test)."""
    return bool(env._check_grasp(gripper=env.robots[0].gripper["right"], object_geoms=env.nuts[env.nut_id]))


def gripper_object_distance(env, body_id: int) -> float:
    site = env.robots[0].eef_site_id["right"]
    return float(np.linalg.norm(env.sim.data.site_xpos[site] - env.sim.data.body_xpos[body_id]))
