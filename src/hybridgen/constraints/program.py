"""A checked constraint program: typed stages with sub-goal/path callables and grasp lists.

The ReKep format the HybridGen prompt asks for is a Python module: ``num_stages``,
``grasp_keypoints``, ``release_keypoints`` and functions
``stage{i}_{subgoal|path}_constraint{j}(end_effector, keypoints)`` returning a cost that is
satisfied when <= 0. The module is never executed: assignments are read as literals, the
functions go through the sandbox, and the result is validated for consistency so the
planner can rely on its shape.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import ConstraintRuleError
from .sandbox import ARGS, DEFAULT_TIME_LIMIT, HELPER, SandboxModule, parse_source

FUNC_RE = re.compile(r"^stage(\d+)_(subgoal|path)_constraint(\d+)$")
VARIABLES = ("num_stages", "grasp_keypoints", "release_keypoints")
MAX_STAGES = 32


@dataclass(frozen=True)
class Constraint:
    """One sandboxed cost function; ``cost <= 0`` means satisfied."""

    name: str
    stage: int
    kind: str  # "subgoal" | "path"
    index: int
    line: int
    doc: str
    module: SandboxModule = field(repr=False, compare=False)

    def __call__(self, end_effector: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None, time_limit: float | None = None) -> float:
        limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
        return self.module.call(self.name, end_effector, keypoints, grasp_cost=grasp_cost, time_limit=limit)


@dataclass(frozen=True)
class Stage:
    """One stage (1-based index) with its constraints and grasp/release keypoints (-1: none)."""

    index: int
    subgoals: tuple[Constraint, ...]
    paths: tuple[Constraint, ...]
    grasp_keypoint: int
    release_keypoint: int

    @property
    def is_grasp(self) -> bool:
        return self.grasp_keypoint >= 0


@dataclass(frozen=True)
class ConstraintProgram:
    """A program that passed the sandbox and the consistency rules."""

    num_stages: int
    stages: tuple[Stage, ...]
    grasp_keypoints: tuple[int, ...]
    release_keypoints: tuple[int, ...]
    max_keypoint_index: int  # largest keypoint index the program refers to (-1: none)
    source_text: str = field(repr=False)
    origin: str = "<program>"

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        return tuple(c for s in self.stages for c in s.subgoals + s.paths)

    def check_keypoints(self, num_keypoints: int) -> None:
        """Raise when the program refers to a keypoint index the scene does not have."""
        if self.max_keypoint_index >= num_keypoints:
            raise ConstraintRuleError("keypoint-index", f"program uses keypoint {self.max_keypoint_index} "
                                      f"but the scene has {num_keypoints} keypoints", None, None, self.origin)

    def call_all(self, end_effector: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None,
                 time_limit: float | None = None) -> dict[str, float]:
        """Every constraint's cost at one configuration (each call under the time limit)."""
        return {c.name: c(end_effector, keypoints, grasp_cost=grasp_cost, time_limit=time_limit)
                for c in self.constraints}

    def describe(self) -> str:
        """Multi-line human-readable summary of the stages."""
        lines = [f"constraint program {self.origin}: {self.num_stages} stages, "
                 f"keypoints used up to index {self.max_keypoint_index}"]
        for s in self.stages:
            tags = []
            if s.is_grasp:
                tags.append(f"grasp keypoint {s.grasp_keypoint}")
            if s.release_keypoint >= 0:
                tags.append(f"release keypoint {s.release_keypoint} at end")
            lines.append(f"  stage {s.index}" + (f" [{', '.join(tags)}]" if tags else ""))
            for c in s.subgoals + s.paths:
                lines.append(f"    {c.kind:<7} {c.name}: {c.doc or '(no docstring)'}")
        return "\n".join(lines)


def extract_code(text: str) -> str:
    """The Python block of a model answer (```python fence, bare fence, or the raw text)."""
    blocks = re.findall(r"```[ \t]*(?:python|py)?[ \t]*\n(.*?)```", text, flags=re.S | re.I)
    if blocks:
        return max(blocks, key=len)
    return text


def _literal(node: ast.Assign, name: str, source: str) -> object:
    try:
        return ast.literal_eval(node.value)
    except (ValueError, TypeError, SyntaxError, RecursionError):
        raise ConstraintRuleError("literal", f"{name} must be a literal int / list of ints", node.lineno,
                                  None, source) from None


def _int_list(value: object, name: str, n: int, line: int, source: str) -> tuple[int, ...]:
    ok = isinstance(value, (list, tuple)) and all(type(v) is int and v >= -1 for v in value)
    if not ok:
        raise ConstraintRuleError("list-type", f"{name} must be a list of ints >= -1, got {value!r}", line,
                                  None, source)
    if len(value) != n:
        raise ConstraintRuleError("list-length", f"{name} has {len(value)} entries but num_stages = {n}", line,
                                  None, source)
    return tuple(value)


def _split_module(tree: ast.Module, source: str) -> tuple[dict[str, ast.Assign], list[ast.FunctionDef]]:
    """Sort module statements into the three variables and the constraint functions."""
    assigns: dict[str, ast.Assign] = {}
    funcs: dict[str, ast.FunctionDef] = {}
    for node in tree.body:
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            continue
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
            if name not in VARIABLES:
                raise ConstraintRuleError("module-statement", f"only {VARIABLES} may be assigned at module level, "
                                          f"not {name!r}", node.lineno, None, source)
            if name in assigns:
                raise ConstraintRuleError("duplicate", f"{name} is assigned twice", node.lineno, None, source)
            assigns[name] = node
        elif isinstance(node, ast.FunctionDef):
            if not FUNC_RE.match(node.name):
                raise ConstraintRuleError("function-name", f"function {node.name!r} does not match "
                                          "stage{i}_{subgoal|path}_constraint{j}", node.lineno, node.name, source)
            if node.name in funcs:
                raise ConstraintRuleError("duplicate", f"{node.name} is defined twice", node.lineno, node.name, source)
            funcs[node.name] = node
        else:
            raise ConstraintRuleError("module-statement", f"{type(node).__name__} is not allowed at module level "
                                      "(only the three variables, constraint functions and strings)",
                                      node.lineno, None, source)
    for name in VARIABLES:
        if name not in assigns:
            raise ConstraintRuleError("missing", f"the program does not define {name}", None, None, source)
    return assigns, list(funcs.values())


def _check_grasp_release(grasp: tuple[int, ...], release: tuple[int, ...], line: int, source: str) -> None:
    """A keypoint is released only after it was grasped; one object is held at a time."""
    held: int | None = None
    for i, (g, r) in enumerate(zip(grasp, release), start=1):
        if g >= 0:
            if held is not None:
                raise ConstraintRuleError("one-object", f"stage {i} grasps keypoint {g} while keypoint {held} is "
                                          "still held", line, None, source)
            held = g
        if r >= 0:
            if held != r:
                raise ConstraintRuleError("release-order", f"stage {i} releases keypoint {r}, which is not held "
                                          "(a release must follow its grasp)", line, None, source)
            if g == r:
                raise ConstraintRuleError("release-order", f"stage {i} grasps and releases keypoint {r} in the "
                                          "same stage", line, None, source)
            held = None


def _max_keypoint(funcs: list[ast.FunctionDef], grasp: tuple[int, ...], release: tuple[int, ...]) -> int:
    """Largest constant keypoint index in ``keypoints[i]``, helper calls and the lists."""
    best = max([-1, *grasp, *release])
    for fn in funcs:
        for node in ast.walk(fn):
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id == ARGS[1]:
                for c in ast.walk(node.slice):
                    if isinstance(c, ast.Constant) and type(c.value) is int:
                        best = max(best, c.value)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == HELPER:
                for a in node.args:
                    if isinstance(a, ast.Constant) and type(a.value) is int:
                        best = max(best, a.value)
    return best


def _build_stages(funcs: list[ast.FunctionDef], module: SandboxModule, grasp: tuple[int, ...],
                  release: tuple[int, ...], source: str) -> tuple[Stage, ...]:
    n = len(grasp)
    buckets: dict[tuple[int, str], list[Constraint]] = {}
    for fn in funcs:
        m = FUNC_RE.match(fn.name)
        stage, kind, j = int(m.group(1)), m.group(2), int(m.group(3))
        if not 1 <= stage <= n:
            raise ConstraintRuleError("stage-range", f"stage {stage} is outside 1..num_stages={n}", fn.lineno,
                                      fn.name, source)
        c = Constraint(fn.name, stage, kind, j, fn.lineno, ast.get_docstring(fn) or "", module)
        buckets.setdefault((stage, kind), []).append(c)
    stages = []
    for i in range(1, n + 1):
        subs = tuple(sorted(buckets.get((i, "subgoal"), []), key=lambda c: c.index))
        paths = tuple(sorted(buckets.get((i, "path"), []), key=lambda c: c.index))
        if grasp[i - 1] >= 0 and len(subs) != 1:
            raise ConstraintRuleError("grasp-subgoal", f"grasp stage {i} must have exactly one sub-goal "
                                      f"constraint, found {len(subs)}", subs[1].line if len(subs) > 1 else None,
                                      subs[1].name if len(subs) > 1 else None, source)
        stages.append(Stage(i, subs, paths, grasp[i - 1], release[i - 1]))
    return tuple(stages)


def parse_program(text: str, origin: str = "<program>") -> ConstraintProgram:
    """Check and compile program text (a model answer with fences is accepted)."""
    code = extract_code(text)
    tree = parse_source(code, origin)
    assigns, funcs = _split_module(tree, origin)
    num = _literal(assigns["num_stages"], "num_stages", origin)
    line = assigns["num_stages"].lineno
    if type(num) is not int or not 1 <= num <= MAX_STAGES:
        raise ConstraintRuleError("num-stages", f"num_stages must be an int in 1..{MAX_STAGES}, got {num!r}",
                                  line, None, origin)
    grasp = _int_list(_literal(assigns["grasp_keypoints"], "grasp_keypoints", origin), "grasp_keypoints", num,
                      assigns["grasp_keypoints"].lineno, origin)
    release = _int_list(_literal(assigns["release_keypoints"], "release_keypoints", origin), "release_keypoints",
                        num, assigns["release_keypoints"].lineno, origin)
    _check_grasp_release(grasp, release, assigns["release_keypoints"].lineno, origin)
    module = SandboxModule(funcs, origin)
    stages = _build_stages(funcs, module, grasp, release, origin)
    return ConstraintProgram(num, stages, grasp, release, _max_keypoint(funcs, grasp, release), code, origin)


def load_program(path: str | Path) -> ConstraintProgram:
    """Parse a program file (``.py`` or a saved model answer)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConstraintRuleError("file", f"cannot read {p}: {exc.strerror}", None, None, str(p)) from None
    return parse_program(text, origin=str(p))
