"""Threading and Coffee: fine insertion tasks in the generic ``HybridTable`` env.

Ranges from MimicGen's variants (relative to the table centre; see shared notes). The
needle's tip points along its body +x; the coffee machine's front (lid edge) faces its +y.
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

PI = np.pi
ENV = "HybridTable"


def _threading(name: str, needle: Placement, tripod: Placement) -> TaskSpec:
    return TaskSpec(
        name=name,
        family="threading",
        description="pick up the needle and thread it through the ring of the tripod",
        env_name=ENV,
        objects={"needle": "needle_main", "tripod": "tripod_main"},
        movable={"needle": needle},
        fixtures={"tripod": tripod},
        subtasks=(
            Subtask("needle", "grasp", (10, 20), "grasp the needle by its handle"),
            Subtask("tripod", None, (0, 0), "thread the needle through the ring"),
        ),
        success="needle_through_ring",
        signals={"grasp": "grasp_needle"},
        grasped={"tripod": "needle"},
        min_separation=0.15,
        horizon=500,
        env_kwargs={"task_name": name},
    )


def _coffee(name: str, machine: Placement, pod: Placement) -> TaskSpec:
    return TaskSpec(
        name=name,
        family="coffee",
        description="pick up the coffee pod, insert it into the machine's holder and close the lid",
        env_name=ENV,
        objects={"coffee_pod": "coffee_pod_main", "coffee_machine": "coffee_machine_main"},
        movable={"coffee_pod": pod},
        fixtures={"coffee_machine": machine},
        subtasks=(
            Subtask("coffee_pod", "grasp", (5, 10), "grasp the coffee pod"),
            Subtask("coffee_machine", None, (0, 0), "insert the pod into the holder and close the lid"),
        ),
        success="coffee_pod_inserted_lid_closed",
        signals={"grasp": "grasp_coffee_pod"},
        grasped={"coffee_machine": "coffee_pod"},
        min_separation=0.15,
        horizon=600,
        env_kwargs={"task_name": name},
    )


THREADING_TASKS = (
    _threading(
        "threading_d0",
        Placement(x=(-0.2, -0.05), y=(0.15, 0.25), rot=(-2 * PI / 3, -PI / 3)),
        Placement(x=(0.0, 0.0), y=(-0.15, -0.15), rot=(PI / 2, PI / 2)),
    ),
    _threading(
        "threading_d1",
        Placement(x=(-0.2, 0.05), y=(0.15, 0.25), rot=(-7 * PI / 6, PI / 6)),
        Placement(x=(-0.1, 0.15), y=(-0.2, -0.1), rot=(PI / 6, 5 * PI / 6)),
    ),
    _threading(
        "threading_d2",
        Placement(x=(-0.2, 0.05), y=(-0.25, -0.15), rot=(-7 * PI / 6, PI / 6)),
        Placement(x=(-0.1, 0.15), y=(0.1, 0.2), rot=(-5 * PI / 6, -PI / 6)),
    ),
)

COFFEE_TASKS = (
    _coffee(
        "coffee_d0",
        Placement(x=(0.0, 0.0), y=(-0.1, -0.1), rot=(-PI / 6, -PI / 6)),
        Placement(x=(-0.13, -0.07), y=(0.17, 0.23)),
    ),
    _coffee(
        "coffee_d1",
        Placement(x=(0.05, 0.15), y=(-0.2, -0.1), rot=(-PI / 6, PI / 3)),
        Placement(x=(-0.2, 0.05), y=(0.17, 0.3)),
    ),
    _coffee(
        "coffee_d2",
        Placement(x=(-0.05, 0.05), y=(0.1, 0.2), rot=(2 * PI / 3, 7 * PI / 6)),
        Placement(x=(-0.2, 0.05), y=(-0.3, -0.17)),
    ),
)
