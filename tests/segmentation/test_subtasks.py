"""The per-subtask labeller on kinematic records: R = free-space motion before each contact part."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import SegmentationError
from hybridgen.segmentation import Box, DemoRecord, PhysicsLabelConfig, SubtaskProbe, label_subtasks, spans
from hybridgen.segmentation.subtasks import probe_objects, subtask_probes
from hybridgen.tasks import get_task

CUBE = Box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))
BOXES = {"a": CUBE, "b": CUBE}


def pose(p) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = p
    return out


def pick_place(n: int = 100, close: int = 40, release: int = 90) -> DemoRecord:
    """The hand moves 30 cm down onto cube a (steps 0-30), closes at ``close``, carries a 50 cm
    along +x to cube b (steps 50-80, a stops 2 cm above b) and lets go at ``release``."""
    t = np.arange(n)
    a0, b = np.array([0.0, 0.0, 0.82]), np.array([0.5, 0.0, 0.82])
    eef = np.repeat(a0[None], n, 0)
    eef[:31, 2] += 0.3 * (1 - t[:31] / 30)
    carry = np.clip((t - 50) / 30, 0, 1)[:, None]
    a = a0 + carry * (b + [0, 0, 0.06] - a0)
    a[:50] = a0
    eef[50:] = a[50:]
    grip = np.where((t >= close) & (t < release), 1.0, -1.0)
    return DemoRecord(np.stack([pose(p) for p in eef]), {"a": np.stack([pose(p) for p in a]),
                      "b": np.repeat(pose(b)[None], n, 0)}, grip)


PROBES = [SubtaskProbe(0, 45, "a"), SubtaskProbe(45, 100, "b", mover="a")]


def test_each_subtask_has_its_r_run_before_its_contact_part() -> None:
    lab = label_subtasks(pick_place(), PROBES, BOXES)
    # grip site 0.3 * (1 - t / 30) above a's centre, within 3 cm of its 2 cm half box from t = 25;
    # the transport starts after the close settles (40 + 12 + 1); at carry fraction f the boxes are
    # 0.5 (1 - f) - 0.04 apart in x and 0.06 f - 0.04 in z: within 3 cm from f = 26 / 30, step 76
    assert spans(lab) == [("R", 0, 25), ("D", 25, 53), ("R", 53, 76), ("D", 76, 100)]


def test_r_runs_hold_no_gripper_flip_and_short_ones_stay_d() -> None:
    rec = pick_place(close=70)  # closes late, during the carry: the R run starts after it settles
    lab = label_subtasks(rec, PROBES, BOXES)
    assert spans(lab) == [("R", 0, 25), ("D", 25, 100)]  # 70 + 13 = 83 > 76: no transport left to replan
    for kind, a, b in spans(lab):
        if kind == "R":
            assert len(set(rec.gripper_action[a:b])) == 1
    long_min = label_subtasks(pick_place(), PROBES, BOXES, PhysicsLabelConfig(min_r_span=25))
    assert spans(long_min) == [("R", 0, 25), ("D", 25, 100)]  # the 23-step transport is kept D


def test_a_mover_that_never_arrives_or_starts_inside_leaves_d() -> None:
    rec = pick_place()
    far = [SubtaskProbe(0, 45, "b")]  # the hand never comes near b in subtask 0
    assert spans(label_subtasks(rec, far, BOXES)) == [("D", 0, 100)]
    inside = [SubtaskProbe(31, 45, "a")]  # already on the cube for the whole subtask
    assert spans(label_subtasks(rec, inside, BOXES)) == [("D", 0, 100)]


def test_contacts_count_as_zero_gap() -> None:
    contact = np.zeros(100, bool)
    contact[60:] = True
    lab = label_subtasks(pick_place(), PROBES, BOXES, contacts={("a", "b"): contact})
    assert spans(lab)[2] == ("R", 53, 60)


def test_probes_from_the_task_spec() -> None:
    task = get_task("three_piece_assembly_d0")
    n = 40
    sig = {"grasp_1": np.r_[np.zeros(10), np.ones(30)], "insert_1": np.r_[np.zeros(20), np.ones(20)],
           "grasp_2": np.r_[np.zeros(30), np.ones(10)]}
    rec = DemoRecord(np.repeat(np.eye(4)[None], n, 0), {}, -np.ones(n), signals=sig)
    probes = subtask_probes(rec, task, PhysicsLabelConfig(approach_margin=0.05))
    assert [(p.start, p.end, p.mover, p.target) for p in probes] == [
        (0, 10, None, "piece_1"), (10, 20, "piece_1", "base"), (20, 30, None, "piece_2"), (30, 40, "piece_2", "piece_1")]
    assert [p.margin for p in probes] == [0.05, 0.03, 0.05, 0.03]
    assert probe_objects(task) == ["base", "piece_1", "piece_2"]
    with pytest.raises(SegmentationError, match="no subtask term signals"):
        subtask_probes(DemoRecord(rec.eef_pose, {}, rec.gripper_action), task)
