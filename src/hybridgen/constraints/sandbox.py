"""Check, compile and run constraint code a VLM wrote, without trusting it (interpreter level).

ReKep runs model output with ``exec`` after a substring check; here the code is parsed
with ``ast`` and only a small whitelisted language survives: arithmetic, calls to
allow-listed numpy functions and math builtins, locals, loops and comprehensions. Every
operator, comparison, subscript and ``return`` is rewritten into a guard (``guards.py``);
every loop iteration ticks a per-call step/time budget and every guard checks the call's
deadline, so straight-line code is bounded too; every array or sequence built is charged
to a per-call memory budget. Rejections name the function, line and rule broken.

Name resolution follows Python's scopes: a name bound only inside a comprehension is not
a local of the function (it would resolve as a global at run time), and no function may
name another program function (or itself): the compiled functions are also removed from
the namespace they run in, so there is no recursion.

This module is the interpreter-level layer. ``parse_program`` runs it inside a separate
process under OS limits (``isolation.py``); ``SandboxModule`` used directly runs the code
in the calling process (benchmarks and the worker itself).
"""

from __future__ import annotations

import ast
import copy
import math
import re
import threading
from typing import Any, Callable

import numpy as np

from . import guards as G
from .errors import ConstraintCallError, ConstraintRuleError, ConstraintTimeout

DEFAULT_TIME_LIMIT = 1.0  # seconds of wall clock per call
DEFAULT_MAX_EVENTS = 1_000_000  # loop iterations per call
MAX_SOURCE_CHARS = 200_000
MAX_AST_DEPTH = 100  # nesting of statements and expressions in one program
HELPER = "get_grasping_cost_by_keypoint_idx"
ARGS = ("end_effector", "keypoints")
FILENAME = "<hybridgen-constraint>"  # fixed: an origin never reaches compiled code or tracebacks
FUNC_RE = re.compile(r"^stage(\d+)_(subgoal|path)_constraint(\d+)$")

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
    ast.YieldFrom: "'yield' is not allowed",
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


def check_depth(tree: ast.AST, source: str, limit: int = MAX_AST_DEPTH) -> None:
    """Refuse nesting deeper than ``limit`` (iteratively: no recursion on untrusted depth)."""
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > limit:
            raise ConstraintRuleError("depth", f"statements / expressions nested deeper than {limit} levels",
                                      getattr(node, "lineno", None), None, source)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))


def _function_locals(fn: ast.FunctionDef) -> set[str]:
    """Names the function body binds in its own scope (not inside comprehensions)."""
    out: set[str] = set()
    stack: list[ast.AST] = list(fn.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.ListComp, ast.GeneratorExp, ast.SetComp, ast.DictComp)):
            # only the first iterator is evaluated in the function's scope
            stack.append(node.generators[0].iter)
            continue
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        stack.extend(ast.iter_child_nodes(node))
    return out


class _Checker(ast.NodeVisitor):
    """Walk one constraint function and raise on the first rule it breaks."""

    def __init__(self, fn: ast.FunctionDef, source: str, program_functions: frozenset[str] = frozenset()):
        self.fn, self.source = fn, source
        self.program_functions = program_functions | {fn.name}
        self.scopes: list[set[str]] = [set(ARGS) | _function_locals(fn)]

    def fail(self, node: ast.AST, rule: str, detail: str) -> None:
        raise ConstraintRuleError(rule, detail, getattr(node, "lineno", self.fn.lineno), self.fn.name, self.source)

    def generic_visit(self, node: ast.AST) -> None:
        if not isinstance(node, _STMTS + _EXPRS + _OTHER):
            hint = _FORBIDDEN_HINT.get(type(node), f"{type(node).__name__} is not allowed")
            self.fail(node, "node-type", hint)
        super().generic_visit(node)

    def _known(self, name: str) -> bool:
        return any(name in s for s in self.scopes)

    def visit_Name(self, node: ast.Name) -> None:
        name = node.id
        if name.startswith("_"):
            self.fail(node, "underscore-name", f"name {name!r} starts with '_'")
        if name in self.program_functions or FUNC_RE.match(name):
            self.fail(node, "function-reference", f"{name!r} names a constraint function; functions may not "
                      "refer to each other or to themselves")
        if isinstance(node.ctx, ast.Store):
            if name in RESERVED:
                self.fail(node, "shadowing", f"assigning to {name!r} would shadow a provided name")
            return
        if name == "np":
            self.fail(node, "np-usage", "'np' may only be used as np.<allowed function>")
        if not self._known(name) and name not in RESERVED:
            self.fail(node, "unknown-name", f"name {name!r} is not an argument, a local, or an allowed builtin")

    def _comprehension(self, node: ast.ListComp | ast.GeneratorExp) -> None:
        gens = node.generators
        self.visit(gens[0].iter)  # evaluated in the enclosing scope
        scope: set[str] = set()
        self.scopes.append(scope)
        try:
            for i, g in enumerate(gens):
                if g.is_async:
                    self.fail(node, "node-type", "async code is not allowed")
                if i:
                    self.visit(g.iter)
                for t in ast.walk(g.target):
                    if isinstance(t, ast.Name):
                        scope.add(t.id)
                    elif not isinstance(t, (ast.Tuple, ast.List, ast.Store, ast.Load)):
                        self.fail(t, "assign-target", "comprehension targets must be names")
                self.visit(g.target)
                for cond in g.ifs:
                    self.visit(cond)
            self.visit(node.elt)
        finally:
            self.scopes.pop()

    visit_ListComp = _comprehension
    visit_GeneratorExp = _comprehension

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
        if type(node.value) is int and node.value.bit_length() > G.MAX_INT_BITS:
            self.fail(node, "constant", f"integer literal of {node.value.bit_length()} bits "
                      f"(limit {G.MAX_INT_BITS})")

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

    def visit_For(self, node: ast.For) -> None:
        self._check_target(node.target)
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
    if not fn.body:
        raise ConstraintRuleError("signature", "empty function", fn.lineno, fn.name, source)


def check_function(fn: ast.FunctionDef, source: str, program_functions: frozenset[str] = frozenset()) -> None:
    """Raise ConstraintRuleError for the first whitelist rule ``fn`` breaks."""
    check_depth(fn, source)
    check_signature(fn, source)
    checker = _Checker(fn, source, program_functions)
    try:
        for stmt in fn.body:
            checker.visit(stmt)
    except RecursionError:
        raise ConstraintRuleError("depth", "the function is nested too deeply to check", fn.lineno, fn.name,
                                  source) from None


class _Rewriter(ast.NodeTransformer):
    """Route operators, comparisons, subscripts and returns through the runtime guards."""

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

    def visit_Return(self, node: ast.Return) -> ast.AST:
        self.generic_visit(node)
        value = node.value if node.value is not None else ast.copy_location(ast.Constant(None), node)
        node.value = self._call("__hg_return", node, value)
        return node


def guarded_return(out: Any) -> float:
    """The scalar cost a function returns, checked at its ``return`` line (so errors name it).

    A number, a 0-d / one-element array; finite. Big ints (``10**400``), arrays, None,
    generators and anything else become a 'return-type' rule error, never a raw
    OverflowError / TypeError.
    """
    G.check_time()
    t = type(out)
    if t is float or t is np.float64:
        value = float(out)
    elif t is int or t is bool or isinstance(out, (np.integer, np.floating, np.bool_)):
        try:
            value = float(out)
        except OverflowError:
            raise G.GuardError("return-type", "returned an integer too large for a float") from None
    elif t is np.ndarray:
        if out.size != 1 or out.dtype.kind not in "biuf":
            raise G.GuardError("return-type", f"returned an array of shape {out.shape} and dtype {out.dtype}, "
                               "expected a scalar cost")
        value = float(out.reshape(()))
    elif t is list or t is tuple:
        raise G.GuardError("return-type", f"returned a {t.__name__}, expected a scalar cost")
    else:
        raise G.GuardError("return-type", f"returned {t.__name__}, expected a number")
    if not math.isfinite(value):
        raise G.GuardError("return-type", f"returned {value}, expected a finite cost")
    return value


class _GraspContext(threading.local):
    """Per-thread grasp costs the helper function answers from during a call.

    ``table``: a float array (index -> cost; NaN: unavailable), or ``fn``: a callable.
    Neither: every cost is 0 (the sample calls of ``check``).
    """

    fn: Callable[[int], float] | None = None
    table: np.ndarray | None = None
    num_keypoints: int = 0


def _make_helper(ctx: _GraspContext) -> Callable[[int], float]:
    def get_grasping_cost_by_keypoint_idx(i: int) -> float:
        G.check_time()
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise G.GuardError("helper", f"{HELPER}(...): expected an integer keypoint index, got {type(i).__name__}")
        if not 0 <= int(i) < ctx.num_keypoints:
            raise G.GuardError("helper", f"{HELPER}({int(i) if abs(int(i)) < 10**9 else '<huge>'}): "
                               f"index outside 0..{ctx.num_keypoints - 1}")
        if ctx.table is not None:
            value = float(ctx.table[int(i)])
            if math.isnan(value):
                raise G.GuardError("helper", f"{HELPER}({int(i)}): the caller's grasp cost is unavailable")
            return value
        if ctx.fn is None:
            return 0.0
        return float(ctx.fn(int(i)))

    return get_grasping_cost_by_keypoint_idx


def _last_line(fn: ast.FunctionDef) -> int:
    return max((getattr(n, "end_lineno", None) or getattr(n, "lineno", fn.lineno) for n in ast.walk(fn)),
               default=fn.lineno)


class SandboxModule:
    """The compiled, checked functions of one program, run in *this* process.

    ``parse_program`` never runs these here: it hosts one in a sandbox process
    (``isolation.WorkerModule``). Direct use is for the worker itself and for benchmarks.
    """

    def __init__(self, functions: list[ast.FunctionDef], source: str):
        self.source = source
        self.filename = FILENAME
        self._ctx = _GraspContext()
        names = frozenset(fn.name for fn in functions)
        for fn in functions:
            check_function(fn, source, names)
        self.lines = {fn.name: fn.lineno for fn in functions}
        self.last_lines = {fn.name: _last_line(fn) for fn in functions}
        try:
            tree = ast.Module(body=[_Rewriter().visit(copy.deepcopy(fn)) for fn in functions], type_ignores=[])
            ast.fix_missing_locations(tree)
            code = compile(tree, self.filename, "exec")
        except (RecursionError, MemoryError, ValueError, SyntaxError) as exc:
            raise ConstraintRuleError("depth", f"cannot compile: {type(exc).__name__}", None, None, source) from None
        self.namespace: dict[str, Any] = {"__builtins__": {}, "np": G.safe_numpy(), HELPER: _make_helper(self._ctx)}
        self.namespace.update(G.SAFE_BUILTINS)
        self.namespace.update(G.GUARD_NAMES)
        self.namespace["__hg_return"] = guarded_return
        # only 'def' statements with no defaults/decorators/annotations: executing defines, runs nothing
        exec(code, self.namespace)  # noqa: S102
        self.functions: dict[str, Callable] = {fn.name: self.namespace.pop(fn.name) for fn in functions}

    def call(self, name: str, end_effector: np.ndarray, keypoints: np.ndarray, *,
             grasp_cost: Callable[[int], float] | None = None, grasp_table: np.ndarray | None = None,
             time_limit: float = DEFAULT_TIME_LIMIT, max_events: int = DEFAULT_MAX_EVENTS,
             max_bytes: int = G.MAX_CALL_BYTES, deadline: float | None = None) -> float:
        """Run one function on copies of the inputs under the budget; return its scalar cost."""
        ee = np.array(end_effector, dtype=float).reshape(3)
        kp = np.array(keypoints, dtype=float).reshape(-1, 3)
        ctx = self._ctx
        ctx.fn, ctx.table, ctx.num_keypoints = grasp_cost, grasp_table, len(kp)
        G.start_budget(time_limit, max_events, deadline)
        G.start_allocation(max_bytes)
        try:
            out = self.functions[name](ee, kp)
        except G.GuardError as exc:
            cls = ConstraintTimeout if exc.rule == "timeout" else ConstraintCallError
            raise cls(name, self._line(exc), G.short(str(exc)), exc.rule) from None
        except MemoryError as exc:
            raise ConstraintCallError(name, self._line(exc), "ran out of memory", "memory") from None
        except RecursionError as exc:
            raise ConstraintCallError(name, self._line(exc), "nested too deeply", "recursion") from None
        except Exception as exc:  # anything the untrusted code raised becomes a typed error
            raise ConstraintCallError(name, self._line(exc), f"{type(exc).__name__}: {G.short(str(exc))}") from None
        finally:
            ctx.fn, ctx.table = None, None
            G.stop_allocation()
            G.stop_budget()
        if type(out) is not float:  # fell off the end: every 'return' goes through guarded_return
            raise ConstraintCallError(name, self.last_lines.get(name), f"returned {type(out).__name__}, "
                                      "expected a number", "return-type")
        return out

    def _line(self, exc: BaseException) -> int | None:
        """Innermost line of the sandboxed code in the traceback."""
        line, tb = None, exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == self.filename:
                line = tb.tb_lineno
            tb = tb.tb_next
        return line


def parse_source(text: str, source: str = "<program>") -> ast.Module:
    """Parse program text with size and depth limits; syntax errors become rule errors with a line."""
    if len(text) > MAX_SOURCE_CHARS:
        raise ConstraintRuleError("size", f"program has {len(text)} characters (limit {MAX_SOURCE_CHARS})",
                                  None, None, source)
    try:
        tree = ast.parse(text, filename=source)
    except SyntaxError as exc:
        raise ConstraintRuleError("syntax", G.short(exc.msg or "invalid syntax"), exc.lineno, None, source) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ConstraintRuleError("syntax", f"cannot parse: {type(exc).__name__}: {G.short(str(exc), 120)}",
                                  None, None, source) from None
    check_depth(tree, source)
    return tree

