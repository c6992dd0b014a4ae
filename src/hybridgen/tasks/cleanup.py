"""Hammer Cleanup and Mug Cleanup in ``HybridTable``: open the drawer, put the object in, close it.

Ranges from MimicGen's variants (shared notes, relative to the table centre). The cabinet
("drawer") is a welded fixture whose drawer slides out along the cabinet's -y, toward the
table centre at yaw 0. The hammer lies flat with its handle along its body x; the mug's
handle points along its body x. D1 mug yaw: the notes give none, the paper says 60 degrees.
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

PI = np.pi
ENV = "HybridTable"
# A 0.6 m deep table puts the robot base 0.46 m behind the table centre (0.56 m with the
# default 0.8 m): with the default, a Panda pointing down cannot reach the table top past
# x = +0.12 (shoulder limit, elbow straight; measured), yet the hammer lies at x 0.10-0.18
# and the drawer handle is worked at x 0.2. MimicGen's own scenes sit as near the robot.
TABLE = (0.6, 0.8, 0.05)


def _cleanup(name: str, family: str, obj: str, body: str, what: str, obj_place: Placement, drawer: Placement) -> TaskSpec:
    return TaskSpec(
        name=name,
        family=family,
        description=f"open the drawer, put the {what} inside and close the drawer",
        env_name=ENV,
        objects={obj: body, "drawer": "drawer_main"},
        movable={obj: obj_place},
        fixtures={"drawer": drawer},
        subtasks=(
            Subtask("drawer", "open", (10, 20), "pull the drawer open by its handle"),
            Subtask(obj, "grasp", (10, 20), f"grasp the {what}"),
            Subtask("drawer", None, (0, 0), f"place the {what} in the drawer and push it closed", held=obj),
        ),
        success=f"{obj}_in_closed_drawer",
        signals={"open": "drawer_open", "grasp": f"grasp_{obj}"},
        # the drawer is the reference of two subtasks and the object is held in the last one
        # only, so the held object is named per subtask (``grasped`` is keyed by reference)
        min_separation=0.3,
        horizon=900,
        env_kwargs={"task_name": name, "table_full_size": TABLE},
    )


def _hammer(name: str, hammer: Placement, drawer: Placement) -> TaskSpec:
    return _cleanup(name, "hammer_cleanup", "hammer", "hammer_root", "hammer", hammer, drawer)


def _mug(name: str, mug: Placement, drawer: Placement) -> TaskSpec:
    return _cleanup(name, "mug_cleanup", "mug", "mug_main", "mug", mug, drawer)


HAMMER_CLEANUP_TASKS = (
    _hammer("hammer_cleanup_d0", Placement(x=(0.10, 0.18), y=(-0.20, -0.13), rot=(-0.1, 0.1)), Placement(x=(0.2, 0.2), y=(0.3, 0.3))),
    _hammer("hammer_cleanup_d1", Placement(x=(-0.2, 0.2), y=(-0.25, -0.13), rot=(-PI, PI)),
            Placement(x=(0.0, 0.2), y=(0.2, 0.3), rot=(-PI / 6, PI / 6))),
)

MUG_CLEANUP_TASKS = (
    _mug("mug_cleanup_d0", Placement(x=(-0.15, 0.15), y=(-0.25, -0.1), rot=(-PI, PI)), Placement(x=(0.0, 0.0), y=(0.3, 0.3))),
    _mug("mug_cleanup_d1", Placement(x=(-0.25, 0.15), y=(-0.3, -0.15), rot=(-PI / 6, PI / 6)),
         Placement(x=(-0.15, 0.05), y=(0.25, 0.35), rot=(-PI / 6, PI / 6))),
)
