"""Keep a task's constraint program inside its source HDF5 file (``data`` attributes).

Generation then reads labels and program from one file. A stored program is data an
attacker may have written: on load it goes through ``parse_program`` like any other
(checked, compiled and sample-called in the sandbox process); the stored origin is only
a label (cleaned for printing) and changes nothing about how the program is checked.
"""

from __future__ import annotations

import os

import h5py

from ..errors import ConstraintError
from .errors import ConstraintRuleError
from .program import MAX_ANSWER_CHARS, ConstraintProgram, clean_origin, parse_program

ATTR_TEXT = "hybridgen_constraint_program"
ATTR_ORIGIN = "hybridgen_constraint_origin"


def save_program(path: str | os.PathLike, program: ConstraintProgram) -> None:
    """Store the program's source and origin on ``data`` (replacing any earlier one)."""
    with h5py.File(path, "a") as f:
        if "data" not in f:
            raise ConstraintError(f"{path}: no 'data' group to store the constraint program on")
        f["data"].attrs[ATTR_TEXT] = program.source_text
        f["data"].attrs[ATTR_ORIGIN] = program.origin


def _text(value: object, path: str, key: str, limit: int) -> str:
    if isinstance(value, bytes):
        if len(value) > 4 * limit:
            raise ConstraintRuleError("size", f"{path}: attribute data/{key} has {len(value)} bytes", None, None, path)
        try:
            return value.decode("utf-8")
        except UnicodeDecodeError:
            raise ConstraintRuleError("stored", f"{path}: attribute data/{key} is not UTF-8 text", None, None,
                                      path) from None
    if isinstance(value, str):
        if len(value) > limit:
            raise ConstraintRuleError("size", f"{path}: attribute data/{key} has {len(value)} characters", None, None,
                                      path)
        return value
    raise ConstraintRuleError("stored", f"{path}: attribute data/{key} is a {type(value).__name__}, expected text",
                              None, None, path)


def load_stored_program(path: str | os.PathLike) -> ConstraintProgram | None:
    """The stored program, checked like any program (``parse_program``); None when the file has none."""
    where = clean_origin(path)
    with h5py.File(path, "r") as f:
        attrs = f["data"].attrs if "data" in f else {}
        if ATTR_TEXT not in attrs:
            return None
        text = _text(attrs[ATTR_TEXT], where, ATTR_TEXT, MAX_ANSWER_CHARS)
        origin = attrs[ATTR_ORIGIN] if ATTR_ORIGIN in attrs else None
    # a label only: whatever it holds, it is cut and cleaned, never refused or believed
    if isinstance(origin, bytes):
        origin = origin[:4096].decode("utf-8", errors="replace")
    origin = origin[:4096] if isinstance(origin, str) else str(path)
    return parse_program(text, origin=clean_origin(origin))
