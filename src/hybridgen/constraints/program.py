"""A checked constraint program: typed stages with sub-goal/path callables and grasp lists.

The ReKep format the HybridGen prompt asks for is a Python module: ``num_stages``,
``grasp_keypoints``, ``release_keypoints`` and functions
``stage{i}_{subgoal|path}_constraint{j}(end_effector, keypoints)`` returning a cost that is
satisfied when <= 0.

:func:`parse_program` is the one way in, whatever the program's origin (a model answer, a
cache entry, an HDF5 attribute, a user's file, a pickled context): the text is checked,
compiled and sample-called inside a sandbox process (``isolation.py``) and the functions
stay there; the calling process never parses or runs the program's code. ``origin`` is a
label for messages only: it never changes what is checked or how.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import guards as G
from . import isolation
from .analysis import MAX_STAGES, VARIABLES, ProgramSpec  # noqa: F401 - re-exported
from .errors import ConstraintRuleError
from .sandbox import DEFAULT_TIME_LIMIT, FUNC_RE

MAX_ANSWER_CHARS = 1_000_000  # a model answer / file, fences and prose included
MAX_ORIGIN_CHARS = 200


@dataclass(frozen=True)
class Constraint:
    """One sandboxed cost function; ``cost <= 0`` means satisfied."""

    name: str
    stage: int
    kind: str  # "subgoal" | "path"
    index: int
    line: int
    doc: str
    module: isolation.WorkerModule = field(repr=False, compare=False)

    def __call__(self, end_effector: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None, time_limit: float | None = None) -> float:
        limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
        return self.module.call(self.name, end_effector, keypoints, grasp_cost=grasp_cost, time_limit=limit)

    def evaluate(self, end_effectors: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None, time_limit: float | None = None) -> np.ndarray:
        """(n,) costs at n configurations in one round trip (``keypoints`` (n, K, 3) or (K, 3))."""
        limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
        return self.module.evaluate([self.name], end_effectors, keypoints, grasp_cost=grasp_cost,
                                    time_limit=limit)[:, 0]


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
    """A program that passed the sandbox, the consistency rules and the sample calls."""

    num_stages: int
    stages: tuple[Stage, ...]
    grasp_keypoints: tuple[int, ...]
    release_keypoints: tuple[int, ...]
    max_keypoint_index: int  # largest keypoint index the program refers to (-1: none), loops included
    source_text: str = field(repr=False)
    origin: str = "<program>"
    sample_report: dict = field(default_factory=dict, repr=False, compare=False)

    def __reduce__(self):
        """Pickled as its text: the receiving process checks it again (its own sandbox process)."""
        return (parse_program, (self.source_text, self.origin))

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        return tuple(c for s in self.stages for c in s.subgoals + s.paths)

    @property
    def module(self) -> isolation.WorkerModule | None:
        cs = self.constraints
        return cs[0].module if cs else None

    @property
    def sample_costs(self) -> dict[str, float]:
        """Each function's cost at the first sample call (keypoint sample 1, grasp helper 0)."""
        return dict(self.sample_report.get("costs", {}))

    @property
    def quarantined(self) -> str | None:
        """Why the program is refused from now on (None: it is not)."""
        m = self.module
        return m.quarantined if m is not None else None

    def quarantine(self, reason: str) -> None:
        """Refuse every later call of every function (e.g. after its first failure in a run)."""
        m = self.module
        if m is not None:
            m.quarantine(reason)

    def check_keypoints(self, num_keypoints: int) -> None:
        """Raise when the program refers to a keypoint index the scene does not have."""
        if self.max_keypoint_index >= num_keypoints:
            raise ConstraintRuleError("keypoint-index", f"program uses keypoint {self.max_keypoint_index} "
                                      f"but the scene has {num_keypoints} keypoints", None, None, self.origin)

    def call_all(self, end_effector: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None,
                 time_limit: float | None = None) -> dict[str, float]:
        """Every constraint's cost at one configuration (one round trip; each call under the time limit)."""
        cs = self.constraints
        if not cs:
            return {}
        limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
        values = cs[0].module.evaluate([c.name for c in cs], np.asarray(end_effector, dtype=float).reshape(1, 3),
                                       np.asarray(keypoints, dtype=float).reshape(1, -1, 3), grasp_cost=grasp_cost,
                                       time_limit=limit)
        return {c.name: float(v) for c, v in zip(cs, values[0])}

    def evaluate(self, constraints: Sequence[Constraint | str], end_effectors: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None, time_limit: float | None = None) -> np.ndarray:
        """(n, m) costs of ``constraints`` at n configurations, in one round trip to the sandbox process.

        The batched form of ``[[c(ee[i], kp[i]) for c in constraints] for i in range(n)]``
        (a planner's whole candidate path at once); ``keypoints`` (n, K, 3) or (K, 3).
        """
        names = [c if isinstance(c, str) else c.name for c in constraints]
        m = self.module
        if m is None or not names:
            return np.zeros((len(np.asarray(end_effectors).reshape(-1, 3)), len(names)))
        limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
        return m.evaluate(names, end_effectors, keypoints, grasp_cost=grasp_cost, time_limit=limit)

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
                doc = " ".join((c.doc or "(no docstring)").split())
                lines.append(f"    {c.kind:<7} {c.name}: {doc}")
        return "\n".join(lines)


def extract_code(text: str) -> str:
    """The Python block of a model answer (```python fence, bare fence, or the raw text)."""
    blocks = re.findall(r"```[ \t]*(?:python|py)?[ \t]*\n(.*?)```", text, flags=re.S | re.I)
    if blocks:
        return max(blocks, key=len)
    return text


def clean_origin(origin: object) -> str:
    """An origin label safe to print (it may come from a file an attacker wrote): printable, short."""
    text = G.printable(str(origin), MAX_ORIGIN_CHARS).replace("\n", " ")
    return text or "<program>"


def _build_stages(spec: ProgramSpec, module: isolation.WorkerModule) -> tuple[Stage, ...]:
    buckets: dict[tuple[int, str], list[Constraint]] = {}
    for f in spec.functions:
        c = Constraint(f.name, f.stage, f.kind, f.index, f.line, f.doc, module)
        buckets.setdefault((f.stage, f.kind), []).append(c)
    stages = []
    for i in range(1, spec.num_stages + 1):
        subs = tuple(sorted(buckets.get((i, "subgoal"), []), key=lambda c: c.index))
        paths = tuple(sorted(buckets.get((i, "path"), []), key=lambda c: c.index))
        if spec.grasp_keypoints[i - 1] >= 0 and len(subs) != 1:  # the sandbox checked it; keep the invariant
            raise ConstraintRuleError("grasp-subgoal", f"grasp stage {i} must have exactly one sub-goal constraint",
                                      None, None, module.source)
        stages.append(Stage(i, subs, paths, spec.grasp_keypoints[i - 1], spec.release_keypoints[i - 1]))
    return tuple(stages)


def parse_program(text: str, origin: str = "<program>", *, num_keypoints: int | None = None,
                  time_limit: float | None = None) -> ConstraintProgram:
    """Check, compile and sample-call program text (a model answer with fences is accepted).

    The single load path for every origin. Raises ConstraintRuleError (a rule broken),
    ConstraintCallError / ConstraintTimeout (a sample call failed or hit a limit); all are
    ``hybridgen.errors.ConstraintError``. ``num_keypoints``: the scene's keypoint count
    (the sample keypoints have that many and the program may not use more); default: as
    many as the program uses. ``time_limit``: seconds per sample call (default 1 s).
    """
    origin = clean_origin(origin)
    if not isinstance(text, str):
        raise ConstraintRuleError("type", f"program text must be a string, not {type(text).__name__}", None, None,
                                  origin)
    if len(text) > MAX_ANSWER_CHARS:
        raise ConstraintRuleError("size", f"answer has {len(text)} characters (limit {MAX_ANSWER_CHARS})", None, None,
                                  origin)
    code = extract_code(text)
    limit = DEFAULT_TIME_LIMIT if time_limit is None else float(time_limit)
    spec, module, report = isolation.load(code, origin, num_keypoints=num_keypoints, time_limit=limit)
    stages = _build_stages(spec, module)
    return ConstraintProgram(spec.num_stages, stages, spec.grasp_keypoints, spec.release_keypoints,
                             spec.max_keypoint_index, code, origin, report)


def load_program(path: str | Path, *, num_keypoints: int | None = None,
                 time_limit: float | None = None) -> ConstraintProgram:
    """Parse a program file (``.py`` or a saved model answer); the same checks as any program."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(4 * MAX_ANSWER_CHARS + 1)
    except OSError as exc:
        raise ConstraintRuleError("file", f"cannot read {p}: {exc.strerror}", None, None, clean_origin(p)) from None
    if len(raw) > 4 * MAX_ANSWER_CHARS:
        raise ConstraintRuleError("size", f"{p} is larger than {4 * MAX_ANSWER_CHARS} bytes", None, None,
                                  clean_origin(p))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConstraintRuleError("file", f"{p} is not UTF-8 text (byte {exc.start})", None, None,
                                  clean_origin(p)) from None
    return parse_program(text, origin=str(p), num_keypoints=num_keypoints, time_limit=time_limit)


__all__ = ["Constraint", "ConstraintProgram", "Stage", "extract_code", "load_program", "parse_program",
           "FUNC_RE", "MAX_STAGES", "VARIABLES", "clean_origin"]
