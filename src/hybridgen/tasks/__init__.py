"""Task variants as data (no simulator import)."""

from .registry import all_tasks, get_task, register
from .spec import Placement, Subtask, TaskSpec

__all__ = ["Placement", "Subtask", "TaskSpec", "all_tasks", "get_task", "register"]
