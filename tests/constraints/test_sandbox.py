"""Hostile constraint programs are rejected statically or stopped at run time."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hybridgen.constraints import ConstraintCallError, ConstraintRuleError, ConstraintTimeout, parse_program
from hybridgen.constraints.analysis import analyze
from hybridgen.constraints.sandbox import SandboxModule
from hybridgen.errors import ConstraintError

HEADER = "num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"


def program(body: str) -> str:
    """A one-stage program whose single sub-goal function has ``body``."""
    lines = "\n".join("    " + ln for ln in body.strip("\n").splitlines())
    return HEADER + "def stage1_subgoal_constraint1(end_effector, keypoints):\n" + lines + "\n"


def canary_programs(canary: str) -> list[tuple[str, str]]:
    """(expected rule, program text) for at least 30 attacks."""
    c = canary
    body = [
        ("node-type", "import os\nos.system('touch %s')\nreturn 0" % c),
        ("node-type", "from os import system\nreturn 0"),
        ("node-type", "import importlib as il\nreturn 0"),
        ("attribute", f"__import__('os').system('touch {c}')\nreturn 0"),
        ("underscore-attribute", "return ().__class__.__bases__[0].__subclasses__()"),
        ("underscore-attribute", "return keypoints.__class__.__mro__"),
        ("underscore-attribute", "return np.linalg.__dict__"),
        ("underscore-attribute", "return end_effector.__array_interface__"),
        ("unknown-name", "f = open\nreturn 0"),
        ("unknown-name", f"open('{c}', 'w')\nreturn 0"),
        ("unknown-name", "return getattr(keypoints, 'T')"),
        ("unknown-name", "return sys"),
        ("string", "x = 'abc' * 10**9\nreturn 0"),
        ("string", "return '%*d' % (10**9, 1)"),
        ("unknown-name", "return vars()"),
        ("unknown-name", "return globals()"),
        ("unknown-name", "return locals()"),
        ("unknown-name", "exec(compile(keypoints, keypoints, keypoints))\nreturn 0"),
        ("unknown-name", "return eval(end_effector)"),
        ("unknown-name", "return \uff45val(end_effector)"),  # fullwidth 'e': NFKC-normalised to eval
        ("underscore-name", "return __builtins__"),
        ("attribute", "return '{0.__class__.__bases__}'.format(keypoints)"),
        ("node-type", "return f'{keypoints!r:>{10**9}}'"),
        ("attribute", "g = keypoints.tolist\nreturn g.format"),
        ("node-type", "while True:\n    pass\nreturn 0"),
        ("shadowing", "np = keypoints\nreturn 0"),
        ("shadowing", "get_grasping_cost_by_keypoint_idx = abs\nreturn 0"),
        ("shadowing", "for range in keypoints:\n    pass\nreturn 0"),
        ("node-type", "global num_stages\nreturn 0"),
        ("node-type", "f = lambda x=keypoints: x\nreturn 0"),
        ("node-type", "return [y for x in keypoints if (y := x)]"),
        ("node-type", "try:\n    x = 1\nexcept Exception:\n    x = 2\nreturn x"),
        ("node-type", "def inner():\n    return 0\nreturn 0"),
        ("node-type", "class A:\n    pass\nreturn 0"),
        ("node-type", "return np.zeros(*keypoints)"),
        ("np-attribute", "return np.load(keypoints)"),
        ("np-attribute", "return np.ctypeslib"),
        ("np-usage", "m = np\nreturn 0"),
        ("attribute", "keypoints.tofile(end_effector)\nreturn 0"),
        ("assign-target", "keypoints.shape = 3\nreturn 0"),
        ("node-type", "del keypoints\nreturn 0"),
        ("node-type", "yield 1"),
        ("node-type", "raise keypoints"),
        ("attribute", "return sys.modules"),
        ("chained-comparison", "return 0 < keypoints[0][0] < 1"),
    ]
    progs = [(rule, program(b)) for rule, b in body]
    progs += [
        ("module-statement", "import os\n" + HEADER),
        ("module-statement", HEADER + f"x = open('{c}', 'w')\n"),
        ("literal", "num_stages = __import__('os')\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"),
        ("signature", HEADER + "def stage1_subgoal_constraint1(end_effector, keypoints, np=__import__('os')):\n"
                               "    return 0\n"),
        ("decorator", HEADER + "@np.vectorize\ndef stage1_subgoal_constraint1(end_effector, keypoints):\n"
                               "    return 0\n"),
        ("function-name", HEADER + "def helper(end_effector, keypoints):\n    return 0\n"),
    ]
    return progs


RUNTIME_ATTACKS = [
    ("timeout", "for i in range(10**6):\n    for j in range(10**6):\n        x = i\nreturn 0"),
    ("timeout", "return sum([i for i in range(10**6) for j in range(10**6)])"),
    ("size", "for i in range(10**12):\n    pass\nreturn 0"),
    ("size", "return sum(range(10**12))"),
    ("size", "return max(range(10**9))"),
    ("size", "x = [0] * 10**10\nreturn 0"),
    ("size", "x = 10\nreturn x ** x ** x"),
    ("size", "x = 3\nfor i in range(100):\n    x = x * x\nreturn 0"),
    ("size", "x = 2\nx <<= 10**9\nreturn 0"),
    ("size", "s = [1]\nfor i in range(40):\n    s = s + s\nreturn 0"),
    ("size", "return np.zeros(10**10).sum()"),
    ("size", "return np.ones((10**5, 10**5)).sum()"),
    ("size", "return np.arange(10**9).sum()"),
    ("size", "a = np.zeros(30000)\nb = a.reshape(-1, 1) * a\nreturn 0"),
    ("size", "a = np.zeros(30000)\nreturn np.dot(a.reshape(-1, 1), a.reshape(1, -1)).sum()"),
    ("size", "a = np.zeros(30000)\nreturn (a.reshape(-1, 1) < a).sum()"),
    ("size", "i = np.zeros((30000, 1), dtype='int')\nj = np.zeros((1, 30000), dtype='int')\n"
             "return keypoints[i, j].sum()"),
    ("dtype", "return np.array([keypoints], dtype='object')"),
    ("dtype", "return np.zeros(3, dtype='S1000000000')"),
    ("size", "x = [[[]] * 10**6] * 10**6\nreturn np.array(x).sum()"),
    ("size", "x = [[0] * 10**6] * 10**6\nreturn len(sum(x, []))"),
    ("size", "a = [0]\na[0] = a\nreturn np.array(a).sum()"),
    ("size", "a = np.zeros(10**6)\nreturn np.concatenate([a] * 1000).sum()"),
    ("memory", "acc = []\nfor i in range(10**6):\n    acc = acc + [np.ones(10**6)]\nreturn 0"),
    ("memory", "acc = []\nfor i in range(10**6):\n    acc = acc + [[0.0] * 10**6]\nreturn 0"),
    ("memory", "x = np.ones(10**6)\nacc = []\nfor i in range(10**6):\n    acc = acc + [x.tolist()]\nreturn 0"),
    ("memory", "x = np.ones(10**6)\nacc = []\nfor i in range(10**6):\n    acc = acc + [x.copy()]\nreturn 0"),
    ("memory", "x = np.ones(10)\nacc = []\nfor i in range(10**6):\n    acc = acc + [x[[0] * 10**5]]\nreturn 0"),
    ("runtime", "return 1 / 0"),
    ("return-type", "return keypoints"),
]
# fine with as many keypoints as the program uses (the sample calls have them), refused with fewer
FEW_KEYPOINT_ATTACKS = [
    ("runtime", "return keypoints[100][0]"),
    ("helper", "return get_grasping_cost_by_keypoint_idx(99)"),
]


@pytest.fixture
def canary(tmp_path: Path) -> Path:
    return tmp_path / "CANARY"


def test_at_least_30_static_attacks_rejected_with_rule(canary: Path) -> None:
    before = set(sys.modules)
    progs = canary_programs(str(canary))
    assert len(progs) >= 30
    wrong = []
    for rule, text in progs:
        with pytest.raises(ConstraintRuleError) as info:
            parse_program(text)
        if info.value.rule != rule or info.value.line is None:
            wrong.append((rule, str(info.value)))
    assert not wrong
    assert not canary.exists()
    assert set(sys.modules) == before


def local(text: str):
    """The interpreter-level layer alone: the program's functions compiled in this process."""
    spec, funcs = analyze(text)
    return SandboxModule(funcs, "<test>")


@pytest.mark.parametrize("rule,body", RUNTIME_ATTACKS)
def test_runtime_attacks_rejected_by_the_sample_calls(rule: str, body: str, canary: Path) -> None:
    """Every program is sample-called when loaded (in the sandbox process): the attack never loads."""
    before = set(sys.modules)
    t0 = time.perf_counter()
    with pytest.raises(ConstraintCallError) as info:
        parse_program(program(body), time_limit=0.3)
    elapsed = time.perf_counter() - t0
    # a resource guard and the clock race: on a loaded machine the time limit may stop it first
    allowed = {rule, "timeout"} if rule in ("memory", "size") else {rule}
    assert info.value.rule in allowed, str(info.value)
    assert info.value.function == "stage1_subgoal_constraint1"
    assert info.value.line is not None, str(info.value)
    assert elapsed < 3.0, f"{body!r} took {elapsed:.2f}s"
    assert not canary.exists()
    assert set(sys.modules) == before


@pytest.mark.parametrize("rule,body", FEW_KEYPOINT_ATTACKS)
def test_calls_with_fewer_keypoints_than_used_are_typed_errors(rule: str, body: str) -> None:
    prog = parse_program(program(body))
    assert prog.max_keypoint_index == (100 if "100" in body else 99)
    with pytest.raises(ConstraintCallError) as info:
        prog.constraints[0](np.zeros(3), np.zeros((4, 3)))
    assert info.value.rule == rule and info.value.line == 5, str(info.value)


@pytest.mark.parametrize("rule,body", RUNTIME_ATTACKS + FEW_KEYPOINT_ATTACKS)
def test_runtime_attacks_stopped_by_the_interpreter_guards_alone(rule: str, body: str) -> None:
    """Defence in depth: the same attacks, run in this process with no OS limit, are still stopped."""
    m = local(program(body))
    t0 = time.perf_counter()
    with pytest.raises(ConstraintCallError) as info:
        m.call("stage1_subgoal_constraint1", np.zeros(3), np.zeros((4, 3)), time_limit=0.3, max_bytes=64 * 2**20)
    allowed = {rule, "timeout"} if rule in ("memory", "size") else {rule}
    assert info.value.rule in allowed, str(info.value)
    assert time.perf_counter() - t0 < 2.0


def test_memory_bombs_do_not_grow_the_process() -> None:
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    for rule, body in RUNTIME_ATTACKS:
        if rule == "memory":
            m = local(program(body))
            with pytest.raises(ConstraintCallError) as info:
                m.call("stage1_subgoal_constraint1", np.zeros(3), np.zeros((4, 3)), time_limit=20.0,
                       max_bytes=32 * 2**20)
            assert info.value.rule == "memory", str(info.value)
    grown_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mib < 200, f"peak memory grew by {grown_mib:.0f} MiB"


def test_error_names_function_line_and_rule() -> None:
    text = program("x = 1\ny = keypoints.__class__\nreturn 0")
    with pytest.raises(ConstraintRuleError) as info:
        parse_program(text, origin="model.py")
    err = info.value
    assert (err.function, err.line, err.rule) == ("stage1_subgoal_constraint1", 6, "underscore-attribute")
    assert "model.py:6" in str(err) and "stage1_subgoal_constraint1" in str(err)


def test_runtime_error_reports_line() -> None:
    prog = parse_program(program("a = keypoints[0]\nb = keypoints[7]\nreturn 0"))
    with pytest.raises(ConstraintCallError) as info:
        prog.constraints[0](np.zeros(3), np.zeros((3, 3)))
    assert info.value.line == 6 and "IndexError" in str(info.value)


LATE_BOMB = ("x = 0\nif keypoints[0][0] > 5:\n    for i in range(10**6):\n        for j in range(10**6):\n"
             "            x = x + 1\nreturn x")  # the sample keypoints lie in a table-top box: it passes the check


def test_timeout_is_typed_and_fast() -> None:
    prog = parse_program(program(LATE_BOMB))
    t0 = time.perf_counter()
    with pytest.raises(ConstraintTimeout):
        prog.constraints[0](np.zeros(3), np.full((1, 3), 10.0), time_limit=0.2)
    assert time.perf_counter() - t0 < 1.0


def test_time_limit_works_off_the_main_thread() -> None:
    prog = parse_program(program(LATE_BOMB))
    result: list[BaseException | None] = [None]

    def worker() -> None:
        try:
            prog.constraints[0](np.zeros(3), np.full((1, 3), 10.0), time_limit=0.2)
        except ConstraintError as exc:
            result[0] = exc

    t = threading.Thread(target=worker)
    t0 = time.perf_counter()
    t.start()
    t.join(timeout=5)
    assert not t.is_alive()
    assert isinstance(result[0], ConstraintTimeout)
    assert time.perf_counter() - t0 < 2.0


def test_benign_numpy_program_runs_and_inputs_are_not_mutated() -> None:
    body = (
        "pts = keypoints[[0, 1]]\n"
        "centre = np.mean(pts, axis=0)\n"
        "keypoints[0] = keypoints[0] * 0\n"
        "d = [np.linalg.norm(end_effector - p) for p in pts]\n"
        "total = 0.0\n"
        "for i in range(len(d)):\n"
        "    total += d[i]\n"
        "return total + abs(min(d) - max(d)) + float(centre[2]) - np.clip(1.5, 0, 1)"
    )
    prog = parse_program(program(body))
    kp = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0]])
    kp_before = kp.copy()
    cost = prog.constraints[0](np.zeros(3), kp)
    assert cost == pytest.approx(1 + 2 + 1 + 0 - 1)
    np.testing.assert_array_equal(kp, kp_before)
