"""The registry of task variants: one place that knows every name."""

from __future__ import annotations

from ..errors import TaskError
from .spec import TaskSpec
from .assembly import THREE_PIECE_TASKS
from .cleanup import HAMMER_CLEANUP_TASKS, MUG_CLEANUP_TASKS
from .coffee_prep import COFFEE_PREP_TASKS
from .fine import COFFEE_TASKS, THREADING_TASKS
from .nut_assembly import NUT_ASSEMBLY_TASKS
from .square import SQUARE_TASKS

_TASKS: dict[str, TaskSpec] = {}


def register(spec: TaskSpec) -> TaskSpec:
    """Add a variant; names are unique."""
    if spec.name in _TASKS and _TASKS[spec.name] is not spec:
        raise TaskError(f"task {spec.name!r} is registered twice")
    _TASKS[spec.name] = spec
    return spec


def get_task(name: str) -> TaskSpec:
    try:
        return _TASKS[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; known tasks: {', '.join(sorted(_TASKS))}") from None


def all_tasks() -> list[TaskSpec]:
    return [_TASKS[k] for k in sorted(_TASKS)]


for _spec in (*SQUARE_TASKS, *THREADING_TASKS, *COFFEE_TASKS, *THREE_PIECE_TASKS, *NUT_ASSEMBLY_TASKS, *HAMMER_CLEANUP_TASKS, *MUG_CLEANUP_TASKS,
              *COFFEE_PREP_TASKS):
    register(_spec)
