"""The report's pieces on made-up data: no simulator, no browser (fast)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from hybridgen.errors import ConfigError
from hybridgen.report import load_run, write_report
from hybridgen.report.figures import failures, runs, success_curve, timeline, TimelineRow
from hybridgen.report.page import function_lines
from hybridgen.report.program import active_stages
from hybridgen.report.rundata import DemoTrace, StageFile
from hybridgen.report.svg import esc, nice_ticks


def _file(attempts: list[int], next_attempt: int, reasons: dict | None = None, sim_errors: int = 0) -> StageFile:
    stats = {"next_attempt": next_attempt, "attempts": next_attempt, "failure_reasons": reasons or {},
             "sim_errors": sim_errors}
    return StageFile("stage2", Path("stage2.hdf5"), "square_d0", len(attempts), stats, attempts, [])


def _trace(labels: str, closed: str) -> DemoTrace:
    n = len(labels)
    return DemoTrace("demo_0", np.zeros((n, 3)), labels, np.array([c == "1" for c in closed]), {}, {}, 0)


def test_success_curve_is_flat_over_failures_and_rises_per_success():
    s = success_curve(_file([1, 2, 5], 7))  # attempts 0, 3, 4 and 6 failed
    points = list(zip(s.x.tolist(), s.y.tolist()))
    assert points == [(0, 0), (1, 0), (2, 1), (3, 2), (5, 2), (6, 3), (7, 3)]


def test_failures_split_subtask_and_cause_and_count_sim_errors():
    rows = failures([_file([], 5, {"subtask 0 (square_nut:grasp) signal never fired": 3,
                                   "subtask 1 (square_peg) ended without task success": 1}, sim_errors=2)])
    assert [(r.subtask, r.what, r.cause, r.count) for r in rows] == [
        (0, "square_nut:grasp", "signal never fired", 3), (1, "square_peg", "ended without task success", 1),
        (None, "", "simulator error (attempt retried)", 2)]


@dataclass(frozen=True)
class _Stage:
    index: int
    grasp_keypoint: int
    paths: tuple = ()

    @property
    def is_grasp(self) -> bool:
        return self.grasp_keypoint >= 0


@dataclass(frozen=True)
class _Program:
    stages: tuple

    @property
    def num_stages(self) -> int:
        return len(self.stages)


def test_active_stage_follows_the_gripper_like_the_replanner():
    """Free-handed R runs: the grasp stage ahead; carrying: the stage after the grasp; D steps: none."""
    prog = _Program((_Stage(1, 1), _Stage(2, -1), _Stage(3, -1)))
    t = _trace("RRDDRRDD", "00011111")
    assert active_stages(t, prog) == [1, 1, None, None, 2, 2, None, None]
    two = _Program((_Stage(1, 1), _Stage(2, -1), _Stage(3, 4), _Stage(4, -1)))
    assert active_stages(_trace("RDRDRDR", "0011001"), two) == [1, None, 2, None, 3, None, 4]


def test_small_helpers():
    assert runs("RRDR") == [(0, 2, "R"), (2, 3, "D"), (3, 4, "R")]
    assert nice_ticks(0, 3, integer=True) == [0, 1, 2, 3]
    assert nice_ticks(0, 1) == [0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert esc('<a href="x">') == "&lt;a href=&quot;x&quot;&gt;"
    text = "x = 1\n\ndef f(a):\n    b = a\n\n    return b\n\ndef g():\n    pass\n"
    assert function_lines(text, 3) == {3, 4, 5, 6}


def test_timeline_draws_one_row_per_demo_with_its_labels():
    svg = timeline([TimelineRow("stage1 demo_0", _trace("RRDD", "0011"), [1, 1, None, None])], {1: "stage 1"})
    assert svg.startswith("<svg") and svg.count("<rect") >= 5 and "stage1 demo_0" in svg


def test_not_a_run_directory_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not a `hybridgen run` directory"):
        load_run(tmp_path)
    with pytest.raises(ConfigError, match="videos=-1"):
        write_report(tmp_path, videos=-1)
