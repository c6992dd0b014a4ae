"""Runtime guards for sandboxed constraint code: bounded operators, numpy and builtins.

Static checks cannot know sizes, and a single C-level operation (``10**10**9``,
``[0] * 10**10``, a broadcast of two long vectors) can hang or exhaust memory where no
Python-level time limit can interrupt it. The sandbox rewrites every operator, comparison
and subscript into these guards, and only exposes wrapped numpy functions and builtins,
so every value stays below ``MAX_ELEMENTS`` and every integer below ``MAX_INT_BITS``.

Every guard also checks the call's deadline (``BUDGET``), so straight-line code (no loop
to tick) is stopped at its next operator or numpy call; and every size is computed from
the arguments *before* numpy allocates (shape / ``num`` / ``shape=`` of ``*_like``, the
broadcast of array endpoints, positional dtypes). Python integers outside int64 never
reach numpy, where they would turn into object arrays of unbounded big-int arithmetic.

These guards are the interpreter-level layer; the OS-level layer (a separate process
under memory / CPU rlimits and a wall-clock watchdog) is in ``isolation.py``.
"""

from __future__ import annotations

import math
import operator
import threading
import time
from types import MappingProxyType
from typing import Any, Callable

import numpy as np

MAX_ELEMENTS = 1_000_000  # largest array / sequence a constraint may build
MAX_INT_BITS = 4096  # largest Python int a constraint may build
MAX_RANGE = 1_000_000
MAX_CALL_BYTES = 256 * 2**20  # memory one call may allocate in arrays and sequences, all together
MAX_SVD_WORK = 20_000_000  # m * n * min(m, n) of a matrix norm that needs singular values
MAX_MESSAGE = 400  # characters of an error message kept
MAX_ARRAY_ITEMS = 100_000  # items min / max / sum may walk when they are arrays (one C loop, no time check)
_I64_MIN, _I64_MAX = -(2**63), 2**63 - 1


class GuardError(Exception):
    """A runtime guard refused an operation (converted to ConstraintCallError by the caller)."""

    def __init__(self, rule: str, detail: str):
        self.rule = rule
        super().__init__(detail)


# ----------------------------------------------------------------------------- time budget
class _Budget(threading.local):
    """Per-thread step counter and deadline of the running call (deadline -inf: no call).

    Loop bodies and comprehensions tick it; every guard below checks the deadline, so
    straight-line code is stopped at its next guarded operation as well.
    """

    events: int = 0
    max_events: int = 0
    deadline: float = -math.inf
    time_limit: float = 0.0


BUDGET = _Budget()


def start_budget(time_limit: float, max_events: int, deadline: float | None = None) -> None:
    b = BUDGET
    b.events, b.max_events, b.time_limit = 0, max_events, time_limit
    end = time.perf_counter() + time_limit
    b.deadline = end if deadline is None else min(end, deadline)


def stop_budget() -> None:
    BUDGET.deadline = -math.inf


def check_time() -> None:
    """Raise once the running call is past its deadline (always, outside a call)."""
    if time.perf_counter() > BUDGET.deadline:
        raise GuardError("timeout", f"stopped after the {BUDGET.time_limit:g} s time limit")


def tick() -> bool:
    """One loop iteration / comprehension element."""
    b = BUDGET
    b.events += 1
    if b.events > b.max_events:
        raise GuardError("timeout", f"stopped after {b.max_events} loop iterations")
    if time.perf_counter() > b.deadline:
        raise GuardError("timeout", f"stopped after the {b.time_limit:g} s time limit")
    return True


# ----------------------------------------------------------------------------- memory budget
class _Allocation(threading.local):
    """Bytes allocated by the current sandboxed call on this thread (None limit: not in a call)."""

    used: int = 0
    limit: int | None = None


ALLOCATION = _Allocation()


def start_allocation(limit: int = MAX_CALL_BYTES) -> None:
    ALLOCATION.used, ALLOCATION.limit = 0, limit


def stop_allocation() -> None:
    ALLOCATION.limit = None


def charge_bytes(n: int) -> None:
    """Count ``n`` bytes against the current call's budget (no-op outside a call)."""
    limit = ALLOCATION.limit
    if limit is not None:
        ALLOCATION.used += n
        if ALLOCATION.used > limit:
            raise GuardError("memory", f"the call allocated over {limit // 2**20} MiB")


def charge(value: Any) -> Any:
    """Count a freshly built array / sequence against the call's memory budget; return it."""
    t = type(value)
    if t is np.ndarray:
        if value.dtype.hasobject:
            raise GuardError("dtype", "an operation built an array of Python objects")
        charge_bytes(value.nbytes)
    elif t is list or t is tuple or t is str or t is bytes:
        charge_bytes(8 * len(value))
        if t is tuple:
            for v in value[:8]:  # np.where / linspace(retstep) return arrays in a tuple
                if type(v) is np.ndarray:
                    charge(v)
    return value


# ----------------------------------------------------------------------------- sizes
def _size(x: Any) -> int:
    """Element count of an array-like argument (nested lists summed; ranges by length; scalars 1).

    Bounded work: shared or self-referential nesting (``[[[]] * n] * n``) returns a count
    above MAX_ELEMENTS after visiting at most 2 * MAX_ELEMENTS items instead of hanging.
    """
    t = type(x)
    if t is np.ndarray:
        return int(x.size)
    if t is range:
        return max(len(x), 1)
    if not isinstance(x, (list, tuple)):
        return 1
    total, visited, stack = 0, 0, [x]
    while stack:
        for v in stack.pop():
            visited += 1
            if isinstance(v, (list, tuple)):
                stack.append(v)
            elif type(v) is np.ndarray:
                total += int(v.size)
            elif type(v) is range:
                total += len(v)
            else:
                total += 1
            if total > MAX_ELEMENTS or visited > 2 * MAX_ELEMENTS:
                return MAX_ELEMENTS + 1
    return max(total, 1)


def _is_big_int(x: Any) -> bool:
    return type(x) is int and not _I64_MIN <= x <= _I64_MAX


_SAFE_DTYPES = frozenset({"float", "float64", "float32", "int", "int64", "int32", "bool", "f8", "f4", "i8", "i4"})
_SAFE_STRINGS = _SAFE_DTYPES | {"fro", "nuc", "C", "F", "A", "K"}
_SCALARS = (bool, float, complex, np.bool_, np.floating, np.integer, np.complexfloating)


def _check_value(x: Any, where: str) -> int:
    """Validate one numpy argument before numpy sees it; return its element count.

    Refused: Python ints outside int64 (numpy would build object arrays and run unbounded
    big-int arithmetic), strings / dtypes other than plain numeric dtypes (structured,
    sub-array and huge string dtypes allocate before any size check), object arrays and
    anything that is not a number, array, list, tuple, range, None or the type ``float``.
    Nested lists are walked with a bound on the work (see ``_size``).
    """
    t = type(x)
    if t is np.ndarray:
        if x.dtype.hasobject or x.dtype.kind not in "biufc":
            raise GuardError("dtype", f"{where}: arrays of dtype {x.dtype} are not allowed")
        return int(x.size)
    if t is int:
        if not _I64_MIN <= x <= _I64_MAX:
            raise GuardError("size", f"{where}: integer of {x.bit_length()} bits does not fit numpy's int64")
        return 1
    if x is None or isinstance(x, _SCALARS):
        return 1
    if t is str:
        if x not in _SAFE_STRINGS:
            raise GuardError("dtype", f"{where}: argument {x[:40]!r} is not allowed (dtypes: {sorted(_SAFE_DTYPES)})")
        return 1
    if x is float:
        return 1
    if t is range:
        return max(len(x), 1)
    if t is list or t is tuple:
        total, visited, stack = 0, 0, [x]
        while stack:
            for v in stack.pop():
                visited += 1
                if visited > 2 * MAX_ELEMENTS:
                    raise GuardError("size", f"{where}: argument nests more than {2 * MAX_ELEMENTS} items")
                tv = type(v)
                if tv is list or tv is tuple:
                    stack.append(v)
                    continue
                if tv is float or tv is bool:
                    total += 1
                elif tv is int:
                    if not _I64_MIN <= v <= _I64_MAX:
                        raise GuardError("size", f"{where}: integer of {v.bit_length()} bits does not fit numpy's int64")
                    total += 1
                elif tv is np.ndarray or tv is range or isinstance(v, _SCALARS):
                    total += _check_value(v, where)
                else:
                    raise GuardError("argument", f"{where}: a {tv.__name__} inside a list is not allowed")
                if total > MAX_ELEMENTS or visited > 2 * MAX_ELEMENTS:
                    raise GuardError("size", f"{where}: argument has more than {MAX_ELEMENTS} elements")
        return max(total, 1)
    raise GuardError("argument", f"{where}: an argument of type {t.__name__} is not allowed")


def _check_args(where: str, args: tuple, kwargs: dict) -> int:
    """Validate every argument; return the product of their element counts (a bound on the work)."""
    n = 1
    for a in args:
        n *= _check_value(a, where)
    for k, a in kwargs.items():
        n *= _check_value(a, f"{where}({k}=...)")
    return n


def _check_result(out: Any, where: str) -> Any:
    if type(out) is np.ndarray and out.size > MAX_ELEMENTS:
        raise GuardError("size", f"{where} returned {out.size} elements (limit {MAX_ELEMENTS})")
    return charge(out)


# ----------------------------------------------------------------------------- operators
BINOPS: dict[str, Callable[[Any, Any], Any]] = {
    "Add": operator.add, "Sub": operator.sub, "Mult": operator.mul, "Div": operator.truediv,
    "FloorDiv": operator.floordiv, "Mod": operator.mod, "Pow": operator.pow, "MatMult": operator.matmul,
    "LShift": operator.lshift, "RShift": operator.rshift, "BitAnd": operator.and_, "BitOr": operator.or_,
    "BitXor": operator.xor,
}
CMPOPS: dict[str, Callable[[Any, Any], Any]] = {
    "Lt": operator.lt, "LtE": operator.le, "Gt": operator.gt, "GtE": operator.ge,
    "Eq": operator.eq, "NotEq": operator.ne, "Is": operator.is_, "IsNot": operator.is_not,
    "In": lambda a, b: a in b, "NotIn": lambda a, b: a not in b,
}
_SEQ = (str, bytes, list, tuple)
_FLOATS = (float, np.float64)
_INTS = (int, np.integer)


def _is_arrayish(x: Any) -> bool:
    return isinstance(x, (np.ndarray, np.generic, list, tuple))


def _check_result_bound(a: Any, b: Any, what: str) -> None:
    """Refuse a broadcast whose result would exceed MAX_ELEMENTS (checked before computing)."""
    bound = _size(a) * _size(b)
    if bound <= MAX_ELEMENTS:
        return
    try:
        shape = np.broadcast_shapes(np.shape(a) if type(a) is np.ndarray else (_size(a),),
                                    np.shape(b) if type(b) is np.ndarray else (_size(b),))
    except ValueError:
        shape = (bound,)
    if math.prod(shape) > MAX_ELEMENTS:
        raise GuardError("size", f"{what} would build {math.prod(shape)} elements (limit {MAX_ELEMENTS})")


def _check_int_bits(op: str, a: int, b: int) -> None:
    bits_a, bits_b = abs(a).bit_length(), abs(b).bit_length()
    if max(bits_a, bits_b) > MAX_INT_BITS:
        raise GuardError("size", f"integer operand is too large (limit {MAX_INT_BITS} bits)")
    if op == "Pow" and b > 0 and bits_a > 1 and bits_a * b > MAX_INT_BITS:
        raise GuardError("size", f"{a} ** {b} is too large (limit {MAX_INT_BITS} bits)")
    if op == "Mult" and bits_a + bits_b > MAX_INT_BITS:
        raise GuardError("size", f"integer product is too large (limit {MAX_INT_BITS} bits)")
    if op == "LShift" and b > 0 and bits_a > 0 and bits_a + b > MAX_INT_BITS:
        raise GuardError("size", f"{a} << {b} is too large (limit {MAX_INT_BITS} bits)")
    if op in ("Add", "Sub") and max(bits_a, bits_b) + 1 > MAX_INT_BITS:
        raise GuardError("size", f"integer sum is too large (limit {MAX_INT_BITS} bits)")


def _check_seq(op: str, a: Any, b: Any) -> None:
    if op == "Mod" and isinstance(a, (str, bytes)):
        raise GuardError("format", "string formatting with % is not allowed")
    if op == "Mult":
        seq, n = (a, b) if isinstance(a, _SEQ) else (b, a)
        if isinstance(seq, _SEQ) and isinstance(n, _INTS) and len(seq) * max(int(n), 0) > MAX_ELEMENTS:
            raise GuardError("size", f"sequence repetition would build {len(seq) * int(n)} items (limit {MAX_ELEMENTS})")
    if op == "Add" and isinstance(a, _SEQ) and isinstance(b, _SEQ) and len(a) + len(b) > MAX_ELEMENTS:
        raise GuardError("size", f"concatenation would build {len(a) + len(b)} items (limit {MAX_ELEMENTS})")


def guarded_binop(op: str, a: Any, b: Any) -> Any:
    """``a <op> b`` after refusing results too large to compute safely."""
    if time.perf_counter() > BUDGET.deadline:
        check_time()
    ta, tb = type(a), type(b)
    if ta is np.ndarray or ta in _FLOATS:  # fast paths: the common float / small-array cases
        if tb in _FLOATS or (tb is int and _I64_MIN <= b <= _I64_MAX) or (
            tb is np.ndarray and (ta in _FLOATS or a.size * b.size <= MAX_ELEMENTS)
        ):
            return charge(BINOPS[op](a, b))
    elif ta is int and _I64_MIN <= a <= _I64_MAX and (tb in _FLOATS or tb is np.ndarray):
        return charge(BINOPS[op](a, b))
    if isinstance(a, _INTS) and isinstance(b, _INTS):  # np.int64 and Python int mix into Python ints
        _check_int_bits(op, int(a), int(b))
    elif _is_big_int(a) or _is_big_int(b):
        other = b if _is_big_int(a) else a
        if not isinstance(other, (int, float)):
            raise GuardError("size", f"operator {op}: integers outside int64 may only meet Python numbers")
    if isinstance(a, _SEQ) or isinstance(b, _SEQ):
        if isinstance(a, (str, bytes)) or isinstance(b, (str, bytes)) or not (
            _is_arrayish(a) and _is_arrayish(b) and (isinstance(a, np.ndarray) or isinstance(b, np.ndarray))
        ):
            _check_seq(op, a, b)
        else:
            _check_value(a, f"operator {op}")
            _check_value(b, f"operator {op}")
            _check_result_bound(a, b, f"operator {op}")
    elif isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        _check_result_bound(a, b, f"operator {op}")
    return charge(BINOPS[op](a, b))


def guarded_compare(op: str, a: Any, b: Any) -> Any:
    """One comparison, with the same broadcast bound as arithmetic."""
    if time.perf_counter() > BUDGET.deadline:
        check_time()
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if _is_big_int(a) or _is_big_int(b):
            raise GuardError("size", f"comparison {op}: integers outside int64 may not meet arrays")
        _check_result_bound(a, b, f"comparison {op}")
    return charge(CMPOPS[op](a, b))


def _index_parts(idx: Any) -> tuple:
    return idx if isinstance(idx, tuple) else (idx,)


def guarded_getitem(obj: Any, idx: Any) -> Any:
    """``obj[idx]``; fancy indexing may not build more than MAX_ELEMENTS elements."""
    if time.perf_counter() > BUDGET.deadline:
        check_time()
    if type(idx) is int or type(idx) is slice:
        return obj[idx]
    parts = _index_parts(idx)
    fancy = [p for p in parts if isinstance(p, (np.ndarray, list, range))]
    if fancy:
        shapes = []
        for p in fancy:
            if type(p) is not np.ndarray:
                n = _size(p)
                if n > MAX_ELEMENTS:
                    raise GuardError("size", f"fancy index of more than {MAX_ELEMENTS} elements")
                _check_value(p, "index")
                shapes.append((n,) if type(p) is range else np.shape(p))
            else:
                shapes.append(p.shape)
        try:
            n = math.prod(np.broadcast_shapes(*shapes))
        except ValueError:
            n = 1  # numpy raises its own IndexError
        bound = n * _size(obj) if isinstance(obj, np.ndarray) else n
        if bound > MAX_ELEMENTS:
            raise GuardError("size", f"fancy index could build {bound} elements (limit {MAX_ELEMENTS})")
        return charge(obj[idx])
    out = obj[idx]
    return charge(out) if type(out) is list or type(out) is tuple else out  # list slices copy


# ----------------------------------------------------------------------------- builtins
def _range(*args: int) -> range:
    check_time()
    r = range(*args)
    if len(r) > MAX_RANGE:
        raise GuardError("size", f"range of {len(r)} items (limit {MAX_RANGE})")
    return r


def _checked_iterable(fn: Callable, name: str) -> Callable:
    """min/max/sum refusing oversized ranges and (for sum) non-numeric start values."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        check_time()
        for a in args[:1]:
            if isinstance(a, range) and len(a) > MAX_RANGE:
                raise GuardError("size", f"{name}() over {len(a)} items (limit {MAX_RANGE})")
            if isinstance(a, (list, tuple)):
                if _size(a) > MAX_ELEMENTS:
                    raise GuardError("size", f"{name}() over more than {MAX_ELEMENTS} elements")
                # one uninterruptible C loop: a million array additions / comparisons take seconds
                if len(a) > MAX_ARRAY_ITEMS and any(type(v) is not float and type(v) is not int for v in a):
                    raise GuardError("size", f"{name}() over {len(a)} items that are not plain numbers "
                                     f"(limit {MAX_ARRAY_ITEMS})")
        if name == "sum":
            start = args[1] if len(args) > 1 else kwargs.get("start", 0)
            if not isinstance(start, (int, float, np.ndarray, np.generic)) or isinstance(start, bool):
                raise GuardError("size", "sum() start must be a number or an array")
            first = args[0] if args else None
            if isinstance(start, (np.ndarray, np.generic)) and isinstance(first, (list, tuple, range)) \
                    and len(first) * max(_size(start), 1) > MAX_ELEMENTS and len(first) > MAX_ARRAY_ITEMS:
                raise GuardError("size", f"sum() of {len(first)} items onto an array (limit {MAX_ARRAY_ITEMS})")
        return charge(fn(*args, **kwargs))

    wrapper.__name__ = name
    return wrapper


def _abs(x: Any) -> Any:
    check_time()
    return charge(abs(x))


_abs.__name__ = "abs"

SAFE_BUILTINS: dict[str, Callable] = {
    "abs": _abs,
    "min": _checked_iterable(min, "min"),
    "max": _checked_iterable(max, "max"),
    "sum": _checked_iterable(sum, "sum"),
    "len": len,  # O(1); len(range) stays below MAX_RANGE
    "range": _range,
    "float": float,  # O(1); also the dtype=float a program may pass to numpy
}

# ----------------------------------------------------------------------------- numpy
_NP_FUNCS = (
    "abs", "absolute", "sqrt", "square", "exp", "log", "sin", "cos", "tan", "arcsin", "arccos", "arctan",
    "arctan2", "degrees", "radians", "deg2rad", "rad2deg", "clip", "maximum", "minimum", "max", "min", "amax",
    "amin", "sum", "mean", "median", "std", "var", "dot", "cross", "inner", "vdot", "matmul", "array", "asarray",
    "zeros", "ones", "full", "zeros_like", "ones_like", "eye", "identity", "linspace", "arange", "stack",
    "vstack", "hstack", "concatenate", "where", "sign", "floor", "ceil", "round", "isclose", "allclose", "any",
    "all", "argmin", "argmax", "hypot", "power", "multiply", "add", "subtract", "divide", "negative",
    "reshape", "transpose", "squeeze", "expand_dims",
)
_NP_LINALG = ("norm",)
_NP_CONSTS = {"pi": np.pi, "e": np.e, "inf": np.inf, "newaxis": None}
NP_ALLOWED = frozenset(_NP_FUNCS) | frozenset(f"linalg.{n}" for n in _NP_LINALG) | frozenset(_NP_CONSTS)


def _arg(args: tuple, kwargs: dict, pos: int, name: str, default: Any = None) -> Any:
    if len(args) > pos:
        return args[pos]
    return kwargs.get(name, default)


def _shape_elements(shape: Any) -> int:
    """Element count of a shape argument (an int, a sequence of ints or a small int array)."""
    if isinstance(shape, (int, np.integer)):
        return max(int(shape), 0)
    if isinstance(shape, np.ndarray):
        if shape.size > 64:
            raise GuardError("size", "a shape may have at most 64 dimensions")
        shape = shape.reshape(-1).tolist()
    if isinstance(shape, (list, tuple, range)):
        if len(shape) > 64:
            raise GuardError("size", "a shape may have at most 64 dimensions")
        dims = []
        for d in shape:
            if not isinstance(d, (int, np.integer, float)):
                raise GuardError("argument", f"shape entry of type {type(d).__name__}")
            dims.append(max(int(d), 0))
        return math.prod(dims)
    if isinstance(shape, float):
        return max(int(shape), 0)
    raise GuardError("argument", f"a shape of type {type(shape).__name__}")


def _broadcast_bound(a: Any, b: Any) -> int:
    """An upper bound on the broadcast size of two arguments (exact for arrays)."""
    if type(a) is np.ndarray and type(b) is np.ndarray:
        try:
            return math.prod(np.broadcast_shapes(a.shape, b.shape))
        except ValueError:
            return 1
    sa, sb = _size(a), _size(b)
    return max(sa, sb) if min(sa, sb) == 1 else sa * sb


def _constructor_size(name: str, args: tuple, kwargs: dict) -> int | None:
    """Element count a constructor will allocate, computed before it runs (None: not a constructor)."""
    if name in ("zeros", "ones"):
        return _shape_elements(_arg(args, kwargs, 0, "shape", 1))
    if name == "full":
        return max(_shape_elements(_arg(args, kwargs, 0, "shape", 1)), _size(_arg(args, kwargs, 1, "fill_value", 0)))
    if name in ("zeros_like", "ones_like"):
        shape = _arg(args, kwargs, 4, "shape", None)
        return _size(_arg(args, kwargs, 0, "a", 0)) if shape is None else _shape_elements(shape)
    if name in ("eye", "identity"):
        n = _shape_elements(_arg(args, kwargs, 0, "N" if name == "eye" else "n", 1))
        m = _arg(args, kwargs, 1, "M", None) if name == "eye" else None
        return n * (n if m is None else _shape_elements(m))
    if name == "linspace":
        num = _shape_elements(_arg(args, kwargs, 2, "num", 50))
        return num * _broadcast_bound(_arg(args, kwargs, 0, "start", 0), _arg(args, kwargs, 1, "stop", 0))
    if name == "arange":
        nums = [a for a in args[:3]] + [kwargs[k] for k in ("start", "stop", "step") if k in kwargs]
        r = [float(a) for a in nums]
        if not r:
            return 0
        start, stop, step = (0.0, r[0], 1.0) if len(r) == 1 else (r[0], r[1], r[2] if len(r) > 2 else 1.0)
        if step == 0 or not all(math.isfinite(v) for v in (start, stop, step)):
            return MAX_ELEMENTS + 1 if step != 0 else 0
        return max(0, math.ceil((stop - start) / step))
    return None


_CONSTRUCTORS = frozenset({"zeros", "ones", "full", "zeros_like", "ones_like", "eye", "identity", "linspace", "arange"})


def _norm_work(args: tuple, kwargs: dict) -> int:
    """Cost of ``np.linalg.norm``: singular values of every matrix for ord 2, -2, 'nuc'."""
    order = _arg(args, kwargs, 1, "ord", None)
    if not (isinstance(order, str) and order == "nuc") and order not in (2, -2):
        return 0
    x = _arg(args, kwargs, 0, "x", 0)
    shape = x.shape if type(x) is np.ndarray else np.shape(np.asarray(x)) if _size(x) <= MAX_ELEMENTS else (0,)
    axis = _arg(args, kwargs, 2, "axis", None)
    if len(shape) < 2 or (axis is not None and not (isinstance(axis, tuple) and len(axis) == 2)):
        return 0
    m, n = shape[-2], shape[-1]
    return math.prod(shape) * min(m, n)


def _wrap_np(name: str, fn: Callable) -> Callable:
    """A numpy function that refuses over-large inputs/outputs and odd dtypes, before it runs."""
    constructor = name in _CONSTRUCTORS
    where = f"np.{name}"

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        check_time()
        n = _check_args(where, args, kwargs)
        if constructor:
            n = _constructor_size(name, args, kwargs)
        if n > MAX_ELEMENTS:
            raise GuardError("size", f"{where} would handle about {n} elements (limit {MAX_ELEMENTS})")
        if name == "linalg.norm" and _norm_work(args, kwargs) > MAX_SVD_WORK:
            raise GuardError("size", f"{where}: the singular values of so large a matrix are too costly")
        return _check_result(fn(*args, **kwargs), where)

    wrapper.__name__ = name
    return wrapper


class _Namespace:
    """Plain attribute bag; the sandbox only lets code read allow-listed attributes of it."""

    __slots__ = ("__dict__",)

    def __init__(self, items: dict[str, Any]):
        self.__dict__.update(items)


def safe_numpy() -> _Namespace:
    """The ``np`` a constraint sees: wrapped allow-listed functions and constants only."""
    items: dict[str, Any] = {n: _wrap_np(n, getattr(np, n)) for n in _NP_FUNCS}
    items.update(_NP_CONSTS)
    items["linalg"] = _Namespace({n: _wrap_np(f"linalg.{n}", getattr(np.linalg, n)) for n in _NP_LINALG})
    return _Namespace(items)


# attributes allowed on values other than ``np`` (ndarray read-only views and reductions)
VALUE_ATTRS = frozenset(
    {"T", "shape", "size", "ndim", "sum", "mean", "max", "min", "reshape", "flatten", "copy", "item", "tolist"}
)


def guarded_getattr(obj: Any, name: str) -> Any:
    """An allow-listed attribute; methods come back wrapped so what they build is checked and charged."""
    if time.perf_counter() > BUDGET.deadline:
        check_time()
    value = getattr(obj, name)
    if not callable(value):
        return value
    where = f".{name}()"

    def method(*args: Any, **kwargs: Any) -> Any:
        check_time()
        _check_args(where, args, kwargs)
        out = value(*args, **kwargs)
        if type(out) is list:  # tolist(): pointers plus one boxed number per element
            charge_bytes(32 * _size(out))
            return out
        return _check_result(out, where) if type(out) is np.ndarray else out

    return method


GUARD_NAMES = MappingProxyType({
    "__hg_getattr": guarded_getattr,
    "__hg_binop": guarded_binop,
    "__hg_compare": guarded_compare,
    "__hg_getitem": guarded_getitem,
    "__hg_tick": tick,
})


def short(text: str, limit: int = MAX_MESSAGE) -> str:
    """A message safe to show: printable ASCII, at most ``limit`` characters."""
    clean = "".join(c if 32 <= ord(c) < 127 else "?" for c in text[: limit + 1])
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."


def printable(text: str, limit: int) -> str:
    """``text`` without control / escape characters (a terminal shows it as it is), at most ``limit`` long."""
    clean = "".join(c if c.isprintable() or c == "\n" else "?" for c in str(text)[: limit + 1])
    return clean if len(clean) <= limit else clean[: limit - 3] + "..."
