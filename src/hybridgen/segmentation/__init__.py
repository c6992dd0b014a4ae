"""D/R pose labels of source demos: offline from physics, or from a VLM watching the video."""

from .labels import D, R, as_labels, d_spans, label_summary, labels_from_spans, read_pose_labels, spans, write_pose_labels
from .physics import DemoRecord, PhysicsLabelConfig, SubtaskProbe, label_from_physics, label_subtasks
from .shapes import Box, FAMILY_EXTENTS, box_box_distance, family_extents

__all__ = [
    "Box", "D", "DemoRecord", "FAMILY_EXTENTS", "PhysicsLabelConfig", "R", "as_labels", "box_box_distance",
    "d_spans", "family_extents", "label_from_physics", "label_summary", "labels_from_spans", "read_pose_labels",
    "spans", "write_pose_labels", "SubtaskProbe", "label_subtasks",
]
