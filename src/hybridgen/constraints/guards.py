"""Runtime guards for sandboxed constraint code: bounded operators, numpy and builtins.

Static checks cannot know sizes, and a single C-level operation (``10**10**9``,
``[0] * 10**10``, a broadcast of two long vectors) can hang or exhaust memory where no
Python-level time limit can interrupt it. The sandbox rewrites every operator, comparison
and subscript into these guards, and only exposes wrapped numpy functions and builtins,
so every value stays below ``MAX_ELEMENTS`` and every integer below ``MAX_INT_BITS``.
"""

from __future__ import annotations

import math
import operator
import threading
from types import MappingProxyType
from typing import Any, Callable

import numpy as np

MAX_ELEMENTS = 1_000_000  # largest array / sequence a constraint may build
MAX_INT_BITS = 4096  # largest Python int a constraint may build
MAX_RANGE = 1_000_000
MAX_CALL_BYTES = 256 * 2**20  # memory one call may allocate in arrays and sequences, all together


class GuardError(Exception):
    """A runtime guard refused an operation (converted to ConstraintCallError by the caller)."""

    def __init__(self, rule: str, detail: str):
        self.rule = rule
        super().__init__(detail)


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
        charge_bytes(value.nbytes)
    elif t is list or t is tuple or t is str or t is bytes:
        charge_bytes(8 * len(value))
    return value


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


def _size(x: Any) -> int:
    """Element count of an array-like argument (nested lists summed; scalars are 1).

    Bounded work: shared or self-referential nesting (``[[[]] * n] * n``) returns a count
    above MAX_ELEMENTS after visiting at most 2 * MAX_ELEMENTS items instead of hanging.
    """
    if type(x) is np.ndarray:
        return int(x.size)
    if not isinstance(x, (list, tuple)):
        return 1
    total, visited, stack = 0, 0, [x]
    while stack:
        for v in stack.pop():
            visited += 1
            if isinstance(v, (list, tuple)):
                stack.append(v)
            else:
                total += int(v.size) if isinstance(v, np.ndarray) else 1
            if total > MAX_ELEMENTS or visited > 2 * MAX_ELEMENTS:
                return MAX_ELEMENTS + 1
    return max(total, 1)


def _is_arrayish(x: Any) -> bool:
    return isinstance(x, (np.ndarray, np.generic, list, tuple))


def _check_result_bound(a: Any, b: Any, what: str) -> None:
    """Refuse a broadcast whose result would exceed MAX_ELEMENTS (checked before computing)."""
    bound = _size(a) * _size(b)
    if bound <= MAX_ELEMENTS:
        return
    try:
        shape = np.broadcast_shapes(np.shape(a), np.shape(b))
    except ValueError:
        return  # incompatible shapes: numpy raises its own error
    if math.prod(shape) > MAX_ELEMENTS:
        raise GuardError("size", f"{what} would build {math.prod(shape)} elements (limit {MAX_ELEMENTS})")


def _check_int_bits(op: str, a: int, b: int) -> None:
    bits_a = abs(a).bit_length()
    if op == "Pow" and b > 0 and bits_a > 1 and bits_a * b > MAX_INT_BITS:
        raise GuardError("size", f"{a} ** {b} is too large (limit {MAX_INT_BITS} bits)")
    if op == "Mult" and bits_a + abs(b).bit_length() > MAX_INT_BITS:
        raise GuardError("size", f"integer product is too large (limit {MAX_INT_BITS} bits)")
    if op == "LShift" and b > 0 and bits_a + b > MAX_INT_BITS:
        raise GuardError("size", f"{a} << {b} is too large (limit {MAX_INT_BITS} bits)")


def _check_seq(op: str, a: Any, b: Any) -> None:
    if op == "Mod" and isinstance(a, (str, bytes)):
        raise GuardError("format", "string formatting with % is not allowed")
    if op == "Mult":
        seq, n = (a, b) if isinstance(a, _SEQ) else (b, a)
        if isinstance(seq, _SEQ) and isinstance(n, int) and len(seq) * max(n, 0) > MAX_ELEMENTS:
            raise GuardError("size", f"sequence repetition would build {len(seq) * n} items (limit {MAX_ELEMENTS})")
    if op == "Add" and isinstance(a, _SEQ) and isinstance(b, _SEQ) and len(a) + len(b) > MAX_ELEMENTS:
        raise GuardError("size", f"concatenation would build {len(a) + len(b)} items (limit {MAX_ELEMENTS})")


def guarded_binop(op: str, a: Any, b: Any) -> Any:
    """``a <op> b`` after refusing results too large to compute safely."""
    ta, tb = type(a), type(b)
    if ta is np.ndarray or ta in _FLOATS:  # fast paths: the common float / small-array cases
        if tb in _FLOATS or tb is int or (tb is np.ndarray and (ta in _FLOATS or a.size * b.size <= MAX_ELEMENTS)):
            return charge(BINOPS[op](a, b))
    elif ta is int and (tb in _FLOATS or tb is np.ndarray):
        return charge(BINOPS[op](a, b))
    if isinstance(a, int) and isinstance(b, int):
        _check_int_bits(op, a, b)
    elif isinstance(a, _SEQ) or isinstance(b, _SEQ):
        if isinstance(a, (str, bytes)) or isinstance(b, (str, bytes)) or not (
            _is_arrayish(a) and _is_arrayish(b) and (isinstance(a, np.ndarray) or isinstance(b, np.ndarray))
        ):
            _check_seq(op, a, b)
        else:
            _check_result_bound(a, b, f"operator {op}")
    elif isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        _check_result_bound(a, b, f"operator {op}")
    return charge(BINOPS[op](a, b))


def guarded_compare(op: str, a: Any, b: Any) -> Any:
    """One comparison, with the same broadcast bound as arithmetic."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        _check_result_bound(a, b, f"comparison {op}")
    return charge(CMPOPS[op](a, b))


def _index_parts(idx: Any) -> tuple:
    return idx if isinstance(idx, tuple) else (idx,)


def guarded_getitem(obj: Any, idx: Any) -> Any:
    """``obj[idx]``; fancy indexing may not build more than MAX_ELEMENTS elements."""
    if type(idx) is int or type(idx) is slice:
        return obj[idx]
    fancy = [np.shape(p) for p in _index_parts(idx) if isinstance(p, (np.ndarray, list))]
    if fancy:
        try:
            n = math.prod(np.broadcast_shapes(*fancy))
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
    r = range(*args)
    if len(r) > MAX_RANGE:
        raise GuardError("size", f"range of {len(r)} items (limit {MAX_RANGE})")
    return r


def _checked_iterable(fn: Callable, name: str) -> Callable:
    """min/max/sum refusing oversized ranges and (for sum) non-numeric start values."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        for a in args[:1]:
            if isinstance(a, range) and len(a) > MAX_RANGE:
                raise GuardError("size", f"{name}() over {len(a)} items (limit {MAX_RANGE})")
            if isinstance(a, (list, tuple)) and _size(a) > MAX_ELEMENTS:
                raise GuardError("size", f"{name}() over more than {MAX_ELEMENTS} elements")
        if name == "sum":
            start = args[1] if len(args) > 1 else kwargs.get("start", 0)
            if not isinstance(start, (int, float, np.ndarray, np.generic)) or isinstance(start, bool):
                raise GuardError("size", "sum() start must be a number or an array")
        return fn(*args, **kwargs)

    wrapper.__name__ = name
    return wrapper


SAFE_BUILTINS: dict[str, Callable] = {
    "abs": abs,
    "min": _checked_iterable(min, "min"),
    "max": _checked_iterable(max, "max"),
    "sum": _checked_iterable(sum, "sum"),
    "len": len,
    "range": _range,
    "float": float,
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
_SAFE_DTYPES = {"float", "float64", "float32", "int", "int64", "int32", "bool", float, int, bool, None}


def _constructor_size(name: str, args: tuple, kwargs: dict) -> int | None:
    """Element count a shape-taking constructor would allocate (None: not a constructor)."""
    if name in ("zeros", "ones", "full"):
        shape = args[0] if args else kwargs.get("shape", 1)
        dims = shape if isinstance(shape, (tuple, list)) else (shape,)
        return math.prod(int(d) for d in dims)
    if name in ("eye", "identity"):
        n = int(args[0] if args else kwargs.get("N", kwargs.get("n", 1)))
        m = int(args[1]) if name == "eye" and len(args) > 1 and args[1] is not None else n
        return n * m
    if name == "linspace":
        return int(args[2] if len(args) > 2 else kwargs.get("num", 50))
    if name == "arange":
        r = [float(a) for a in args]
        start, stop, step = (0.0, r[0], 1.0) if len(r) == 1 else (r[0], r[1], r[2] if len(r) > 2 else 1.0)
        return 0 if step == 0 else max(0, math.ceil((stop - start) / step))
    return None


def _arg_elements(args: tuple, kwargs: dict) -> int:
    """Product of the arguments' element counts: a bound on what a numpy call can build."""
    n = 1
    for a in args:
        t = type(a)
        if t is np.ndarray:
            n *= a.size
        elif t is list or t is tuple:
            n *= _size(a)
    for a in kwargs.values():
        n *= _size(a)
    return n


_CONSTRUCTORS = frozenset({"zeros", "ones", "full", "eye", "identity", "linspace", "arange"})


def _wrap_np(name: str, fn: Callable) -> Callable:
    """A numpy function that refuses over-large inputs/outputs and odd dtypes."""
    constructor = name in _CONSTRUCTORS

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        if kwargs and kwargs.get("dtype", None) not in _SAFE_DTYPES:
            raise GuardError("dtype", f"np.{name}: dtype={kwargs['dtype']!r} is not allowed")
        n = _constructor_size(name, args, kwargs) if constructor else _arg_elements(args, kwargs)
        if n > MAX_ELEMENTS:
            raise GuardError("size", f"np.{name} would handle about {n} elements (limit {MAX_ELEMENTS})")
        out = fn(*args, **kwargs)
        if type(out) is np.ndarray and (out.size > MAX_ELEMENTS or out.dtype == object):
            raise GuardError("size", f"np.{name} returned an unsupported array")
        return charge(out)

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
    """An allow-listed attribute; methods come back wrapped so what they build is charged."""
    value = getattr(obj, name)
    if not callable(value):
        return value

    def method(*args: Any, **kwargs: Any) -> Any:
        out = value(*args, **kwargs)
        if type(out) is list:  # tolist(): pointers plus one boxed number per element
            charge_bytes(32 * _size(out))
            return out
        return charge(out) if type(out) is np.ndarray else out

    return method


GUARD_NAMES = MappingProxyType({
    "__hg_getattr": guarded_getattr,
    "__hg_binop": guarded_binop,
    "__hg_compare": guarded_compare,
    "__hg_getitem": guarded_getitem,
})
