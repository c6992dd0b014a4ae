"""``hybridgen constraints check FILE.py``: review what a model wrote before using it.

Loads the program the way every program is loaded (``parse_program``: checked, compiled
and sample-called in a sandbox process under OS limits), so a user sees either the
stages and each function's sample cost or the exact reason for refusal. Any program
gets an answer within about 10 s, and the checking process does not grow.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import ConstraintError
from . import samples
from .program import ConstraintProgram, load_program

WORKSPACE_LOW = samples.WORKSPACE_LOW  # a table-top box (metres) for sample keypoints
WORKSPACE_HIGH = samples.WORKSPACE_HIGH


def sample_inputs(program: ConstraintProgram, num_keypoints: int | None = None,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An end-effector position and keypoints inside the workspace box, enough for the program."""
    k = max(program.max_keypoint_index + 1, 1) if num_keypoints is None else num_keypoints
    return samples.sample_inputs(k, seed)


def check_file(path: str | Path, *, num_keypoints: int | None = None, time_limit: float = 1.0,
               out: TextIO | None = None) -> int:
    """Print the stages and each function's sample cost; return the exit status (0 = accepted)."""
    out = out or sys.stdout
    try:
        program = load_program(path, num_keypoints=num_keypoints, time_limit=time_limit)
    except ConstraintError as exc:
        print(f"REJECTED {path}: {exc}", file=out)
        return 1
    rep = program.sample_report
    print(program.describe(), file=out)
    print(f"sample calls: {rep.get('calls', 0)} ({rep.get('keypoints', 0)} keypoints, limit {time_limit:g} s per "
          "call); costs at keypoint sample 1 with the grasp helper at 0:", file=out)
    for name, value in program.sample_costs.items():
        print(f"  {name:<32} cost {value:+.4f}", file=out)
    print(f"ACCEPTED {path}", file=out)
    return 0
