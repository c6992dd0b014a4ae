"""The constraint program and where stage 1 applied it.

Stage 1 replans the R runs of each demo under the path constraints of the program stage the
robot is in (``generation.replan``): carrying an object, the stage after its grasp; free-handed,
the grasp stage it approaches. The files record the labels and the gripper, not the stage, so
the report infers it the same way from the gripper: the k-th closed interval belongs to the
stage after the k-th grasp stage, the open interval before it to that grasp stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..constraints.program import ConstraintProgram
from ..constraints.store import load_stored_program
from ..errors import HybridGenError
from .figures import runs
from .rundata import DemoTrace


@dataclass(frozen=True)
class ConstraintRow:
    """One constraint function and how much of stage 1 ran under its stage."""

    stage: int
    kind: str  # "subgoal" | "path"
    name: str
    doc: str
    line: int
    steps: int  # R steps of the sampled stage-1 demos planned under this stage
    runs: int  # R runs among them


def parse_stored(source: Path) -> tuple[ConstraintProgram | None, str]:
    """The stored program as the generator loads it, or None and why it could not be loaded."""
    try:
        return load_stored_program(source), ""
    except HybridGenError as exc:
        return None, str(exc)


def _stage_at(label: str, closed: bool, grasps: int, grasp_stages: list[int], num_stages: int) -> int | None:
    if label != "R" or num_stages == 0:
        return None
    if not grasp_stages:
        return 1
    if closed:
        s = grasp_stages[min(grasps, len(grasp_stages)) - 1] + 1 if grasps else None
        return s if s is not None and s <= num_stages else None
    return grasp_stages[grasps] if grasps < len(grasp_stages) else None


def active_stages(t: DemoTrace, program: ConstraintProgram) -> list[int | None]:
    """Per step, the program stage (1-based) whose path constraints the planner used; None on D steps."""
    grasp_stages = [s.index for s in program.stages if s.is_grasp]
    out: list[int | None] = []
    grasps, prev = 0, False
    for label, closed in zip(t.labels or "", t.closed):
        closed = bool(closed)
        grasps += int(closed and not prev)
        prev = closed
        out.append(_stage_at(label, closed, grasps, grasp_stages, program.num_stages))
    return out


def constraint_rows(program: ConstraintProgram, stage1: list[DemoTrace]) -> list[ConstraintRow]:
    """Every constraint with the stage-1 R steps and runs planned under its stage."""
    steps: dict[int, int] = {}
    nruns: dict[int, int] = {}
    for t in stage1:
        for a, b, s in runs(active_stages(t, program)):
            if s is not None:
                steps[int(s)] = steps.get(int(s), 0) + (b - a)
                nruns[int(s)] = nruns.get(int(s), 0) + 1
    return [ConstraintRow(c.stage, c.kind, c.name, " ".join((c.doc or "").split()), c.line,
                          steps.get(c.stage, 0), nruns.get(c.stage, 0)) for c in program.constraints]
