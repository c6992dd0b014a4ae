"""Check, compile and run constraint code a VLM wrote, without trusting it.

ReKep runs model output with ``exec`` after a substring check; here the code is parsed
with ``ast`` and only a small whitelisted language survives: arithmetic, calls to
allow-listed numpy functions and math builtins, locals, loops and comprehensions. Every
operator, comparison and subscript is rewritten into a size guard (``guards.py``) and
every loop iteration ticks a per-call step/time budget (works on any thread; C-level work
is bounded by the size guards) and every array or sequence built is charged to a per-call
memory budget, so a loop cannot pile up gigabytes inside its time limit. Rejections name the function, line and rule broken.
"""

from __future__ import annotations

import ast
import threading
import time
from typing import Any, Callable

import numpy as np

from . import guards as G
from .errors import ConstraintCallError, ConstraintRuleError, ConstraintTimeout

DEFAULT_TIME_LIMIT = 1.0  # seconds of wall clock per call
DEFAULT_MAX_EVENTS = 1_000_000  # loop iterations per call
MAX_SOURCE_CHARS = 200_000
HELPER = "get_grasping_cost_by_keypoint_idx"
ARGS = ("end_effector", "keypoints")

_STMTS = (ast.Assign, ast.AugAssign, ast.Return, ast.Expr, ast.For, ast.If, ast.Pass, ast.Break, ast.Continue)
_EXPRS = (
    ast.BoolOp, ast.BinOp, ast.UnaryOp, ast.IfExp, ast.Compare, ast.Call, ast.Constant, ast.Attribute,
    ast.Subscript, ast.Slice, ast.Name, ast.List, ast.Tuple, ast.ListComp, ast.GeneratorExp,
)
_OTHER = (
    ast.comprehension, ast.keyword, ast.Load, ast.Store, ast.operator, ast.unaryop, ast.cmpop, ast.boolop,
)
_FORBIDDEN_HINT = {
    ast.Import: "imports are not allowed", ast.ImportFrom: "imports are not allowed",
    ast.Global: "'global' is not allowed", ast.Nonlocal: "'nonlocal' is not allowed",
    ast.Lambda: "lambdas are not allowed", ast.While: "'while' loops are not allowed (use for ... in range)",
    ast.Try: "'try' is not allowed", ast.With: "'with' is not allowed", ast.Raise: "'raise' is not allowed",
    ast.FunctionDef: "nested functions are not allowed", ast.ClassDef: "classes are not allowed",
    ast.JoinedStr: "f-strings are not allowed", ast.NamedExpr: "':=' is not allowed",
    ast.Starred: "star-arguments are not allowed", ast.Yield: "'yield' is not allowed",
    ast.Delete: "'del' is not allowed", ast.Dict: "dict literals are not allowed",
    ast.Set: "set literals are not allowed", ast.DictComp: "dict comprehensions are not allowed",
    ast.SetComp: "set comprehensions are not allowed", ast.Assert: "'assert' is not allowed",
    ast.AsyncFunctionDef: "async code is not allowed", ast.Await: "async code is not allowed",
}
RESERVED = frozenset({"np", HELPER, *G.SAFE_BUILTINS})


def _np_path(node: ast.Attribute) -> str | None:
    """'linalg.norm' for ``np.linalg.norm``; None when the chain is not rooted at ``np``."""
    parts = []
    cur: ast.AST = node
    while isinstance(cur, ast.Attribute):
        parts.append(cur.attr)
        cur = cur.value
    if isinstance(cur, ast.Name) and cur.id == "np":
        return ".".join(reversed(parts))
    return None


class _Checker(ast.NodeVisitor):
    """Walk one constraint function and raise on the first rule it breaks."""

    def __init__(self, fn: ast.FunctionDef, source: str):
        self.fn, self.source = fn, source
        self.locals = set(ARGS) | _assigned_names(fn)

    def fail(self, node: ast.AST, rule: str, detail: str) -> None:
        raise ConstraintRuleError(rule, detail, getattr(node, "lineno", self.fn.lineno), self.fn.name, self.source)

    def generic_visit(self, node: ast.AST) -> None:
        if not isinstance(node, _STMTS + _EXPRS + _OTHER):
            hint = _FORBIDDEN_HINT.get(type(node), f"{type(node).__name__} is not allowed")
            self.fail(node, "node-type", hint)
        super().generic_visit(node)

    def visit_Name(self, node: ast.Name) -> None:
        name = node.id
        if name.startswith("_"):
            self.fail(node, "underscore-name", f"name {name!r} starts with '_'")
        if isinstance(node.ctx, ast.Store):
            if name in RESERVED:
                self.fail(node, "shadowing", f"assigning to {name!r} would shadow a provided name")
            return
        if name == "np":
            self.fail(node, "np-usage", "'np' may only be used as np.<allowed function>")
        if name not in self.locals and name not in RESERVED:
            self.fail(node, "unknown-name", f"name {name!r} is not an argument, a local, or an allowed builtin")

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if node.attr.startswith("_"):
            self.fail(node, "underscore-attribute", f"attribute {node.attr!r} starts with '_'")
        if not isinstance(node.ctx, ast.Load):
            self.fail(node, "attribute-store", "assigning to attributes is not allowed")
        path = _np_path(node)
        if path is not None:
            if path not in G.NP_ALLOWED:
                self.fail(node, "np-attribute", f"np.{path} is not in the numpy allow-list")
            return  # the chain is fully checked; do not visit the bare 'np' name
        if node.attr not in G.VALUE_ATTRS:
            self.fail(node, "attribute", f"attribute {node.attr!r} is not allowed (allowed: {sorted(G.VALUE_ATTRS)})")
        self.visit(node.value)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, (str, bytes)):
            self.fail(node, "string", "string constants are allowed only as docstrings or keyword values")
        if not isinstance(node.value, (int, float, complex, bool, type(None))):
            self.fail(node, "constant", f"constant {node.value!r} is not allowed")

    def visit_keyword(self, node: ast.keyword) -> None:
        if node.arg is None:
            self.fail(node, "node-type", "'**' arguments are not allowed")
        if node.arg.startswith("_"):
            self.fail(node, "underscore-name", f"keyword {node.arg!r} starts with '_'")
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            if len(node.value.value) > 32:
                self.fail(node, "string", "keyword string values are limited to 32 characters")
            return
        self.visit(node.value)

    def visit_Expr(self, node: ast.Expr) -> None:
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # docstring or comment-like string statement
        self.visit(node.value)

    def visit_Compare(self, node: ast.Compare) -> None:
        if len(node.ops) != 1:
            self.fail(node, "chained-comparison", "chained comparisons are not allowed; use (a < b) & (b < c)")
        self.generic_visit(node)

    def visit_AugAssign(self, node: ast.AugAssign) -> None:
        if not isinstance(node.target, ast.Name):
            self.fail(node, "augassign-target", "augmented assignment is only allowed to a plain local name")
        self.generic_visit(node)

    def visit_Assign(self, node: ast.Assign) -> None:
        for t in node.targets:
            self._check_target(t)
        self.generic_visit(node)

    def _check_target(self, t: ast.AST) -> None:
        if isinstance(t, (ast.Tuple, ast.List)):
            for e in t.elts:
                self._check_target(e)
        elif isinstance(t, ast.Subscript):
            if not isinstance(t.value, ast.Name) or t.value.id in RESERVED:
                self.fail(t, "subscript-store", "item assignment is only allowed into a local array")
        elif not isinstance(t, ast.Name):
            self.fail(t, "assign-target", f"cannot assign to {type(t).__name__}")

    def visit_Call(self, node: ast.Call) -> None:
        f = node.func
        if isinstance(f, ast.Attribute) or (isinstance(f, ast.Name) and f.id != "np"):
            self.generic_visit(node)
            return
        self.fail(node, "call", "only allowed functions, np.<function> and methods may be called")


def _assigned_names(fn: ast.FunctionDef) -> set[str]:
    """Names the function binds (assignment, loop and comprehension targets)."""
    out: set[str] = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
    return out


def check_signature(fn: ast.FunctionDef, source: str) -> None:
    """Exactly ``(end_effector, keypoints)``: no defaults, annotations, decorators or varargs."""
    a = fn.args
    names = tuple(arg.arg for arg in a.args)
    bad = (
        names != ARGS or a.posonlyargs or a.kwonlyargs or a.vararg or a.kwarg or a.defaults or a.kw_defaults
        or any(arg.annotation is not None for arg in a.args) or fn.returns is not None
    )
    if bad:
        raise ConstraintRuleError("signature", f"expected def {fn.name}(end_effector, keypoints) with nothing else",
                                  fn.lineno, fn.name, source)
    if fn.decorator_list:
        raise ConstraintRuleError("decorator", "decorators are not allowed", fn.lineno, fn.name, source)


def check_function(fn: ast.FunctionDef, source: str) -> None:
    """Raise ConstraintRuleError for the first whitelist rule ``fn`` breaks."""
    check_signature(fn, source)
    checker = _Checker(fn, source)
    for stmt in fn.body:
        checker.visit(stmt)


class _Rewriter(ast.NodeTransformer):
    """Route operators, comparisons and subscripts through the runtime guards."""

    @staticmethod
    def _call(name: str, node: ast.AST, *args: ast.expr) -> ast.Call:
        call = ast.Call(func=ast.Name(id=name, ctx=ast.Load()), args=list(args), keywords=[])
        return ast.copy_location(call, node)

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        op = ast.copy_location(ast.Constant(type(node.op).__name__), node)
        return self._call("__hg_binop", node, op, node.left, node.right)

    def visit_AugAssign(self, node: ast.AugAssign) -> ast.AST:
        self.generic_visit(node)
        target = node.target
        load = ast.copy_location(ast.Name(id=target.id, ctx=ast.Load()), target)
        op = ast.copy_location(ast.Constant(type(node.op).__name__), node)
        value = self._call("__hg_binop", node, op, load, node.value)
        return ast.copy_location(ast.Assign(targets=[target], value=value), node)

    def visit_Compare(self, node: ast.Compare) -> ast.AST:
        self.generic_visit(node)
        op = ast.copy_location(ast.Constant(type(node.ops[0]).__name__), node)
        return self._call("__hg_compare", node, op, node.left, node.comparators[0])

    def visit_For(self, node: ast.For) -> ast.AST:
        self.generic_visit(node)
        tick = ast.copy_location(ast.Expr(self._call("__hg_tick", node)), node)
        node.body.insert(0, tick)
        return node

    def visit_comprehension(self, node: ast.comprehension) -> ast.AST:
        self.generic_visit(node)
        node.ifs.insert(0, self._call("__hg_tick", node.iter))
        return node

    def visit_Attribute(self, node: ast.Attribute) -> ast.AST:
        if _np_path(node) is not None:
            return node  # np.<allowed>: a wrapped function or constant already
        self.generic_visit(node)
        name = ast.copy_location(ast.Constant(node.attr), node)
        return self._call("__hg_getattr", node, node.value, name)

    def visit_Subscript(self, node: ast.Subscript) -> ast.AST:
        self.generic_visit(node)
        if not isinstance(node.ctx, ast.Load):
            return node
        return self._call("__hg_getitem", node, node.value, node.slice)


class _GraspContext(threading.local):
    """Per-thread grasp-cost callback the helper function delegates to during a call."""

    fn: Callable[[int], float] | None = None
    num_keypoints: int = 0


def _make_helper(ctx: _GraspContext) -> Callable[[int], float]:
    def get_grasping_cost_by_keypoint_idx(i: int) -> float:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise G.GuardError("helper", f"{HELPER}({i!r}): expected an integer keypoint index")
        if not 0 <= int(i) < ctx.num_keypoints:
            raise G.GuardError("helper", f"{HELPER}({i}): index outside 0..{ctx.num_keypoints - 1}")
        if ctx.fn is None:
            return 0.0
        return float(ctx.fn(int(i)))

    return get_grasping_cost_by_keypoint_idx


class _Budget(threading.local):
    """Per-thread step counter and deadline; loop bodies and comprehensions tick it.

    Loops are the only unbounded constructs the whitelist admits (no while, no recursion,
    no callable names other than guarded ones), so counting their iterations bounds a call
    without sys.settrace's per-frame cost, on any thread.
    """

    events: int = 0
    max_events: int = 0
    deadline: float = 0.0
    time_limit: float = 0.0

    def start(self, time_limit: float, max_events: int) -> None:
        self.events, self.max_events, self.time_limit = 0, max_events, time_limit
        self.deadline = time.perf_counter() + time_limit

    def tick(self) -> bool:
        self.events += 1
        if self.events > self.max_events:
            raise G.GuardError("timeout", f"stopped after {self.max_events} loop iterations")
        if time.perf_counter() > self.deadline:
            raise G.GuardError("timeout", f"stopped after the {self.time_limit:g} s time limit")
        return True


class SandboxModule:
    """The compiled, checked functions of one program, sharing one restricted namespace."""

    def __init__(self, functions: list[ast.FunctionDef], source: str):
        self.source = source
        self.filename = f"<constraint {source}>"
        self._ctx = _GraspContext()
        self._budget = _Budget()
        for fn in functions:
            check_function(fn, source)
        tree = ast.Module(body=[_Rewriter().visit(_clone(fn)) for fn in functions], type_ignores=[])
        ast.fix_missing_locations(tree)
        self.namespace: dict[str, Any] = {"__builtins__": {}, "np": G.safe_numpy(), HELPER: _make_helper(self._ctx)}
        self.namespace.update(G.SAFE_BUILTINS)
        self.namespace.update(G.GUARD_NAMES)
        self.namespace["__hg_tick"] = self._budget.tick
        # only 'def' statements with no defaults/decorators/annotations: executing defines, runs nothing
        exec(compile(tree, self.filename, "exec"), self.namespace)  # noqa: S102
        self.functions: dict[str, Callable] = {fn.name: self.namespace[fn.name] for fn in functions}

    def call(self, name: str, end_effector: np.ndarray, keypoints: np.ndarray, *,
             grasp_cost: Callable[[int], float] | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
             max_events: int = DEFAULT_MAX_EVENTS, max_bytes: int = G.MAX_CALL_BYTES) -> float:
        """Run one function on copies of the inputs under the budget; return its scalar cost."""
        ee = np.array(end_effector, dtype=float).reshape(3)
        kp = np.array(keypoints, dtype=float).reshape(-1, 3)
        self._ctx.fn, self._ctx.num_keypoints = grasp_cost, len(kp)
        self._budget.start(time_limit, max_events)
        G.start_allocation(max_bytes)
        try:
            out = self.functions[name](ee, kp)
        except G.GuardError as exc:
            cls = ConstraintTimeout if exc.rule == "timeout" else ConstraintCallError
            raise cls(name, self._line(exc), str(exc), exc.rule) from None
        except Exception as exc:  # anything the untrusted code raised becomes a typed error
            raise ConstraintCallError(name, self._line(exc), f"{type(exc).__name__}: {exc}") from None
        finally:
            self._ctx.fn = None
            G.stop_allocation()
        return self._scalar(name, out)

    def _line(self, exc: BaseException) -> int | None:
        """Innermost line of the sandboxed code in the traceback."""
        line, tb = None, exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == self.filename:
                line = tb.tb_lineno
            tb = tb.tb_next
        return line

    @staticmethod
    def _scalar(name: str, out: Any) -> float:
        try:
            arr = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise ConstraintCallError(name, None, f"returned {type(out).__name__}, expected a number",
                                      "return-type") from None
        if arr.size != 1:
            raise ConstraintCallError(name, None, f"returned an array of shape {arr.shape}, expected a scalar cost",
                                      "return-type")
        value = float(arr.reshape(()))
        if np.isnan(value):
            raise ConstraintCallError(name, None, "returned NaN", "return-type")
        return value


def _clone(fn: ast.FunctionDef) -> ast.FunctionDef:
    """A deep copy, so the checked tree the caller holds is not rewritten in place."""
    import copy

    return copy.deepcopy(fn)


def parse_source(text: str, source: str = "<program>") -> ast.Module:
    """Parse program text with size limits; syntax errors become rule errors with a line."""
    if len(text) > MAX_SOURCE_CHARS:
        raise ConstraintRuleError("size", f"program has {len(text)} characters (limit {MAX_SOURCE_CHARS})",
                                  None, None, source)
    try:
        return ast.parse(text, filename=source)
    except SyntaxError as exc:
        raise ConstraintRuleError("syntax", exc.msg or "invalid syntax", exc.lineno, None, source) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ConstraintRuleError("syntax", f"cannot parse: {exc}", None, None, source) from None
