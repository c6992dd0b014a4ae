"""Coffee Preparation in ``HybridTable``: mug onto the machine, pod from the drawer into the holder.

Ranges from MimicGen's variants (shared notes, relative to the table centre). The cabinet
("drawer") opens along its -y, so at yaw pi toward the table centre; the pod starts on
the drawer's floor (placed in its ``interior`` frame); "drawer_open" is the cleanup tasks'
12 cm. The machine is the variant with a drip plate (mug area) in front, along its +y.
The table is 1 m deep in y so the cabinet at y = -0.35 stands on it; the robot's base
depends on x only, so reach is unchanged.
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

PI = np.pi
ENV = "HybridTable"
# toward the drawer's front (its -y): out of the cabinet and clear of the hand once the drawer is 12 cm open
POD_IN_DRAWER = Placement(x=(-0.02, 0.02), y=(-0.065, -0.045), relative_to="drawer:interior")
DRAWER = Placement(x=(0.15, 0.15), y=(-0.35, -0.35), rot=(PI, PI))


def _coffee_prep(name: str, machine: Placement, mug: Placement) -> TaskSpec:
    return TaskSpec(
        name=name,
        family="coffee_preparation",
        description="put the mug on the coffee machine, take the pod out of the drawer, insert it and close the lid",
        env_name=ENV,
        objects={"mug": "mug_main", "coffee_machine": "coffee_machine_main", "drawer": "drawer_main", "coffee_pod": "coffee_pod_main"},
        movable={"mug": mug, "coffee_pod": POD_IN_DRAWER},
        fixtures={"coffee_machine": machine, "drawer": DRAWER},
        subtasks=(
            Subtask("mug", "mug_grasp", (5, 10), "grasp the mug"),
            Subtask("coffee_machine", "mug_place", (5, 10), "put the mug on the machine's mug area", held="mug"),
            Subtask("drawer", "drawer_open", (5, 10), "pull the drawer open by its handle"),
            Subtask("coffee_pod", "pod_grasp", (5, 10), "grasp the pod in the drawer"),
            Subtask("coffee_machine", None, (0, 0), "insert the pod into the holder and close the lid", held="coffee_pod"),
        ),
        success="coffee_prepared",
        signals={"mug_grasp": "grasp_mug", "mug_place": "mug_on_machine", "drawer_open": "drawer_open",
                 "pod_grasp": "grasp_coffee_pod"},
        grasped={"coffee_machine": "coffee_pod"},
        min_separation=0.15,
        horizon=1500,
        env_kwargs={"task_name": name, "table_full_size": (0.8, 1.0, 0.05)},
        models={"coffee_machine": "coffee_machine_mug_area"},
    )


COFFEE_PREP_TASKS = (
    _coffee_prep(
        "coffee_preparation_d0",
        Placement(x=(-0.15, -0.15), y=(-0.25, -0.25), rot=(-PI / 6, -PI / 6)),
        Placement(x=(0.05, 0.2), y=(0.05, 0.25)),
    ),
    _coffee_prep(
        "coffee_preparation_d1",
        Placement(x=(-0.25, -0.15), y=(-0.3, -0.25), rot=(-PI / 6, PI / 6)),
        Placement(x=(-0.15, 0.2), y=(0.05, 0.25), rot=(-PI, PI)),
    ),
)
