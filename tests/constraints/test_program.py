"""Program structure: typed stages, consistency rules, bundled answers, the check command."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from hybridgen.keypoints.bundled import bundled_keypoints
from hybridgen.constraints import (
    ConstraintRuleError, available_families, bundled_program_text, extract_code, parse_program,
)
from hybridgen.constraints.check import check_file

FN = "def {name}(end_effector, keypoints):\n    return np.linalg.norm(end_effector - keypoints[{k}])\n"


def make(num: int, grasp: list[int], release: list[int], funcs: list[tuple[str, int]]) -> str:
    head = f"num_stages = {num}\ngrasp_keypoints = {grasp}\nrelease_keypoints = {release}\n"
    return head + "".join(FN.format(name=n, k=k) for n, k in funcs)


def test_bundled_square_program_structure_and_costs() -> None:
    assert "square" in available_families()
    text = bundled_program_text("square_d2")  # variants share the family's answer
    assert text.startswith("# BUNDLED ANSWER")
    prog = parse_program(text, origin="bundled:square")
    assert prog.num_stages == 3 and prog.grasp_keypoints == (1, -1, -1) and prog.release_keypoints == (-1, -1, 1)
    assert [len(s.subgoals) for s in prog.stages] == [1, 1, 1]
    assert [len(s.paths) for s in prog.stages] == [0, 2, 2]
    assert prog.stages[0].is_grasp and not prog.stages[1].is_grasp
    assert prog.max_keypoint_index == 5
    keys = bundled_keypoints("square")
    assert [k.index for k in keys] == [0, 1, 2, 3, 4, 5] and keys[0].body == "end_effector"
    # a scene where the constraints are satisfied exactly: nut centre 5 cm below peg top, on axis
    peg_top, peg_base = np.array([0.2, 0.1, 0.95]), np.array([0.2, 0.1, 0.75])
    centre = peg_top + [0, 0, -0.05]
    handle = centre + [0.054, 0, 0]
    kp = np.array([handle, handle, centre, peg_top, peg_base, centre + [-0.03325, 0, 0]])
    s3 = prog.stages[2]
    assert s3.subgoals[0](handle, kp) == pytest.approx(0.0, abs=1e-12)
    assert s3.paths[1](handle, kp) == pytest.approx(-0.01, abs=1e-12)
    assert prog.stages[1].paths[1](handle, kp) == pytest.approx(-0.01, abs=1e-12)
    assert prog.stages[0].subgoals[0](handle + [0, 0, 0.03], kp) == pytest.approx(0.03)
    # the grasp helper delegates to the caller's grasp-cost function
    assert prog.stages[1].paths[0](handle, kp, grasp_cost=lambda i: 10.0 + i) == 11.0


def test_stages_sorted_and_docstrings_kept() -> None:
    text = make(2, [1, -1], [-1, 1], [("stage2_subgoal_constraint2", 0), ("stage2_subgoal_constraint1", 2),
                                      ("stage1_subgoal_constraint1", 1), ("stage2_path_constraint1", 0)])
    prog = parse_program(text)
    assert [c.name for c in prog.stages[1].subgoals] == ["stage2_subgoal_constraint1", "stage2_subgoal_constraint2"]
    costs = prog.call_all(np.zeros(3), np.eye(3))
    assert costs["stage2_subgoal_constraint1"] == pytest.approx(1.0)
    assert len(costs) == 4


@pytest.mark.parametrize("text,rule,line", [
    (make(2, [0], [-1, -1], [("stage1_subgoal_constraint1", 0)]), "list-length", 2),
    (make(2, [0, -1], [-1], [("stage1_subgoal_constraint1", 0)]), "list-length", 3),
    (make(1, [-1], [0], [("stage1_subgoal_constraint1", 0)]), "release-order", 3),
    (make(2, [0, -1], [0, -1], [("stage1_subgoal_constraint1", 0)]), "release-order", 3),
    (make(2, [-1, 0], [0, -1], [("stage2_subgoal_constraint1", 0)]), "release-order", 3),
    (make(2, [0, 1], [-1, -1], [("stage1_subgoal_constraint1", 0), ("stage2_subgoal_constraint1", 1)]),
     "one-object", 3),
    (make(1, [0], [-1], [("stage1_subgoal_constraint1", 0), ("stage1_subgoal_constraint2", 0)]),
     "grasp-subgoal", 6),
    (make(1, [0], [-1], []), "grasp-subgoal", None),
    (make(1, [-1], [-1], [("stage3_subgoal_constraint1", 0)]), "stage-range", 4),
    (make(1, [-1], [-1], [("stage1_subgoal_constraint1", 0)] * 2), "duplicate", 6),
    (make(0, [], [], []), "num-stages", 1),
    (make(1, [1.5], [-1], []), "list-type", 2),
    ("grasp_keypoints = [-1]\nrelease_keypoints = [-1]\n", "missing", None),
    ("num_stages = 1\nnum_stages = 2\n", "duplicate", 2),
    ("num_stages = (\n", "syntax", 1),
])
def test_consistency_rules(text: str, rule: str, line: int | None) -> None:
    with pytest.raises(ConstraintRuleError) as info:
        parse_program(text)
    assert info.value.rule == rule, str(info.value)
    assert info.value.line == line, str(info.value)


def test_keypoint_count_checked() -> None:
    prog = parse_program(make(1, [-1], [-1], [("stage1_subgoal_constraint1", 6)]))
    assert prog.max_keypoint_index == 6
    prog.check_keypoints(7)
    with pytest.raises(ConstraintRuleError, match="keypoint 6"):
        prog.check_keypoints(6)


def test_extract_code_from_model_answer() -> None:
    body = make(1, [-1], [-1], [("stage1_subgoal_constraint1", 0)])
    answer = f"Here is my plan.\n```python\n{body}```\nThe stages are simple."
    assert extract_code(answer) == body
    assert parse_program(answer).num_stages == 1
    assert extract_code(body) == body


def test_check_command_accepts_and_rejects(tmp_path: Path) -> None:
    good = tmp_path / "good.py"
    good.write_text(bundled_program_text("square"))
    out = io.StringIO()
    assert check_file(good, out=out) == 0
    text = out.getvalue()
    assert "ACCEPTED" in text and "stage 3 [release keypoint 1 at end]" in text
    assert text.count(" cost ") == 7
    bad = tmp_path / "bad.py"
    bad.write_text(make(1, [-1], [-1], [("stage1_subgoal_constraint1", 0)]).replace(
        "return np.linalg.norm", "x = [0] * 10**10\n    return np.linalg.norm"))
    out = io.StringIO()
    assert check_file(bad, out=out) == 1
    assert "REJECTED" in out.getvalue() and "rule 'size'" in out.getvalue()
    slow = tmp_path / "slow.py"
    slow.write_text(make(1, [-1], [-1], []) + "def stage1_subgoal_constraint1(end_effector, keypoints):\n"
                    "    for i in range(10**6):\n        for j in range(10**6):\n            x = i\n    return 0\n")
    out = io.StringIO()
    assert check_file(slow, time_limit=0.2, out=out) == 1
    assert "timeout" in out.getvalue() and "line 6" in out.getvalue()
    out = io.StringIO()
    assert check_file(tmp_path / "missing.py", out=out) == 1
    assert "cannot read" in out.getvalue()
    out = io.StringIO()
    assert check_file(good, num_keypoints=3, out=out) == 1
    assert "keypoint 5" in out.getvalue()


@pytest.mark.parametrize("body,expected", [
    ("x = 0.0\nfor i in range(4, 6):\n    x = x + keypoints[i][0]\nreturn x", 5),
    ("idx = 2 + 3\nreturn keypoints[idx][0]", 5),
    ("return sum([keypoints[i][0] for i in [1, 7]])", 7),
    ("return keypoints[2:9].sum()", 8),
    ("return sum([keypoints[i + 1][0] for i in range(3)])", 3),
    ("k = keypoints\nreturn k[4][0]", 4),
    ("return keypoints[-1][0]", -1),
    ("return sum([keypoints[i][0] for i in range(len(keypoints))])", -1),
    ("return get_grasping_cost_by_keypoint_idx(2 * 3)", 6),
    ("x = 0.0\nfor i in range(10, 0, -2):\n    x = x + keypoints[i][0]\nreturn x", 10),
])
def test_keypoint_use_is_bounded_through_loops_and_names(body: str, expected: int) -> None:
    text = "num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n" \
           "def stage1_subgoal_constraint1(end_effector, keypoints):\n" + "".join(f"    {ln}\n" for ln in body.splitlines())
    prog = parse_program(text)  # the sample calls have exactly as many keypoints as the program uses
    assert prog.max_keypoint_index == expected
    assert prog.sample_report["keypoints"] == max(expected + 1, 1)


def test_loop_program_checks_with_exactly_its_keypoints(tmp_path: Path) -> None:
    p = tmp_path / "loop.py"
    p.write_text("num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"
                 "def stage1_subgoal_constraint1(end_effector, keypoints):\n    x = 0.0\n"
                 "    for i in range(4, 6):\n        x = x + keypoints[i][0]\n    return x\n")
    out = io.StringIO()
    assert check_file(p, num_keypoints=6, out=out) == 0, out.getvalue()
    out = io.StringIO()
    assert check_file(p, num_keypoints=5, out=out) == 1 and "keypoint 5" in out.getvalue()
