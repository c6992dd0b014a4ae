"""Static analysis of a program's text: its structure as plain data, every rule checked.

The ReKep format the HybridGen prompt asks for is a Python module: ``num_stages``,
``grasp_keypoints``, ``release_keypoints`` and functions
``stage{i}_{subgoal|path}_constraint{j}(end_effector, keypoints)``. The module is never
executed: assignments are read as literals and the functions are checked by the sandbox
rules. The result, a :class:`ProgramSpec`, is JSON-able: the sandbox process computes it
(before any program code runs there) and the calling process only validates and reads it.

Keypoint use is bounded statically, loops included: ``keypoints[i]`` with ``i`` from
``range(4, 6)`` needs 6 keypoints; indices above ``MAX_KEYPOINT_INDEX`` are refused before
anything is allocated for them.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from typing import Any

from . import guards as G
from .errors import ConstraintRuleError
from .sandbox import ARGS, FUNC_RE, HELPER, check_function, parse_source

VARIABLES = ("num_stages", "grasp_keypoints", "release_keypoints")
MAX_STAGES = 32
MAX_FUNCTIONS = 128
MAX_KEYPOINT_INDEX = 255  # a scene has at most 256 keypoints
MAX_DOC_CHARS = 500
_BIG = 10**12  # interval bounds are clamped here (anything above is refused anyway)


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    stage: int
    kind: str  # "subgoal" | "path"
    index: int
    line: int
    doc: str


@dataclass(frozen=True)
class ProgramSpec:
    """A checked program's structure (no code): what the calling process builds its objects from."""

    num_stages: int
    grasp_keypoints: tuple[int, ...]
    release_keypoints: tuple[int, ...]
    functions: tuple[FunctionSpec, ...]  # in definition order
    max_keypoint_index: int  # largest keypoint index the program can reach (-1: none)
    helper_indices: tuple[int, ...]  # keypoint indices the grasp helper is called with, where known

    def to_json(self) -> dict:
        return {
            "num_stages": self.num_stages, "grasp": list(self.grasp_keypoints),
            "release": list(self.release_keypoints), "max_keypoint_index": self.max_keypoint_index,
            "helper_indices": list(self.helper_indices),
            "functions": [[f.name, f.stage, f.kind, f.index, f.line, f.doc] for f in self.functions],
        }

    @staticmethod
    def from_json(d: Any, source: str) -> "ProgramSpec":
        """Validate a description that came from another process (it is not trusted blindly)."""

        def bad(what: str) -> ConstraintRuleError:
            return ConstraintRuleError("sandbox", f"malformed program description from the sandbox process ({what})",
                                       None, None, source)

        def ints(v: Any, lo: int, hi: int, n: int | None = None) -> tuple[int, ...]:
            if not isinstance(v, list) or (n is not None and len(v) != n) or len(v) > 4 * MAX_FUNCTIONS:
                raise bad("list")
            if not all(type(x) is int and lo <= x <= hi for x in v):
                raise bad("int")
            return tuple(v)

        if not isinstance(d, dict):
            raise bad("not an object")
        num = d.get("num_stages")
        if type(num) is not int or not 1 <= num <= MAX_STAGES:
            raise bad("num_stages")
        grasp = ints(d.get("grasp"), -1, MAX_KEYPOINT_INDEX, num)
        release = ints(d.get("release"), -1, MAX_KEYPOINT_INDEX, num)
        mk = d.get("max_keypoint_index")
        if type(mk) is not int or not -1 <= mk <= MAX_KEYPOINT_INDEX:
            raise bad("max_keypoint_index")
        helpers = ints(d.get("helper_indices"), 0, MAX_KEYPOINT_INDEX)
        fns = d.get("functions")
        if not isinstance(fns, list) or len(fns) > MAX_FUNCTIONS:
            raise bad("functions")
        out, seen = [], set()
        for f in fns:
            if not (isinstance(f, list) and len(f) == 6):
                raise bad("function")
            name, stage, kind, index, line, doc = f
            m = FUNC_RE.match(name) if isinstance(name, str) and len(name) < 80 else None
            if (m is None or name in seen or type(stage) is not int or not 1 <= stage <= num
                    or (int(m.group(1)), m.group(2), int(m.group(3))) != (stage, kind, index)
                    or type(line) is not int or line < 1 or not isinstance(doc, str)):
                raise bad(f"function {G.short(str(name), 60)}")
            seen.add(name)
            out.append(FunctionSpec(name, stage, kind, index, line, G.printable(doc, MAX_DOC_CHARS)))
        return ProgramSpec(num, grasp, release, tuple(out), mk, helpers)


# ----------------------------------------------------------------------------- module level
def _literal(node: ast.Assign, name: str, source: str) -> object:
    try:
        return ast.literal_eval(node.value)
    except (ValueError, TypeError, SyntaxError, RecursionError, MemoryError):
        raise ConstraintRuleError("literal", f"{name} must be a literal int / list of ints", node.lineno,
                                  None, source) from None


def _int_list(value: object, name: str, n: int, line: int, source: str) -> tuple[int, ...]:
    ok = isinstance(value, (list, tuple)) and len(value) <= 4 * MAX_STAGES and all(
        type(v) is int and v >= -1 for v in value)
    if not ok:
        raise ConstraintRuleError("list-type", f"{name} must be a list of ints >= -1, got {G.short(repr(value), 80)}",
                                  line, None, source)
    if len(value) != n:
        raise ConstraintRuleError("list-length", f"{name} has {len(value)} entries but num_stages = {n}", line,
                                  None, source)
    big = [v for v in value if v > MAX_KEYPOINT_INDEX]
    if big:
        raise ConstraintRuleError("keypoint-index", f"{name} names keypoint {G.short(str(big[0]), 40)} "
                                  f"(limit {MAX_KEYPOINT_INDEX})", line, None, source)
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
                                          f"not {G.short(name, 40)!r}", node.lineno, None, source)
            if name in assigns:
                raise ConstraintRuleError("duplicate", f"{name} is assigned twice", node.lineno, None, source)
            assigns[name] = node
        elif isinstance(node, ast.FunctionDef):
            if not FUNC_RE.match(node.name):
                raise ConstraintRuleError("function-name", f"function {G.short(node.name, 40)!r} does not match "
                                          "stage{i}_{subgoal|path}_constraint{j}", node.lineno, G.short(node.name, 40),
                                          source)
            if node.name in funcs:
                raise ConstraintRuleError("duplicate", f"{node.name} is defined twice", node.lineno, node.name, source)
            funcs[node.name] = node
            if len(funcs) > MAX_FUNCTIONS:
                raise ConstraintRuleError("too-many-functions", f"more than {MAX_FUNCTIONS} constraint functions",
                                          node.lineno, node.name, source)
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


# ----------------------------------------------------------------------------- keypoint bounds
Interval = tuple[int, int]


def _clamp(v: int) -> int:
    return max(-_BIG, min(_BIG, v))


def _interval(node: ast.AST, env: dict[str, Interval]) -> Interval | None:
    """Integer interval an index expression can take (None: unknown)."""
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return _clamp(node.value), _clamp(node.value)
    if isinstance(node, ast.Name):
        return env.get(node.id)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        iv = _interval(node.operand, env)
        if iv is None:
            return None
        return (-iv[1], -iv[0]) if isinstance(node.op, ast.USub) else iv
    if isinstance(node, ast.BinOp):
        a, b = _interval(node.left, env), _interval(node.right, env)
        if a is None or b is None:
            return None
        op = node.op
        if isinstance(op, ast.Add):
            return _clamp(a[0] + b[0]), _clamp(a[1] + b[1])
        if isinstance(op, ast.Sub):
            return _clamp(a[0] - b[1]), _clamp(a[1] - b[0])
        if isinstance(op, ast.Mult):
            p = [x * y for x in a for y in b]
            return _clamp(min(p)), _clamp(max(p))
        if isinstance(op, ast.FloorDiv) and b[0] > 0:
            p = [x // y for x in a for y in b]
            return min(p), max(p)
        if isinstance(op, ast.Mod) and b[0] > 0:
            return 0, b[1] - 1
        if isinstance(op, ast.Pow) and a == (a[0], a[0]) and b == (b[0], b[0]) and b[0] >= 0:
            base, exp = a[0], b[0]
            if abs(base) <= 1 or abs(base).bit_length() * exp <= 64:
                v = _clamp(base**exp)
                return v, v
            return (_BIG, _BIG) if base > 0 or exp % 2 == 0 else (-_BIG, -_BIG)
    return None


def _iter_interval(node: ast.AST, env: dict[str, Interval]) -> Interval | None:
    """Interval of the values a ``for`` target takes from ``range(...)`` or a literal list."""
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "range"
            and not node.keywords and 1 <= len(node.args) <= 3):
        ivs = [_interval(a, env) for a in node.args]
        if any(iv is None for iv in ivs):
            return None
        if len(ivs) == 1:
            lo, hi = 0, ivs[0][1] - 1
        else:
            step = ivs[2] if len(ivs) == 3 else (1, 1)
            if step[0] > 0:
                lo, hi = ivs[0][0], ivs[1][1] - 1
            elif step[1] < 0:
                lo, hi = ivs[1][0] + 1, ivs[0][1]
            else:
                return None
        return (lo, hi) if hi >= lo else None
    if isinstance(node, (ast.List, ast.Tuple)) and node.elts:
        ivs = [_interval(e, env) for e in node.elts]
        if any(iv is None for iv in ivs):
            return None
        return min(iv[0] for iv in ivs), max(iv[1] for iv in ivs)
    return None


def _bindings(fn: ast.FunctionDef) -> dict[str, list[tuple[str, ast.AST | None]]]:
    out: dict[str, list[tuple[str, ast.AST | None]]] = {}

    def add(target: ast.AST, kind: str, value: ast.AST | None) -> None:
        if isinstance(target, ast.Name):
            out.setdefault(target.id, []).append((kind, value))
        else:
            for n in ast.walk(target):
                if isinstance(n, ast.Name):
                    out.setdefault(n.id, []).append(("unknown", None))

    for node in ast.walk(fn):
        if isinstance(node, ast.Assign):
            for t in node.targets:
                add(t, "expr", node.value)
        elif isinstance(node, ast.AugAssign):
            add(node.target, "unknown", None)
        elif isinstance(node, (ast.For, ast.comprehension)):
            add(node.target, "iter", node.iter)
    return out


def _environment(fn: ast.FunctionDef) -> tuple[dict[str, Interval], set[str]]:
    """Intervals of the names whose every binding is known; names that alias ``keypoints``."""
    binds = _bindings(fn)
    aliases = {ARGS[1]} | {
        name for name, bs in binds.items()
        if all(k == "expr" and isinstance(v, ast.Name) and v.id == ARGS[1] for k, v in bs)
    }
    env: dict[str, Interval] = {}
    for _ in range(8):
        changed = False
        for name, bs in binds.items():
            if name in env:
                continue
            ivs = []
            for kind, value in bs:
                iv = _interval(value, env) if kind == "expr" else _iter_interval(value, env) if kind == "iter" else None
                if iv is None:
                    break
                ivs.append(iv)
            else:
                env[name] = (min(i[0] for i in ivs), max(i[1] for i in ivs))
                changed = True
        if not changed:
            break
    return env, aliases


def _index_highs(node: ast.AST, env: dict[str, Interval]) -> list[int]:
    if isinstance(node, ast.Slice):
        if node.upper is not None:
            iv = _interval(node.upper, env)
            return [iv[1] - 1] if iv is not None else []
        iv = _interval(node.lower, env) if node.lower is not None else None
        return [iv[1]] if iv is not None else []
    if isinstance(node, (ast.List, ast.Tuple)):
        return [h for e in node.elts for h in _index_highs(e, env)]
    iv = _interval(node, env)
    return [iv[1]] if iv is not None else []


def keypoint_bounds(fn: ast.FunctionDef, source: str) -> tuple[int, set[int]]:
    """Largest keypoint index ``fn`` can reach and the helper indices it uses (refusing huge ones)."""
    env, aliases = _environment(fn)
    best, helpers = -1, set()
    for node in ast.walk(fn):
        highs: list[int] = []
        is_helper = False
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            sl = node.slice
            first = sl.elts[0] if isinstance(sl, ast.Tuple) and sl.elts else sl
            highs = _index_highs(first, env)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == HELPER and node.args:
            highs, is_helper = _index_highs(node.args[0], env), True
        for h in highs:
            if h > MAX_KEYPOINT_INDEX:
                what = "the grasp helper is called with" if is_helper else "keypoints is indexed with"
                raise ConstraintRuleError("keypoint-index", f"{what} index up to {h if h < _BIG else 'above 10**12'} "
                                          f"(limit {MAX_KEYPOINT_INDEX})", getattr(node, "lineno", fn.lineno),
                                          fn.name, source)
            if h >= 0:
                best = max(best, h)
                if is_helper:
                    helpers.add(h)
    return best, helpers


# ----------------------------------------------------------------------------- the analysis
def analyze(code: str, source: str = "<program>") -> tuple[ProgramSpec, list[ast.FunctionDef]]:
    """Check program code (already extracted from a model answer) and describe it."""
    tree = parse_source(code, source)
    assigns, funcs = _split_module(tree, source)
    num = _literal(assigns["num_stages"], "num_stages", source)
    line = assigns["num_stages"].lineno
    if type(num) is not int or not 1 <= num <= MAX_STAGES:
        raise ConstraintRuleError("num-stages", f"num_stages must be an int in 1..{MAX_STAGES}, got "
                                  f"{G.short(repr(num), 40)}", line, None, source)
    grasp = _int_list(_literal(assigns["grasp_keypoints"], "grasp_keypoints", source), "grasp_keypoints", num,
                      assigns["grasp_keypoints"].lineno, source)
    release = _int_list(_literal(assigns["release_keypoints"], "release_keypoints", source), "release_keypoints",
                        num, assigns["release_keypoints"].lineno, source)
    _check_grasp_release(grasp, release, assigns["release_keypoints"].lineno, source)
    names = frozenset(fn.name for fn in funcs)
    for fn in funcs:
        check_function(fn, source, names)
    specs, counts = [], {}
    best, helpers = max([-1, *grasp, *release]), set()
    for fn in funcs:
        m = FUNC_RE.match(fn.name)
        stage, kind, j = int(m.group(1)), m.group(2), int(m.group(3))
        if not 1 <= stage <= num:
            raise ConstraintRuleError("stage-range", f"stage {stage} is outside 1..num_stages={num}", fn.lineno,
                                      fn.name, source)
        counts.setdefault((stage, kind), []).append(fn)
        hi, hs = keypoint_bounds(fn, source)
        best, helpers = max(best, hi), helpers | hs
        specs.append(FunctionSpec(fn.name, stage, kind, j, fn.lineno, G.printable(ast.get_docstring(fn) or "",
                                                                                   MAX_DOC_CHARS)))
    for i in range(1, num + 1):
        subs = sorted(counts.get((i, "subgoal"), []), key=lambda f: int(FUNC_RE.match(f.name).group(3)))
        if grasp[i - 1] >= 0 and len(subs) != 1:
            raise ConstraintRuleError("grasp-subgoal", f"grasp stage {i} must have exactly one sub-goal "
                                      f"constraint, found {len(subs)}", subs[1].lineno if len(subs) > 1 else None,
                                      subs[1].name if len(subs) > 1 else None, source)
    return ProgramSpec(num, grasp, release, tuple(specs), best, tuple(sorted(helpers))), funcs
