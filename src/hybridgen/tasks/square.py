"""Square (robosuite NutAssemblySquare): pick the square nut, place it on the square peg.

Ranges from MimicGen's Square D0/D1/D2 (relative to the table centre).
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

_DESCRIPTION = "pick up the square nut and place it onto the square peg"
_OBJECTS = {"square_nut": "SquareNut_main", "square_peg": "peg1"}
_SUBTASKS = (
    Subtask("square_nut", "grasp", (10, 20), "grasp the square nut by its handle"),
    Subtask("square_peg", None, (0, 0), "insert the nut onto the square peg"),
)
# MimicGen's Square_D1 / D2 move the round peg out of the scene (D0 keeps it, far from the nut's range);
# left in place it sits inside the wider nut range and a nut dropped onto it lands turned or 40 cm away.
_ROUND_PEG = ("peg2",)
_PEG_DEFAULT = Placement(x=(0.23, 0.23), y=(0.10, 0.10), rot=(0.0, 0.0))


def _square(name: str, nut: Placement, peg: Placement, min_sep: float, removed: tuple[str, ...] = ()) -> TaskSpec:
    return TaskSpec(
        name=name,
        family="square",
        description=_DESCRIPTION,
        env_name="NutAssemblySquare",
        objects=dict(_OBJECTS),
        movable={"square_nut": nut},
        fixtures={"square_peg": peg},
        subtasks=_SUBTASKS,
        success="square_nut_on_peg",
        signals={"grasp": "grasp_square_nut"},
        grasped={"square_peg": "square_nut"},
        min_separation=min_sep,
        horizon=500,
        removed=removed,
        mimicgen_selection="nearest_object",
        symmetry={"square_peg": 4},  # a centred 32 mm square box (robosuite's pegs_arena.xml)
    )


SQUARE_TASKS = (
    _square(
        "square_d0",
        Placement(x=(-0.115, -0.11), y=(0.11, 0.225), rot=(0.0, 2 * np.pi)),
        _PEG_DEFAULT,
        0.0,
    ),
    _square(
        "square_d1",
        Placement(x=(-0.115, 0.115), y=(-0.255, 0.255), rot=(0.0, 2 * np.pi)),
        Placement(x=(-0.1, 0.3), y=(-0.2, 0.2), rot=(0.0, 0.0)),
        0.15,
        _ROUND_PEG,
    ),
    _square(
        "square_d2",
        Placement(x=(-0.25, 0.25), y=(-0.25, 0.25), rot=(0.0, 2 * np.pi)),
        Placement(x=(-0.25, 0.25), y=(-0.25, 0.25), rot=(0.0, np.pi / 2)),
        0.15,
        _ROUND_PEG,
    ),
)
