"""Keep a task's constraint program inside its source HDF5 file (``data`` attributes).

Generation then reads labels and program from one file, and the program text it runs is
the text that was checked (it is re-checked on load all the same).
"""

from __future__ import annotations

import os

import h5py

from ..errors import ConstraintError
from .program import ConstraintProgram, parse_program

ATTR_TEXT = "hybridgen_constraint_program"
ATTR_ORIGIN = "hybridgen_constraint_origin"


def save_program(path: str | os.PathLike, program: ConstraintProgram) -> None:
    """Store the program's source and origin on ``data`` (replacing any earlier one)."""
    with h5py.File(path, "a") as f:
        if "data" not in f:
            raise ConstraintError(f"{path}: no 'data' group to store the constraint program on")
        f["data"].attrs[ATTR_TEXT] = program.source_text
        f["data"].attrs[ATTR_ORIGIN] = program.origin


def load_stored_program(path: str | os.PathLike) -> ConstraintProgram | None:
    """The stored program, re-checked; None when the file has none."""
    with h5py.File(path, "r") as f:
        attrs = f["data"].attrs if "data" in f else {}
        if ATTR_TEXT not in attrs:
            return None
        text, origin = attrs[ATTR_TEXT], attrs.get(ATTR_ORIGIN, str(path))
    text = text.decode() if isinstance(text, bytes) else str(text)
    origin = origin.decode() if isinstance(origin, bytes) else str(origin)
    return parse_program(text, origin=origin)
