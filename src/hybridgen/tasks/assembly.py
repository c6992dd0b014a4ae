"""Three-Piece Assembly in ``HybridTable``: piece_1 into the base's socket, piece_2 onto piece_1.

Ranges from MimicGen's variants (shared notes): D0 base fixed, pieces anywhere within
+-0.22 m at a fixed pi/2 yaw; D1 base moves too; D2 adds yaw (base +-pi/4, pieces 0..pi).
Deviation: x is capped at +0.12 m. Beyond it a Panda pointing down at table height is at
its shoulder limit (joint 2 = 1.76 rad) with the elbow straight, and the OSC cannot pull
back out of that pose (measured), so far-side placements would only test the robot.
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

PI = np.pi
_SUBTASKS = (
    Subtask("piece_1", "grasp_1", (5, 10), "grasp piece 1"),
    Subtask("base", "insert_1", (5, 10), "insert piece 1 into the base's socket", held="piece_1"),
    Subtask("piece_2", "grasp_2", (5, 10), "grasp piece 2"),
    Subtask("piece_1", None, (0, 0), "slide piece 2 over piece 1's peg", held="piece_2"),
)


def _assembly(name: str, base: Placement, pieces: Placement) -> TaskSpec:
    return TaskSpec(
        name=name,
        family="three_piece_assembly",
        description="insert piece 1 into the base, then piece 2 onto piece 1",
        env_name="HybridTable",
        objects={"base": "base_main", "piece_1": "piece_1_main", "piece_2": "piece_2_main"},
        movable={"piece_1": pieces, "piece_2": pieces},
        fixtures={"base": base},
        subtasks=_SUBTASKS,
        success="three_piece_assembled",
        signals={"grasp_1": "grasp_piece_1", "insert_1": "piece_1_in_base", "grasp_2": "grasp_piece_2"},
        # piece_1 is the reference of subtask 0 (grasped) and of subtask 3 (piece_2 held), so the
        # held object is named per subtask (``grasped`` is keyed by reference)
        min_separation=0.12,
        horizon=800,
        env_kwargs={"task_name": name},
    )


_X = (-0.22, 0.12)  # see the module docstring
_PIECES = Placement(x=_X, y=(-0.22, 0.22), rot=(PI / 2, PI / 2))
THREE_PIECE_TASKS = (
    _assembly("three_piece_assembly_d0", Placement(x=(0.0, 0.0), y=(0.0, 0.0)), _PIECES),
    _assembly("three_piece_assembly_d1", Placement(x=_X, y=(-0.22, 0.22)), _PIECES),
    _assembly(
        "three_piece_assembly_d2",
        Placement(x=_X, y=(-0.22, 0.22), rot=(-PI / 4, PI / 4)),
        Placement(x=_X, y=(-0.22, 0.22), rot=(0.0, PI)),
    ),
)
