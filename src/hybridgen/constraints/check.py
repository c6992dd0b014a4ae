"""``hybridgen constraints check FILE.py``: review what a model wrote before using it.

Parses and sandboxes the program, then calls every function once on sample keypoints
under the time limit, so a user sees either the stages or the exact reason for refusal.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import ConstraintError
from .program import ConstraintProgram, load_program

WORKSPACE_LOW = np.array([-0.3, -0.3, 0.8])  # a table-top box (metres) for sample keypoints
WORKSPACE_HIGH = np.array([0.3, 0.3, 1.1])


def sample_inputs(program: ConstraintProgram, num_keypoints: int | None = None,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An end-effector position and keypoints inside the workspace box, enough for the program."""
    k = max(program.max_keypoint_index + 1, 1) if num_keypoints is None else num_keypoints
    rng = np.random.default_rng(seed)
    kp = rng.uniform(WORKSPACE_LOW, WORKSPACE_HIGH, size=(k, 3))
    ee = rng.uniform(WORKSPACE_LOW, WORKSPACE_HIGH)
    return ee, kp


def check_file(path: str | Path, *, num_keypoints: int | None = None, time_limit: float = 1.0,
               out: TextIO | None = None) -> int:
    """Print the stages and each function's sample cost; return the exit status (0 = accepted)."""
    out = out or sys.stdout
    try:
        program = load_program(path)
        if num_keypoints is not None:
            program.check_keypoints(num_keypoints)
        ee, kp = sample_inputs(program, num_keypoints)
        costs = program.call_all(ee, kp, time_limit=time_limit)
    except ConstraintError as exc:
        print(f"REJECTED {path}: {exc}", file=out)
        return 1
    print(program.describe(), file=out)
    print(f"sample call ({len(kp)} keypoints, limit {time_limit:g} s per call):", file=out)
    for name, cost in costs.items():
        print(f"  {name:<32} cost {cost:+.4f}", file=out)
    print(f"ACCEPTED {path}", file=out)
    return 0
