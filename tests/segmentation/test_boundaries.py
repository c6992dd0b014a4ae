"""Subtask boundaries: term-signal changes, debouncing, the closing mask and the random offsets."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.dataset.hdf5 import SourceDemo
from hybridgen.errors import SegmentationError
from hybridgen.segmentation.boundaries import debounce, signal_boundaries, subtask_segments
from hybridgen.tasks import get_task


def demo_with_grasp_at(on: int, n: int = 100) -> SourceDemo:
    sig = np.zeros(n, dtype=int)
    sig[on:] = 1
    eye = np.repeat(np.eye(4)[None], n, axis=0)
    return SourceDemo("demo_0", np.zeros((n, 7)), np.zeros((n, 45)), "", eye, eye, np.zeros((n, 1)), {}, {"grasp": sig})


def test_boundary_is_first_signal_change():
    task = get_task("square_d0")
    assert signal_boundaries(demo_with_grasp_at(37), task) == [37, 100]


def test_offsets_are_drawn_in_range_and_cover_demo():
    task = get_task("square_d0")
    lo, hi = task.subtasks[0].term_offset_range
    rng = np.random.default_rng(0)
    ends = set()
    for _ in range(200):
        segs = subtask_segments(demo_with_grasp_at(40), task, rng)
        assert segs[0][0] == 0 and segs[-1][1] == 100 and segs[0][1] == segs[1][0]
        ends.add(segs[0][1] - 40)
    assert ends == set(range(lo, hi + 1))


def test_missing_signal_is_a_clear_error():
    d = demo_with_grasp_at(40)
    d.signals["grasp"][:] = 0
    with pytest.raises(SegmentationError, match="never turns on"):
        signal_boundaries(d, get_task("square_d0"))


def test_one_step_signal_blip_does_not_end_the_subtask():
    d = demo_with_grasp_at(60)
    d.signals["grasp"][30] = 1  # a single-step false contact
    assert signal_boundaries(d, get_task("square_d0")) == [60, 100]


def test_grasp_signal_while_the_gripper_is_open_does_not_end_the_grasp_subtask():
    d = demo_with_grasp_at(60)
    d.signals["grasp"][20:30] = 1  # open fingers straddling the handle touch it with both pads
    d.gripper_action[55:] = 1.0  # the real grasp: commanded closed from step 55
    assert signal_boundaries(d, get_task("square_d0"))[0] == 60
    d.gripper_action[:] = 0.0  # no gripper record (e.g. a file without commands): signals as they are
    assert signal_boundaries(d, get_task("square_d0"))[0] == 20

def test_debounce_drops_short_runs_only_and_returns_booleans():
    sig = np.array([0, 1, 1, 0, 1, 1, 1, 1, 1, 0, 1])
    assert debounce(sig, 3).tolist() == [False, False, False, False, True, True, True, True, True, False, False]
    assert debounce(sig, 6).tolist() == [False] * len(sig)
    assert debounce(sig, 1).tolist() == sig.astype(bool).tolist()
    assert sig.tolist() == [0, 1, 1, 0, 1, 1, 1, 1, 1, 0, 1]  # the input is left alone
