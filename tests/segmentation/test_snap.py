"""``--snap-boundaries``: a boundary inside an expert (D) run moves to the run's end, nowhere else."""

from __future__ import annotations

import numpy as np

from hybridgen.dataset.hdf5 import SourceDemo
from hybridgen.segmentation.boundaries import SNAP_MAX_STEPS, snap_to_runs, subtask_segments
from hybridgen.tasks import get_task

from .test_boundaries import demo_with_grasp_at


def labels(*runs: tuple[str, int]) -> np.ndarray:
    return np.array([c.encode() for c, n in runs for _ in range(n)], dtype="S1")


def test_boundary_inside_a_d_run_moves_to_its_end():
    lab = labels(("R", 5), ("D", 10), ("R", 6), ("D", 9))  # boundary at 12 is 3 steps into a 10-step D run
    assert snap_to_runs([(0, 12), (12, 30)], lab) == [(0, 15), (15, 30)]


def test_boundaries_at_run_edges_or_in_r_runs_stay():
    lab = labels(("R", 5), ("D", 10), ("R", 6), ("D", 9))
    for b in (5, 15, 18, 21):  # R->D edge, D->R edge, inside R, R->D edge
        assert snap_to_runs([(0, b), (b, 30)], lab) == [(0, b), (b, 30)]


def test_a_run_longer_than_the_cap_or_reaching_the_next_boundary_stays():
    long_run = labels(("R", 2), ("D", SNAP_MAX_STEPS + 10), ("R", 5))
    n = len(long_run)
    assert snap_to_runs([(0, 4), (4, n)], long_run) == [(0, 4), (4, n)]
    assert snap_to_runs([(0, 4), (4, n)], long_run, max_steps=SNAP_MAX_STEPS + 10) == [(0, SNAP_MAX_STEPS + 12), (SNAP_MAX_STEPS + 12, n)]
    whole = labels(("R", 3), ("D", 20))  # the D run never ends before the demo does: the next subtask keeps it
    assert snap_to_runs([(0, 8), (8, 23)], whole) == [(0, 8), (8, 23)]


def test_every_inner_boundary_snaps_and_spans_still_tile_the_demo():
    lab = labels(("R", 4), ("D", 6), ("R", 4), ("D", 8), ("R", 3), ("D", 5))  # 30 steps
    out = snap_to_runs([(0, 7), (7, 20), (20, 30)], lab)
    assert out == [(0, 10), (10, 22), (22, 30)]
    assert out[0][0] == 0 and out[-1][1] == 30 and all(a[1] == b[0] for a, b in zip(out, out[1:]))
    for a, _ in out[1:]:
        assert not (lab[a - 1] == b"D" and lab[a] == b"D")  # no subtask starts inside a D run


def demo(sig_on: int, lab: np.ndarray) -> SourceDemo:
    d = demo_with_grasp_at(sig_on, len(lab))
    d.extra["pose_labels"] = lab
    return d


def test_subtask_segments_draw_the_same_offsets_with_or_without_snapping():
    task = get_task("square_d0")
    lab = labels(("R", 30), ("D", 40), ("R", 20), ("D", 30))  # grasp fires at 40, offsets land inside the D run
    d = demo(40, lab)
    for seed in range(20):
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        plain, snapped = subtask_segments(d, task, r1), subtask_segments(d, task, r2, snap=True)
        assert r1.integers(1 << 30) == r2.integers(1 << 30)  # snapping draws nothing: attempts stay reproducible
        assert plain[0][1] < 70 and snapped == [(0, 70), (70, 120)]
    nolab = SourceDemo(**{**d.__dict__, "extra": {}})  # an unanalysed source has no labels: nothing moves
    assert subtask_segments(nolab, task, np.random.default_rng(0), snap=True) == subtask_segments(nolab, task, np.random.default_rng(0))
