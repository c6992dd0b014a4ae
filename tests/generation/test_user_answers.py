"""`hybridgen run --constraints FILE --labels FILE`: a program and labels pasted from a chat model drive stage 1."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.dataset.validate import validate
from hybridgen.keypoints.command import source_scene
from hybridgen.segmentation.analyze import analyze_sources
from hybridgen.segmentation.boundaries import subtask_segments
from hybridgen.sim import make_env
from hybridgen.tasks import get_task

SQUARE_PROGRAM = (Path(__file__).parents[1] / "data" / "square_three_stage_program.py.txt").read_text()

# Written against the numbered keypoint image of square_d0 (0 hand, 1 nut, 2 peg), as a chat model answers.
ANSWER = ("Sure! Here are the stages for \"pick up the square nut and place it onto the square peg\".\n\n"
          f"```python\n{SQUARE_PROGRAM}```\n\nLet me know if you want tighter tolerances.")


def test_a_bad_program_file_fails_before_anything_is_collected(tmp_path, capsys):
    bad = tmp_path / "answer.py"
    bad.write_text("```python\nimport os\nnum_stages = 1\n```")
    assert main(["run", "--out", str(tmp_path / "run"), "--constraints", str(bad), "--stage1", "1", "--num", "1"]) == 2
    err = capsys.readouterr().err
    assert "answer.py:1" in err and "Import is not allowed" in err
    assert not (tmp_path / "run" / "source.hdf5").exists()
    assert "error" in json.loads((tmp_path / "run" / "run.json").read_text())


@pytest.mark.sim
@pytest.mark.slow
def test_run_with_a_pasted_program_and_labels_makes_demos(tmp_path):
    src = tmp_path / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "2", "--out", str(src), "--seed", "1"]) == 0
    scratch = tmp_path / "scratch.hdf5"
    scratch.write_bytes(src.read_bytes())
    analyze_sources(scratch, "square_d0")
    task, demos = get_task("square_d0"), {}
    for s in load_sources(scratch):  # the physics D spans, less the grasp: a model calls grasping a skill
        lab = np.asarray(s.extra["pose_labels"], dtype="S1").copy()
        lab[: subtask_segments(s, task)[0][1]] = b"R"
        d = np.flatnonzero(np.diff(np.concatenate([[0], (lab == b"D").astype(int), [0]])))
        demos[s.name] = [[int(a), int(b)] for a, b in zip(d[::2], d[1::2])]
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"units": "steps", "demos": demos}))
    answer = tmp_path / "answer.md"
    answer.write_text(ANSWER)
    env = make_env("square_d0")  # the numbered list the user's image showed (`analyze --print-prompt` writes it)
    first = load_sources(src)[0]
    source_scene(first.states[0], first.model_xml, env).write(tmp_path / "kp.png", tmp_path / "kp.json")
    env.close()
    out = tmp_path / "run"
    args = ["run", "--task", "square_d0", "--out", str(out), "--source", str(src), "--stage1", "1", "--num", "1",
            "--constraints", str(answer), "--labels", str(labels), "--keypoints", str(tmp_path / "kp.json"),
            "--max-attempts-factor", "4"]
    assert main(args) == 0
    summary = json.loads((out / "run.json").read_text())
    assert summary["analysis"]["program"] == str(answer) and summary["analysis"]["labels"] == f"file {labels}"
    assert summary["stage1"]["planner_calls"] > 0 and summary["analysis"]["keypoints"] == str(tmp_path / "kp.json")
    assert validate(out / "stage1.hdf5").num_demos == 1 and validate(out / "stage2.hdf5").num_demos == 1
