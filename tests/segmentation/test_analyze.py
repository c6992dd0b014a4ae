"""`hybridgen analyze` offline: labels and constraint program land in the source file."""

from __future__ import annotations

import pytest

import h5py

from hybridgen.constraints.store import load_stored_program
from hybridgen.segmentation import read_pose_labels
from hybridgen.errors import ConfigError, TaskError
from hybridgen.segmentation.analyze import analyze_file, analyze_sources, format_table, task_objects
from hybridgen.tasks import get_task

from .synth import CLOSE, DESCEND, GRASP_LAG, square_demo, write_source


def test_task_objects_from_spec() -> None:
    objs = task_objects(get_task("square_d1"))
    assert objs.family == "square" and objs.pairs == [("square_nut", "square_peg")]
    assert objs.graspable == ["square_nut"]


def test_analyze_file_offline_writes_labels(tmp_path) -> None:
    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo(), "demo_1": square_demo()})
    res = analyze_file(path, get_task("square_d0"))
    assert [a.name for a in res] == ["demo_0", "demo_1"] and res[0].method == "physics"
    stored = read_pose_labels(path)
    assert stored["demo_0"].tobytes() == res[0].labels.tobytes()
    table = format_table(res)
    assert table.splitlines()[1].split()[:4] == ["demo_0", "190", "42", "physics"]
    # subtask 0 [0, CLOSE + GRASP_LAG): the grip site, lowered 25 cm onto the handle over 30 steps,
    # comes within 3 cm of the nut's box (1 cm above the handle) at 0.25 * (1 - t / 29) <= 0.04: t = 25.
    # subtask 1: R from the close command's settle window (CLOSE + 12 + 1) to the nut within 3 cm
    # of the peg (DESCEND + 4, see test_physics), D through the release to the end
    assert f"R[0:25) D[25:{CLOSE + 13}) R[{CLOSE + 13}:{DESCEND + 4}) D[{DESCEND + 4}:190)" in table
    assert res[0].detail["subtasks"] == [(0, CLOSE + GRASP_LAG), (CLOSE + GRASP_LAG, 190)]


def test_analyze_sources_offline(tmp_path) -> None:
    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo()})
    prog_file = tmp_path / "square_constraints.py"
    text = analyze_sources(path, "square_d2", program_out=prog_file).report()
    assert "demo_0" in text and "offline:bundled with 3 stages" in text
    prog = load_stored_program(path)
    assert prog.num_stages == 3 and prog.origin == "offline:bundled"
    assert prog_file.read_text().startswith("# BUNDLED ANSWER")
    with h5py.File(path, "r") as f:
        assert f["data/demo_0/datagen_info/pose_labels"].shape == (190,)


def test_analyze_sources_raises_the_typed_error_that_names_the_value(tmp_path) -> None:
    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo()})
    with pytest.raises(ConfigError, match="--vlm 'nonsense'"):
        analyze_sources(path, "square_d0", vlm="nonsense")
    with pytest.raises(TaskError, match="no_such_task"):
        analyze_sources(path, "no_such_task")
    assert load_stored_program(path) is None
