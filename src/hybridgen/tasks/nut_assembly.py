"""NutAssembly (robosuite ``NutAssembly``): square nut onto the square peg, round nut onto the round one.

MimicGen's D0 (shared notes): the square nut as in Square D0, the round nut at y -0.225..-0.11
with robosuite's default x range (-0.115..-0.11) and any yaw; both pegs fixed where the
model puts them.
"""

from __future__ import annotations

import numpy as np

from .spec import Placement, Subtask, TaskSpec

_SUBTASKS = (
    Subtask("square_nut", "grasp_square", (10, 20), "grasp the square nut by its handle"),
    Subtask("square_peg", "square_on_peg", (10, 20), "put the square nut onto the square peg"),
    Subtask("round_nut", "grasp_round", (10, 20), "grasp the round nut by its handle"),
    Subtask("round_peg", None, (0, 0), "put the round nut onto the round peg"),
)

NUT_ASSEMBLY_TASKS = (
    TaskSpec(
        name="nut_assembly_d0",
        family="nut_assembly",
        description="put the square nut onto the square peg and the round nut onto the round peg",
        env_name="NutAssembly",
        objects={"square_nut": "SquareNut_main", "round_nut": "RoundNut_main", "square_peg": "peg1", "round_peg": "peg2"},
        movable={
            "square_nut": Placement(x=(-0.115, -0.11), y=(0.11, 0.225), rot=(0.0, 2 * np.pi)),
            "round_nut": Placement(x=(-0.115, -0.11), y=(-0.225, -0.11), rot=(0.0, 2 * np.pi)),
        },
        fixtures={
            "square_peg": Placement(x=(0.23, 0.23), y=(0.10, 0.10)),
            "round_peg": Placement(x=(0.23, 0.23), y=(-0.10, -0.10)),
        },
        subtasks=_SUBTASKS,
        success="nuts_on_pegs",
        signals={"grasp_square": "grasp_square_nut", "square_on_peg": "square_nut_inserted", "grasp_round": "grasp_round_nut"},
        grasped={"square_peg": "square_nut", "round_peg": "round_nut"},
        min_separation=0.15,
        horizon=1000,
        mimicgen_selection="nearest_object",
        symmetry={"square_peg": 4, "round_peg": 4},  # a centred square box and a cylinder (pegs_arena.xml)
    ),
)
