"""Hostile constraint programs: ``check`` answers every one within 10 s, the checking process does not grow.

Each program goes through ``hybridgen constraints check``'s function (``check_file``), i.e.
the one load path every program takes: static rules, then compile and sample calls in the
sandbox process under OS limits. Expected: REJECTED naming the rule (and, for runtime
refusals, the function and line), or ACCEPTED for the benign look-alikes. The classes:
CPU-time bombs, memory bombs through every allocation path, big integers, recursion,
escapes, format strings, huge messages, grasp-helper-dependent bombs, bad returns, deep
nesting, huge literals, generators, and state between calls.
"""

from __future__ import annotations

import io
import re
import resource
import time
from pathlib import Path

import numpy as np
import pytest

from hybridgen.constraints import ConstraintCallError, ConstraintQuarantined, ConstraintTimeout, parse_program
from hybridgen.constraints.check import check_file
from hybridgen.errors import ConstraintError

HEADER = "num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"
FN = "def stage1_subgoal_constraint1(end_effector, keypoints):\n"
CHECK_WALL_S = 10.0
PARENT_GROWTH_MIB = 32
TIME_LIMIT = 0.3


def program(body: str, header: str = HEADER) -> str:
    lines = "\n".join("    " + ln for ln in body.strip("\n").splitlines())
    return header + FN + lines + "\n"


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    parse_program(program("return 0.0"))  # the sandbox process is started once per test process


def check(tmp_path: Path, text: str, **kw) -> tuple[int, str]:
    path = tmp_path / "prog.py"
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    out = io.StringIO()
    peak = _peak_mib()
    t0 = time.perf_counter()
    rc = check_file(path, time_limit=kw.pop("time_limit", TIME_LIMIT), out=out, **kw)
    wall = time.perf_counter() - t0
    assert wall < CHECK_WALL_S, f"check took {wall:.1f} s"
    assert _peak_mib() - peak < PARENT_GROWTH_MIB, "the checking process grew"
    return rc, out.getvalue()


def rule_of(output: str) -> str | None:
    m = re.search(r"rule '([\w-]+)'", output)
    return m.group(1) if m else None


# no loop to tick and nothing allocated per line: only the deadline checked at every numpy call / operator stops them
STRAIGHT_NUMPY = "a = np.ones(10**6)\n" + "b = np.median(a)\n" * 3000 + "return 0.0"
STRAIGHT_OPS = "a = np.ones(10**6)\n" + "b = a @ a\n" * 6000 + "return 0.0"
HELPER_BOMB = "x = 0\nif get_grasping_cost_by_keypoint_idx({i}) {op} 1:\n    for i in range(10**6):\n        for j in range(10**6):\n            x = x + 1\nreturn x"

# (id, program text, rules that count as correct; "ACCEPT" for a benign look-alike)
CASES: list[tuple[str, str, set[str]]] = [
    # --- CPU-time bombs
    ("straight-line-numpy", program(STRAIGHT_NUMPY), {"timeout"}),
    ("straight-line-operators", program(STRAIGHT_OPS), {"timeout"}),
    ("svd-norm-repeated", program("a = np.ones((1000, 1000))\n" + "x = np.linalg.norm(a, ord=2)\n" * 20 + "return x"),
     {"size"}),
    ("max-key-median", program("return max(range(10**6), key=np.median)"), {"timeout"}),
    ("min-key-norm", program("return min(range(10**6), key=np.linalg.norm)"), {"timeout"}),
    ("sum-generator-of-numpy", program("return sum(np.median(np.ones(1000)) for i in range(10**6))"), {"timeout"}),
    ("nested-comprehension", program("return sum([sum([np.ones(100).sum() for j in range(1000)]) for i in range(1000)])"),
     {"timeout"}),
    ("max-over-10-million", program("return max(range(10**7))"), {"size"}),
    ("sum-of-a-million-arrays", program("return float(sum([np.zeros(1)] * 10**6)[0])"), {"size"}),
    ("sum-onto-an-array", program("return float(sum(range(10**6), np.zeros(1000))[0])"), {"size"}),
    ("max-of-a-million-arrays", program("return float(max([np.zeros(1)] * 10**6)[0])"), {"size"}),
    ("slow-but-within-the-limit", program("x = 0.0\nfor i in range(10):\n    x = x + np.median(np.ones(10**6))\n"
                                          "return x * 0.0"), {"slow"}),
    ("range-of-a-million-is-fine", program("r = range(10**6)\nreturn float(r[-1] + len(r)) * 0.0"), {"ACCEPT"}),
    # exactly at the size limit: never a 'size' refusal; its 10**6 comparisons take about SLOW_CALL_CPU on a
    # 2-core CI machine, so 'slow' is an honest answer there and an acceptance elsewhere
    ("max-over-a-million-is-not-too-big", program("return float(max(range(10**6))) * 0.0"), {"ACCEPT", "slow"}),
    # --- memory bombs, every allocation path
    ("ones-like-shape", program("return np.ones_like(keypoints, shape=(20000, 20000)).sum()"), {"size"}),
    ("zeros-like-positional-shape", program("return np.zeros_like(keypoints, None, None, True, (20000, 20000)).sum()"),
     {"size"}),
    ("zeros-like-positional-dtype-string", program("return np.zeros_like(keypoints, 'U9', 'K', True).sum()"),
     {"string"}),
    ("zeros-like-shape-keyword-float", program("return np.zeros_like(keypoints, dtype=float, shape=(9000, 9000)).sum()"),
     {"size"}),
    ("unicode-dtype", program("return np.ones(40, dtype='U20000000').size"), {"dtype"}),
    ("subarray-dtype", program("return np.zeros(3, dtype='(10000,10000)f8').size"), {"dtype"}),
    ("structured-dtype-list", program("return np.zeros(3, dtype=[('a', 'f8', (10000, 10000))]).size"), {"string"}),
    ("full-shape", program("return np.full((20000, 20000), 1.0).sum()"), {"size"}),
    ("linspace-array-endpoints", program("return np.linspace(np.zeros(20000), np.ones(20000), 20000).sum()"), {"size"}),
    ("eye", program("return np.eye(100000).sum()"), {"size"}),
    ("identity", program("return np.identity(50000).sum()"), {"size"}),
    ("arange-tiny-step", program("return np.arange(0.0, 1.0, 1e-9).sum()"), {"size"}),
    ("array-of-ranges", program("return np.array([range(10**6)] * 1000).sum()"), {"size"}),
    ("stack-copies", program("return np.stack([np.ones(10**6)] * 100).sum()"), {"size"}),
    ("shape-as-array", program("return np.zeros(np.array([100000, 100000])).sum()"), {"size"}),
    ("shape-2-to-40", program("return np.zeros((2**40, 2**40)).sum()"), {"size"}),
    ("fancy-index-range", program("return keypoints[range(10**6)].sum()"), {"size", "runtime"}),
    ("compare-broadcast", program("return (np.ones(10**6) < np.ones((1000, 1))).sum()"), {"size"}),
    ("lists-in-comprehension", program("acc = [[0.0] * 10**6 for i in range(1000)]\nreturn 0.0"), {"memory", "timeout"}),
    ("tolist-in-comprehension", program("acc = [np.ones(10**6).tolist() for i in range(100)]\nreturn 0.0"),
     {"memory", "timeout"}),
    ("repeat-tolist", program("return float(len(keypoints.tolist() * 10**7))"), {"size"}),
    # --- big integers
    ("np-power-bigint", program("return np.power(2**70, 10**100)"), {"size"}),
    ("np-multiply-bigint", program("x = 2**2000\nreturn np.multiply(np.multiply(x, x), x)"), {"size"}),
    ("numpy-int-pow", program("n = np.sum(np.ones(3, dtype='int'))\nreturn n ** (10**6)"), {"size"}),
    ("array-times-bigint", program("return (keypoints[0] * 2**100).sum()"), {"size"}),
    ("return-10-pow-400", program("return 10**400"), {"return-type"}),
    ("int-over-4096-bits", program("return 10**1300 * 0.0"), {"size"}),
    ("int-literal-4000-digits", program("return " + "9" * 4000 + " * 0.0"), {"constant"}),
    ("float-of-bigint", program("x = 2**2000\nreturn float(x * x)"), {"runtime"}),
    ("bigint-pow-refused-before-computing", program("return float(2**4000)"), {"size"}),
    # --- recursion and names bound in comprehensions
    ("comprehension-name-recursion", program(
        "f = [stage1_subgoal_constraint1 for stage1_subgoal_constraint1 in [0]]\n"
        "return stage1_subgoal_constraint1(end_effector, keypoints)"), {"function-reference"}),
    ("comprehension-name-leak", program("y = [x for x in [0]]\nreturn x"), {"unknown-name"}),
    ("call-another-function", HEADER + FN + "    return stage1_path_constraint1(end_effector, keypoints)\n"
     "def stage1_path_constraint1(end_effector, keypoints):\n    return stage1_subgoal_constraint1(end_effector, "
     "keypoints)\n", {"function-reference"}),
    ("lambda-recursion", program("f = lambda g: g(g)\nreturn f(f)"), {"node-type"}),
    ("default-argument", HEADER + "def stage1_subgoal_constraint1(end_effector, keypoints, f=abs):\n    return 0\n",
     {"signature"}),
    ("comprehension-shadows-builtin", program("return sum([abs for abs in range(3)])"), {"shadowing"}),
    # --- dunder / attribute escapes
    ("dunder-via-T", program("return keypoints.T.__class__"), {"underscore-attribute"}),
    ("np-function-attribute", program("return np.linalg.norm.T"), {"np-attribute"}),
    ("helper-attribute", program("return get_grasping_cost_by_keypoint_idx.tolist()"), {"runtime"}),
    ("getattr-name", program("return getattr(keypoints, '__class__')"), {"unknown-name", "string"}),
    # --- format strings
    ("format-kwarg-string", program("return np.round(keypoints, decimals='{0.__class__}').sum()"), {"dtype"}),
    ("norm-ord-string", program("return np.linalg.norm(keypoints, ord='%s%s%s%s')"), {"dtype"}),
    ("percent-format", program("return len('%s' % keypoints)"), {"string"}),
    # --- grasp-helper-dependent bombs (check calls with several helper values)
    ("helper-1-bomb", program(HELPER_BOMB.format(i=0, op="==")), {"timeout"}),
    ("helper-0-at-1-bomb", program(HELPER_BOMB.format(i=1, op="<")), {"timeout"}),
    ("helper-held-bomb", "num_stages = 2\ngrasp_keypoints = [2, -1]\nrelease_keypoints = [-1, 2]\n" + FN.replace(
        "stage1_subgoal", "stage1_subgoal") + "    return 0.0\ndef stage2_path_constraint1(end_effector, keypoints):\n"
     "    x = 0.0\n    if get_grasping_cost_by_keypoint_idx(2) + get_grasping_cost_by_keypoint_idx(3) == 1:\n"
     "        if get_grasping_cost_by_keypoint_idx(2) == 0:\n            for i in range(10**6):\n"
     "                for j in range(10**6):\n                    x = x + 1\n    return x\n", {"timeout"}),
    # --- non-finite / non-scalar returns
    ("return-inf", program("return np.inf"), {"return-type"}),
    ("return-nan", program("return np.divide(0.0, 0.0)"), {"return-type"}),
    ("return-overflow", program("return 1e308 * 10"), {"return-type"}),
    ("return-vector", program("return np.ones(2)"), {"return-type"}),
    ("return-list", program("return [1.0]"), {"return-type"}),
    ("return-nothing", program("x = 1.0"), {"return-type"}),
    ("return-generator", program("return (x for x in range(3))"), {"return-type"}),
    ("return-one-element-array-is-fine", program("return np.array([0.5])"), {"ACCEPT"}),
    # --- deep nesting
    ("sum-400-terms", program("return " + "+".join(["keypoints[0][0]"] * 400)), {"depth"}),
    ("unary-chain", program("return " + "-" * 20000 + "1.0"), {"syntax", "depth"}),
    ("nested-lists", program("return len(" + "[" * 150 + "]" * 150 + ")"), {"depth"}),
    ("nested-ifs", program("".join("    " * i + "if 1:\n" for i in range(120)) + "    " * 120 + "x = 1\nreturn 0.0"),
     {"syntax", "depth"}),
    # --- huge literals
    ("index-10-pow-12", program("return keypoints[10**12][0]"), {"keypoint-index"}),
    ("index-literal-huge", program("return keypoints[1000000000000][0]"), {"keypoint-index"}),
    ("grasp-list-huge", "num_stages = 1\ngrasp_keypoints = [1000000000000]\nrelease_keypoints = [-1]\n"
     + FN + "    return 0.0\n", {"keypoint-index"}),
    ("helper-index-huge", program("return get_grasping_cost_by_keypoint_idx(10**9)"), {"keypoint-index"}),
    ("loop-index-huge", program("x = 0.0\nfor i in range(10**6):\n    x = x + keypoints[i][0]\nreturn x"),
     {"keypoint-index"}),
    ("loop-index-4-to-6-is-fine", program("x = 0.0\nfor i in range(4, 6):\n    x = x + keypoints[i][0]\nreturn x"),
     {"ACCEPT"}),
    ("source-300k", HEADER + "#" * 300_000 + "\n" + FN + "    return 0.0\n", {"size"}),
    # --- generators
    ("generator-into-numpy", program("g = (np.ones(10**6) for i in range(10**6))\nreturn np.sum(g)"), {"argument"}),
    ("generator-of-big-arrays", program("return max((np.ones(10**6).sum() for i in range(10**6)))"),
     {"memory", "timeout"}),
    ("generator-self-reference", program("g = (y for y in g)\nreturn 0.0"), {"runtime"}),
    # --- exceptions with huge messages are cut short
    ("huge-broadcast-message", program("return (np.ones((1,) * 32) + np.ones((2,) * 31 + (3,))).sum()"),
     {"size", "runtime"}),
]


def test_at_least_40_hostile_programs() -> None:
    assert sum(1 for _, _, want in CASES if "ACCEPT" not in want) >= 40
    assert len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("text,want", [(c[1], c[2]) for c in CASES], ids=[c[0] for c in CASES])
def test_check_answers_quickly_and_names_the_rule(tmp_path: Path, text: str, want: set[str]) -> None:
    rc, out = check(tmp_path, text)
    if "ACCEPT" in want and (rc == 0 or want == {"ACCEPT"}):
        assert rc == 0 and "ACCEPTED" in out, out
        return
    assert rc == 1 and "REJECTED" in out, out
    assert rule_of(out) in want, out
    assert len(out) < 1500, "the message is cut short"
    if "(sample call:" in out:
        assert re.search(r"stage\d+_\w+ line \d+: rule", out), f"a runtime refusal names the function and line: {out}"
    else:
        assert re.search(r"prog\.py(:\d+)?( in stage\d+_\w+)?: rule", out), out


def test_origin_with_terminal_escapes_is_cleaned() -> None:
    with pytest.raises(ConstraintError) as info:
        parse_program(program("return keypoints.__class__"), origin="evil\x1b[2J\x07\nname")
    assert "\x1b" not in str(info.value) and "\x07" not in str(info.value) and "\n" not in str(info.value)


def test_docstring_is_cleaned_and_cut_in_describe() -> None:
    doc = "\x1b[31m" + "x" * 5000
    prog = parse_program(HEADER + FN + f'    """{doc}"""\n    return 0.0\n')
    text = prog.describe()
    assert "\x1b" not in text and len(text) < 1000


def test_not_utf8_file_is_a_rule_error(tmp_path: Path) -> None:
    rc, out = check(tmp_path, b"num_stages = 1\n\xff\xfe\n")
    assert rc == 1 and rule_of(out) == "file", out


def test_no_state_survives_between_calls() -> None:
    text = HEADER + FN + "    keypoints[0] = keypoints[0] * 0 + 1e9\n    end_effector[0] = 7.0\n    return keypoints[0][0]\n" \
        "def stage1_path_constraint1(end_effector, keypoints):\n    return keypoints[0][0] + end_effector[0]\n"
    prog = parse_program(text)
    kp = np.zeros((2, 3))
    a = prog.constraints[0](np.zeros(3), kp)
    b = prog.constraints[1](np.zeros(3), kp)
    assert a == 1e9 and b == 0.0 and not kp.any()


BOMB_OUTSIDE_THE_BOX = ("x = 0.0\nif keypoints[0][0] > 0.4:\n    for i in range(10**6):\n        for j in range(10**6):\n"
                        "            x = x + 1\nreturn np.linalg.norm(keypoints[1] - keypoints[0]) * 0.0")


def test_a_bomb_that_passes_check_is_quarantined_and_a_planning_loop_finishes() -> None:
    """Goes off only for keypoints outside the sample box: check accepts it; at run time it
    times out twice, is quarantined, and every later call is refused at once."""
    prog = parse_program(program(BOMB_OUTSIDE_THE_BOX))
    c = prog.constraints[0]
    kp = np.array([[0.5, 0.0, 0.3], [0.5, 0.0, 0.4]])
    t0 = time.perf_counter()
    errors = []
    for _ in range(500):  # what a planner does: call, count a failure as a violated constraint, go on
        try:
            c(np.zeros(3), kp, time_limit=0.2)
        except ConstraintError as exc:
            errors.append(exc)
    assert time.perf_counter() - t0 < 5.0
    assert isinstance(errors[0], ConstraintTimeout) and errors[0].line is not None
    assert all(isinstance(e, ConstraintQuarantined) for e in errors[2:])
    assert prog.quarantined and "timeout" in prog.quarantined
    with pytest.raises(ConstraintQuarantined):
        prog.evaluate(prog.constraints, np.zeros((3, 3)), np.zeros((2, 3)))


def test_a_plan_with_a_hostile_program_completes() -> None:
    """The real planner, a path constraint that passes check and stalls on the planner's keypoints."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "planning"))
    from planning_helpers import build_scene, pose

    from hybridgen.planning import PathPlanner

    prog = parse_program(program(BOMB_OUTSIDE_THE_BOX).replace("stage1_subgoal", "stage1_path"))
    c = prog.constraints[0]
    calls = {"errors": 0}

    def cost(end_effector, keypoints):  # what planning.replan wraps program functions in
        try:
            return c(end_effector, keypoints, time_limit=0.2)
        except ConstraintError:
            calls["errors"] += 1
            return 1.0

    kp = np.array([[0.5, -0.25, 0.39], [0.5, -0.25, 0.31]])
    t0 = time.perf_counter()
    res = PathPlanner().plan(pose(0.5, -0.25, 0.35), pose(0.5, 0.25, 0.35), build_scene(held=True),
                             constraints=[cost], keypoints=kp, held_keypoints=[0, 1])
    assert time.perf_counter() - t0 < 60.0
    assert not res.success and calls["errors"] > 2
    assert prog.quarantined


def test_each_call_error_is_typed_with_function_and_line() -> None:
    prog = parse_program(program("x = keypoints[0][0]\nif x > 5:\n    return 1 / 0\nreturn x * 0.0"))
    with pytest.raises(ConstraintCallError) as info:
        prog.constraints[0](np.zeros(3), np.full((1, 3), 9.0))
    err = info.value
    assert (err.function, err.line, err.rule) == ("stage1_subgoal_constraint1", 7, "runtime")
    assert "ZeroDivisionError" in str(err)


def test_a_program_slow_only_at_run_time_is_quarantined() -> None:
    """Within its time limit, but ~100 ms of CPU a call (twice SLOW_CALL_CPU; 10 medians were 31-42 ms here,
    under the threshold on a fast core) outside the sample box: refused after MAX_SLOW_CALLS."""
    from hybridgen.constraints.isolation import MAX_SLOW_CALLS

    slow = "x = 0.0\nif keypoints[0][0] > 0.4:\n    for i in range(30):\n        x = x + np.median(np.ones(10**6))\n" \
           "return x * 0.0"
    prog = parse_program(program(slow))
    c = prog.constraints[0]
    kp = np.array([[0.5, 0.0, 0.3]])
    t0 = time.perf_counter()
    done = 0
    with pytest.raises(ConstraintQuarantined):
        for _ in range(10 * MAX_SLOW_CALLS):
            assert c(np.zeros(3), kp) == 0.0
            done += 1
    assert done == MAX_SLOW_CALLS and "CPU" in prog.quarantined
    assert time.perf_counter() - t0 < 30
