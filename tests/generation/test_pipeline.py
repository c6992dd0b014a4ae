"""`hybridgen run` end to end on a tiny budget: every stage's file, labels, resume."""

import json

import h5py
import pytest

from hybridgen.cli import main
from hybridgen.dataset.validate import validate

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_run_writes_each_stage_and_resumes(tmp_path):
    src = tmp_path / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "3", "--out", str(src), "--seed", "1"]) == 0
    out = tmp_path / "run"
    args = ["run", "--task", "square_d0", "--out", str(out), "--source", str(src), "--stage1", "2", "--num", "2"]
    assert main(args) == 0
    for name in ("source.hdf5", "stage1.hdf5", "stage2.hdf5", "keypoints.json", "keypoints.png", "run.json"):
        assert (out / name).exists(), name
    s1 = validate(out / "stage1.hdf5")
    assert s1.num_demos == 2 and set(s1.labels) == {"D", "R"}
    assert validate(out / "stage2.hdf5").num_demos == 2
    summary = json.loads((out / "run.json").read_text())
    assert summary["stage1"]["planner_calls"] > 0
    with h5py.File(src) as f:
        assert "pose_labels" not in f["data/demo_0/datagen_info"]  # the user's file is untouched
    attempts = summary["stage2"]["attempts"]
    assert main(args) == 0  # rerun: everything is complete, nothing more is attempted
    assert json.loads((out / "run.json").read_text())["stage2"]["attempts"] == attempts
