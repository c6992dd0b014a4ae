"""Asking a model by hand: `analyze --print-prompt` writes exactly what the live path sends; answers come back as files."""

from __future__ import annotations

import base64
import json

import h5py
import numpy as np
import pytest

from hybridgen.constraints import bundled_program_text
from hybridgen.constraints.store import load_stored_program
from hybridgen.errors import ConstraintError
from hybridgen.keypoints.command import SceneKeypoints
from hybridgen.keypoints.serialize import read_proposal
from hybridgen.segmentation import read_pose_labels
from hybridgen.segmentation.analyze import analyze_sources, write_prompts

from .conftest import GreyEnv, Reply

pytest.importorskip("openai")

SIZE = (32, 32)
PROGRAM_ANSWER = ("Here is my decomposition of the task into three stages.\n\n```python\n"
                  + bundled_program_text("square") + "```\n\nThe grasp is its own stage, as required.")
LABELS_ANSWER = 'The precise parts are:\n```json\n[{"start": 14, "end": 22}, {"start": 63, "end": 89}]\n```\n'




def _reply(text: str) -> Reply:
    return Reply(200, {"id": "c", "object": "chat.completion", "created": 1, "model": "m",
                       "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]})


@pytest.fixture
def source(tmp_path):
    from segmentation_synth import square_demo, write_source  # noqa: PLC0415 - see tests/vlm/conftest.py

    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo()})
    return path


IMAGE = np.arange(8 * 8 * 3, dtype=np.uint8).reshape(8, 8, 3)


def test_printed_prompts_are_what_the_live_path_sends(server, no_keys, source, tmp_path):
    out = tmp_path / "prompts"
    written, index = write_prompts(source, "square_d0", out, keypoint_image=IMAGE, env_factory=lambda _: GreyEnv(),
                                   height=SIZE[0], width=SIZE[1])
    assert [w.name for w in written] == ["video_analysis_demo_0", "constraints"]
    server.queue(_reply(LABELS_ANSWER), _reply(PROGRAM_ANSWER))
    res = analyze_sources(source, "square_d0", vlm="openai", model="m", base_url=server.url + "/v1",
                          cache_dir=tmp_path / "cache", keypoint_image=IMAGE, env_factory=lambda _: GreyEnv(),
                          video_size=SIZE)
    asked = [s.json()["messages"][0]["content"] for s in server.seen]
    assert asked[0][0]["text"] == (out / "video_analysis_demo_0.prompt.txt").read_text()
    assert asked[1][0]["text"] == (out / "constraints.prompt.txt").read_text()
    png = base64.b64decode(asked[1][1]["image_url"]["url"].split(",", 1)[1])
    assert png == (out / "constraints.media0.png").read_bytes()  # the same keypoint image, byte for byte
    recorded = {m["sha256"] for p in (tmp_path / "cache").glob("??/*.json") for m in json.loads(p.read_text())["media"]}
    printed = {m["sha256"] for r in json.loads(open(index).read())["requests"] for m in r["media"]}
    assert printed == recorded  # the same videos (10x for the analysis, plain for the constraint query)
    for r in json.loads(open(index).read())["requests"]:
        for m in r["media"]:
            assert (out / m["file"]).stat().st_size > 0
    assert res.program.num_stages == 3 and res.analyses[0].detail["steps"] == [(28, 44), (126, 178)]
    template = json.loads((out / "labels.template.json").read_text())
    assert template["video"] == {"fps": 20.0, "factor": 10} and list(template["demos"]) == ["demo_0"]
    with h5py.File(source) as f:  # print-prompt stored nothing; the live analysis did
        assert "datagen_info/pose_labels" in f["data/demo_0"]


def test_answers_pasted_into_files_are_checked_and_stored_without_a_model(no_keys, source, tmp_path):
    answer = tmp_path / "answer.md"
    answer.write_text(PROGRAM_ANSWER)
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"demos": {"demo_0": LABELS_ANSWER}}))
    res = analyze_sources(source, "square_d0", vlm="openai", labels_file=labels, program_file=answer)
    assert res.analyses[0].method == "file" and load_stored_program(source).origin == str(answer)
    lab = read_pose_labels(source)["demo_0"]
    assert lab[28:44].tolist() == [b"D"] * 16 and lab[27] == b"R"
    bad = tmp_path / "bad.py"
    bad.write_text("```python\nimport os\nnum_stages = 1\n```")
    with pytest.raises(ConstraintError, match="bad.py"):
        analyze_sources(source, "square_d0", program_file=bad)


def test_print_prompt_saves_the_numbered_keypoints_the_image_shows(source, tmp_path):
    record = {"keypoints": [{"index": 0, "object": "end_effector", "body_frame": [0, 0, 0]},
                            {"index": 1, "object": "square_nut", "body_frame": [0.01, 0, 0]}]}
    out = tmp_path / "prompts"
    _, index = write_prompts(source, "square_d0", out, env_factory=lambda _: GreyEnv(), height=SIZE[0], width=SIZE[1],
                             scene=lambda env: SceneKeypoints((), IMAGE, record))
    assert json.loads(open(index).read())["keypoints"] == "keypoints.json"
    assert [k.body for k in read_proposal(out / "keypoints.json")] == ["end_effector", "square_nut"]
    assert (out / "constraints.media0.png").stat().st_size > 0
