"""Subtask boundaries with offsets, and the selection strategies."""

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.dataset.hdf5 import SourceDemo
from hybridgen.errors import SegmentationError
from hybridgen.generation.attempt import attempt_seed
from hybridgen.generation.segments import signal_boundaries, subtask_segments
from hybridgen.generation.selection import select_source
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


def test_nearest_picks_among_top_k_only():
    cands = [G.make_pose([x, 0, 0], np.eye(3)) for x in (0.0, 0.1, 0.2, 0.3, 0.4)]
    rng = np.random.default_rng(0)
    picks = {select_source("nearest_object", rng, cands, cands[0], top_k=3) for _ in range(300)}
    assert picks == {0, 1, 2}
    picks = {select_source("random", rng, cands, cands[0]) for _ in range(300)}
    assert picks == {0, 1, 2, 3, 4}


def test_nearest_counts_rotation():
    cands = [G.make_pose([0.0, 0, 0], G.rot_z(1.0)), G.make_pose([0.05, 0, 0], np.eye(3))]
    assert select_source("nearest_object", np.random.default_rng(0), cands, np.eye(4), top_k=1) == 1


def test_attempt_seeds_are_distinct_and_stable():
    seeds = [attempt_seed(0, i) for i in range(1000)]
    assert len(set(seeds)) == 1000
    assert attempt_seed(0, 5) == attempt_seed(0, 5) != attempt_seed(1, 5)


def test_one_step_signal_blip_does_not_end_the_subtask():
    d = demo_with_grasp_at(60)
    d.signals["grasp"][30] = 1  # a single-step false contact
    assert signal_boundaries(d, get_task("square_d0")) == [60, 100]
