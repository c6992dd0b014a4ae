"""`hybridgen run` end to end on a family other than Square, offline, on a tiny budget."""

import json

import h5py
import pytest

from hybridgen.cli import main
from hybridgen.constraints.store import load_stored_program
from hybridgen.dataset.validate import validate

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_run_threading_picks_the_family_program_and_keypoints(tmp_path):
    out = tmp_path / "run"
    args = ["run", "--task", "threading_d0", "--out", str(out), "--sources", "3", "--stage1", "2", "--num", "2"]
    assert main(args) == 0
    program = load_stored_program(out / "source.hdf5")
    assert program.origin == "offline:bundled" and program.num_stages == 3
    assert "threading" in program.source_text.splitlines()[0]
    with h5py.File(out / "source.hdf5") as f:
        labels = [f[f"data/{d}/datagen_info/pose_labels"][()] for d in f["data"]]
    assert all(set(lab) == {b"D", b"R"} for lab in labels)
    s1 = validate(out / "stage1.hdf5")
    assert s1.num_demos == 2 and set(s1.labels) == {"D", "R"}
    assert validate(out / "stage2.hdf5").num_demos == 2
    summary = json.loads((out / "run.json").read_text())
    assert summary["stage1"]["planner_calls"] > 0 and summary["stage2"]["successes"] == 2
    named = json.loads((out / "keypoints.json").read_text())["bundled"]
    assert [k["object"] for k in named] == ["end_effector", "needle", "needle", "needle", "tripod", "tripod"]
