"""A stored program that passes every check and then misbehaves in planning does not stop a run.

The program returns NaN only once the nut rides in the hand (never at the checker's sample
points). Its first failing plan quarantines it; every later replanned run falls back to the
transformed source poses, the run completes, and the stats say why.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hybridgen.cli import main
from hybridgen.constraints.program import load_program
from hybridgen.dataset.validate import validate

pytestmark = [pytest.mark.sim, pytest.mark.slow]

PROGRAM = Path(__file__).with_name("hostile_program.py.txt")


def test_the_checker_accepts_the_hidden_nan():
    assert load_program(PROGRAM).num_stages == 3


def test_a_run_with_a_program_that_fails_in_planning_completes_and_counts_it(tmp_path):
    from hybridgen.keypoints.keypoint import END_EFFECTOR, Keypoint
    from hybridgen.keypoints.serialize import write_keypoints

    src = tmp_path / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "2", "--out", str(src), "--seed", "2"]) == 0
    # the program's numbering (0 hand, 1 the nut's centre, 2 the peg top), given as the run's keypoints:
    # an extraction numbers parts by image position, so which index is the nut varies by scene
    kp = write_keypoints(tmp_path / "kp.json", [Keypoint(0, END_EFFECTOR, (0, 0, 0)), Keypoint(1, "square_nut", (0, 0, 0)),
                                               Keypoint(2, "square_peg", (0, 0, 0.1))])
    out = tmp_path / "run"
    args = ["run", "--task", "square_d0", "--out", str(out), "--source", str(src), "--stage1", "2", "--num", "1",
            "--constraints", str(PROGRAM), "--keypoints", str(kp), "--max-attempts-factor", "4"]
    assert main(args) == 0
    stage1 = json.loads((out / "run.json").read_text())["stage1"]
    reasons = stage1["planner_failure_reasons"]
    assert reasons.get("constraint program error (quarantined)", 0) == 1  # the first failure quarantines it
    assert reasons.get("constraint program quarantined", 0) >= 1  # later carried runs are refused at once
    assert validate(out / "stage1.hdf5").num_demos >= 1 and validate(out / "stage2.hdf5").num_demos == 1
    assert "constraint program error (quarantined)" in (out / "report.html").read_text()  # the report counts it too
