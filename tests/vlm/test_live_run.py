"""The whole live path: `hybridgen run --vlm openai` against a local OpenAI-compatible server started here.

The server (loopback, this process) answers as chat models do: prose around fenced JSON
intervals in seconds of the 10x video, and a fenced program with an explanation. The
model leaves the grasp inside a plannable run (the prompt calls grasping a skill).
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import h5py
import imageio.v3 as iio
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.dataset.validate import validate
from hybridgen.generation import replan
from hybridgen.segmentation.analyze import analyze_sources
from hybridgen.segmentation.boundaries import subtask_segments
from hybridgen.tasks import get_task

from .conftest import Reply

pytest.importorskip("openai")
pytestmark = [pytest.mark.sim, pytest.mark.slow]

SQUARE_PROGRAM = (Path(__file__).parents[1] / "data" / "square_three_stage_program.py.txt").read_text()

# the program a model writes against the numbered image of square_d0 (0 hand, 1 nut, 2 peg)
PROGRAM = ("I split the task into three stages; grasping is its own stage.\n\n"
           f"```python\n{SQUARE_PROGRAM}```\n\n"
           "Stage 2 keeps the grasp while moving; the release happens at the end of stage 3.")


def _chat(text: str) -> Reply:
    return Reply(200, {"id": "chatcmpl-1", "object": "chat.completion", "created": 1, "model": "test-vlm",
                       "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
                       "usage": {"prompt_tokens": 10, "completion_tokens": 10, "total_tokens": 20}})


def _intervals_answer(d_steps: list[tuple[int, int]]) -> str:
    """A chatty answer in whole seconds of the 10x video at 20 fps (one step = 0.5 s)."""
    items = ",\n".join(f'  {{"start": {a // 2}, "end": {math.ceil(b / 2)}}}' for a, b in d_steps)
    return ("The robot approaches, grasps the nut and carries it (basic skills). Inserting the nut onto the "
            f"peg needs expert data:\n\n```json\n[\n{items}\n]\n```\nThese are the only such segments.")


def _model_d_spans(src, tmp_path) -> dict[str, list[tuple[int, int]]]:
    """What the test's model answers: the physics D spans after the grasp subtask (the grasp left in R)."""
    scratch = tmp_path / "scratch.hdf5"
    scratch.write_bytes(src.read_bytes())
    analyze_sources(scratch, "square_d0")
    task, out = get_task("square_d0"), {}
    for s in load_sources(scratch):
        lab = np.asarray(s.extra["pose_labels"], dtype="S1").copy()
        lab[: subtask_segments(s, task)[0][1]] = b"R"
        d = np.flatnonzero(np.diff(np.concatenate([[0], (lab == b"D").astype(int), [0]])))
        out[s.name] = [(int(a), int(b)) for a, b in zip(d[::2], d[1::2])]
    return out


def test_live_openai_run_labels_plans_and_generates(server, no_keys, tmp_path, monkeypatch):
    src = tmp_path / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(src), "--seed", "1"]) == 0
    spans = _model_d_spans(src, tmp_path)
    server.queue(*[_chat(_intervals_answer(spans[n])) for n in sorted(spans)], _chat(PROGRAM))
    seen_paths: list[tuple[str, ...]] = []
    real = replan.plan_replannable

    def spy(env, start, goal, paths, *a, **k):  # noqa: ANN001 - records which program functions the planner got
        seen_paths.append(tuple(c.name for c in paths))
        return real(env, start, goal, paths, *a, **k)

    monkeypatch.setattr(replan, "plan_replannable", spy)
    out = tmp_path / "run"
    args = ["run", "--task", "square_d0", "--out", str(out), "--source", str(src), "--stage1", "1", "--num", "1",
            "--vlm", "openai", "--vlm-base-url", server.url + "/v1", "--vlm-model", "test-vlm",
            "--max-attempts-factor", "4", "--progress", "false"]
    assert main(args) == 0
    asked = [s.json() for s in server.seen]
    assert [m["messages"][0]["content"][0]["text"].split(":")[0] for m in asked] == ["Video Analysis"] * len(spans) + [
        "Constraint Extraction"]
    assert all(m["model"] == "test-vlm" for m in asked) and all(s.path == "/v1/chat/completions" for s in server.seen)
    with h5py.File(out / "source.hdf5") as f:  # labels stored: D where the model said, the grasp left in R
        for name, d in spans.items():
            lab = f[f"data/{name}/datagen_info/pose_labels"][()]
            a, b = d[-1]
            assert lab[a + 2 : b - 2].tolist() == [b"D"] * (b - a - 4) and lab[0] == b"R"
    image = asked[-1]["messages"][0]["content"][1]["image_url"]["url"].split(",", 1)[1]
    shown = iio.imread(base64.b64decode(image), extension=".png")
    np.testing.assert_array_equal(shown, iio.imread(out / "keypoints.png"))  # one extraction: the image is the planner's list
    assert json.loads((out / "keypoints.json").read_text())["scene"]["demo"] == "demo_0"
    summary = json.loads((out / "run.json").read_text())
    assert summary["analysis"]["program"] == "openai:test-vlm" and summary["analysis"]["labels"] == "vlm openai"
    assert summary["analysis"]["keypoints"].startswith("extracted in the source scene")
    assert summary["stage1"]["planner_calls"] > 0 and ("stage2_path_constraint1",) in seen_paths
    assert validate(out / "stage1.hdf5").num_demos == 1 and validate(out / "stage2.hdf5").num_demos == 1
