"""What the offline labeller measures in each subtask, derived from the task spec.

Every subtask names its reference object; ``TaskSpec.held_in(k)`` says what is carried.
With nothing carried the end-effector approaches the reference (a grasp, a handle); with
an object carried that object approaches it (an insertion, a placement). Boundaries are
the term-signal changes generation uses. Margins default to the labeller config; the
per-family table overrides one subtask where a default does not fit the geometry.
"""

from __future__ import annotations

from ..errors import SegmentationError
from .boundaries import signal_boundaries
from .physics import DemoRecord, PhysicsLabelConfig, SubtaskProbe

# family -> {subtask index: contact margin (m)}; empty while every default fits
FAMILY_MARGINS: dict[str, dict[int, float]] = {}


def subtask_ends(record: DemoRecord, task) -> list[int]:  # noqa: ANN001 - hybridgen.tasks.TaskSpec
    """End step (exclusive) of each subtask from the record's term signals (MimicGen's boundaries)."""
    return signal_boundaries(record, task)


def subtask_probes(record: DemoRecord, task, cfg: PhysicsLabelConfig | None = None) -> list[SubtaskProbe]:  # noqa: ANN001
    """One probe per subtask of ``task`` over the record's subtask boundaries."""
    cfg = cfg or PhysicsLabelConfig()
    if not record.signals:
        raise SegmentationError(f"{record.name}: no subtask term signals to find the subtask boundaries")
    overrides = FAMILY_MARGINS.get(task.family, {})
    probes, start = [], 0
    for k, (sub, end) in enumerate(zip(task.subtasks, subtask_ends(record, task))):
        held = task.held_in(k)
        margin = overrides.get(k, cfg.contact_margin if held else cfg.approach_margin)
        probes.append(SubtaskProbe(start, max(end, start), sub.object_ref, held, margin))
        start = max(end, start)
    return probes


def probe_objects(task) -> list[str]:  # noqa: ANN001
    """Objects whose extents the probes of ``task`` need."""
    names = {s.object_ref for s in task.subtasks} | {task.held_in(k) for k in range(len(task.subtasks))}
    return sorted(n for n in names if n)


__all__ = ["FAMILY_MARGINS", "probe_objects", "subtask_ends", "subtask_probes"]
