"""The offline physics labeller on a kinematic Square demo with known phases."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import SegmentationError
from hybridgen.segmentation import Box, DemoRecord, PhysicsLabelConfig, box_box_distance, d_spans, family_extents
from hybridgen.segmentation import label_from_physics
from hybridgen.segmentation.shapes import point_box_distance

from .synth import CLOSE, DESCEND, OPEN, square_demo

PAIRS = [("square_nut", "square_peg")]


def label(rec: DemoRecord, **cfg) -> list[tuple[int, int]]:
    labels = label_from_physics(rec, PAIRS, family_extents("square"), PhysicsLabelConfig(**cfg), ["square_nut"])
    return d_spans(labels)


def test_square_phases_transport_R_grasp_and_insertion_D() -> None:
    spans = label(square_demo())
    # grasp closure: 2 steps before the close command to 12 after
    assert spans[0] == (CLOSE - 2, CLOSE + 13)
    # insertion: the nut is lowered from 15.5 cm over the peg origin (peg top at +10 cm, nut
    # half-thickness 1 cm) over 40 steps; it comes within 3 cm of the peg at z <= 0.14, i.e.
    # from step DESCEND + ceil(39 * (1 - 0.14 / 0.155)) = DESCEND + 4; D lasts through the release window
    assert spans[1] == (DESCEND + 4, OPEN + 13)
    assert len(spans) == 2  # approach, lift and transport are R


def test_margin_is_configurable() -> None:
    touch = label(square_demo(), contact_margin=0.0)
    assert touch[1][0] == DESCEND + 12  # z <= 0.11: 39 * (1 - 0.11 / 0.155) = 11.3
    wide = label(square_demo(), contact_margin=0.05)
    assert wide[1][0] < DESCEND + 4
    assert label(square_demo(), event_before=0, event_after=5)[0] == (CLOSE, CLOSE + 6)


def test_no_holding_no_contact_D_and_events_far_from_objects_ignored() -> None:
    rec = square_demo()
    rec.gripper_action = -np.ones(len(rec))
    assert label(rec) == []
    rec = square_demo()
    rec.eef_pose[:, 2, 3] += 0.5  # gripper flips half a metre above everything, holds nothing
    assert label(rec) == []


def test_contacts_are_ored_in_while_holding() -> None:
    rec = square_demo()
    contact = np.zeros(len(rec), bool)
    contact[60:63] = True  # e.g. a MuJoCo contact during transport
    contact[5:8] = True  # before the grasp: not held, ignored
    labels = label_from_physics(rec, PAIRS, family_extents("square"), None, ["square_nut"], {PAIRS[0]: contact})
    assert (60, 63) in d_spans(labels) and all(not (a <= 5 < b) for a, b in d_spans(labels))


def test_gap_fill_joins_close_spans() -> None:
    rec = square_demo()
    contact = np.zeros(len(rec), bool)
    contact[60:63] = contact[65:68] = True
    labels = label_from_physics(rec, PAIRS, family_extents("square"), PhysicsLabelConfig(gap_fill=2), ["square_nut"],
                                {PAIRS[0]: contact})
    assert (60, 68) in d_spans(labels)
    labels = label_from_physics(rec, PAIRS, family_extents("square"), PhysicsLabelConfig(gap_fill=1), ["square_nut"],
                                {PAIRS[0]: contact})
    assert (60, 63) in d_spans(labels) and (65, 68) in d_spans(labels)


def test_box_distances() -> None:
    unit = Box((0.0, 0.0, 0.0), (0.5, 0.5, 0.5))
    a = np.eye(4)[None].repeat(3, 0)
    b = a.copy()
    b[0, 0, 3] = 1.5  # 0.5 gap along x
    b[1, 0, 3] = 0.9  # overlapping
    rz = np.array([[np.cos(np.pi / 4), -np.sin(np.pi / 4), 0], [np.sin(np.pi / 4), np.cos(np.pi / 4), 0], [0, 0, 1]])
    b[2, :3, :3] = rz
    b[2, 0, 3] = 0.5 + np.sqrt(0.5) + 0.2  # 45 deg: corner 0.2 from a's face
    d = box_box_distance(a, unit, b, unit, spacing=0.05)
    assert d[0] == pytest.approx(0.5, abs=1e-9) and d[1] == 0.0 and d[2] == pytest.approx(0.2, abs=1e-9)
    pts = np.array([[[0.0, 0.0, 2.0], [0.1, 0.2, 0.3]]])
    assert point_box_distance(pts, a[:1], unit)[0].tolist() == pytest.approx([1.5, 0.0])


def test_errors() -> None:
    with pytest.raises(SegmentationError, match="no object extents"):
        family_extents("no_such_family")
    rec = square_demo()
    with pytest.raises(SegmentationError, match="no object_poses/coffee_pod"):
        label_from_physics(rec, [("coffee_pod", "square_peg")], family_extents("square"))
    with pytest.raises(SegmentationError, match="eef_pose has shape"):
        DemoRecord(np.zeros((3, 4, 4)), {}, np.zeros(4))
    with pytest.raises(SegmentationError, match="contact_margin"):
        PhysicsLabelConfig(contact_margin=-1)
