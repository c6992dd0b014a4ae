"""Bundled answers for the offline backend: one constraint program per task family.

Adding a task = dropping ``bundled/<family>.py.txt`` (and ``keypoints/bundled/<family>.json``
naming the keypoints it uses); nothing else changes. The files ship as package data.
"""

from __future__ import annotations

from importlib import resources
from ..errors import ConstraintError, TaskError
from ..tasks import get_task

_DIR = "bundled"


def _files():
    return resources.files("hybridgen.constraints").joinpath(_DIR)


def available_families() -> tuple[str, ...]:
    """Task families that have a bundled program."""
    names = [p.name for p in _files().iterdir() if p.name.endswith(".py.txt")]
    return tuple(sorted(n[: -len(".py.txt")] for n in names))


def family_of(task: str) -> str:
    """'square_d1' -> 'square' (variants share the family's answer): the registry's family, else the name less '_dN'."""
    try:
        return get_task(task).family
    except TaskError:
        return task.rsplit("_d", 1)[0] if "_d" in task else task


def bundled_program_text(family: str) -> str:
    """The bundled program source for ``family`` (or a task name like 'square_d0')."""
    fam = family if family in available_families() else family_of(family)
    path = _files().joinpath(f"{fam}.py.txt")
    if not path.is_file():
        raise ConstraintError(f"no bundled constraint program for task family {family!r}; "
                              f"bundled: {', '.join(available_families()) or 'none'}")
    return path.read_text()
