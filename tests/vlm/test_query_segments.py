"""The constraint query carries the demo's per-subtask time segments (paper: "we pre-annotate temporal segments").

The synthetic Square demo's grasp signal fires at step CLOSE + GRASP_LAG = 35 of 190; at the
20 Hz control rate (one frame per step) subtask 1 is frames [0, 35) = 0.00-1.75 s and
subtask 2 frames [35, 190) = 1.75-9.50 s.
"""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from hybridgen.constraints import bundled_program_text
from hybridgen.errors import VLMError
from hybridgen.segmentation.analyze import analyze_sources, query_segments, read_records, write_prompts
from hybridgen.tasks import get_task
from hybridgen.vlm import Video, VideoClip, VideoSegment
from hybridgen.vlm.tasks import constraint_request

from .conftest import GreyEnv, Reply

SIZE = (16, 16)
FPS = 20.0
GRASP_END = 35  # synth.CLOSE + synth.GRASP_LAG
N = 190  # synth.END
LINES = ['- subtask 1 "grasp the square nut by its handle" (object: square_nut): 0.00 s to 1.75 s, frames 0 to 35',
         '- subtask 2 "insert the nut onto the square peg" (object: square_peg): 1.75 s to 9.50 s, frames 35 to 190']
PROGRAM_ANSWER = "```python\n" + bundled_program_text("square") + "```"
LABELS_ANSWER = '```json\n[{"start": 14, "end": 22}, {"start": 63, "end": 89}]\n```'




@pytest.fixture
def source(tmp_path):
    from segmentation_synth import CLOSE, END, GRASP_LAG, square_demo, write_source  # noqa: PLC0415

    assert (CLOSE + GRASP_LAG, END) == (GRASP_END, N)
    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo(), "demo_1": square_demo()})
    return path


def _video(n: int = N) -> Video:
    return Video(np.arange(n, dtype=np.uint8)[:, None, None, None].repeat(4, 1).repeat(4, 2).repeat(3, 3), FPS)


def test_segments_are_the_subtask_boundaries_in_frames_and_seconds(source) -> None:
    segs = query_segments(read_records(source)[0], get_task("square_d0"), _video())
    assert [(s.start_frame, s.end_frame) for s in segs] == [(0, GRASP_END), (GRASP_END, N)]
    assert [(s.start_s, s.end_s) for s in segs] == [(0.0, GRASP_END / FPS), (GRASP_END / FPS, N / FPS)] == [
        (0.0, 1.75), (1.75, 9.5)]
    assert [s.line() for s in segs] == LINES


def test_request_states_the_segments_and_sends_one_clip_each(source) -> None:
    video = _video()
    segs = query_segments(read_records(source)[0], get_task("square_d0"), video)
    req = constraint_request("square_d0", "desc", None, video, segs)
    tail = req.prompt.split("## Query\n", 1)[1]
    assert tail.splitlines()[4:] == LINES and "at 20 fps, end exclusive" in tail.splitlines()[3]
    assert [type(m) for m in req.media] == [Video, VideoClip, VideoClip]
    clips = req.media[1:]
    assert [c.num_frames for c in clips] == [35, 155] and [c.start_s for c in clips] == [0.0, 1.75]
    assert [int(c.frames[0, 0, 0, 0]) for c in clips] == [0, 35]  # frame 35 of the video opens clip 2
    assert clips[1].caption == "Clip of subtask 2: 1.75 s to 9.50 s of the query video."
    assert len({m.sha256 for m in req.media}) == 3
    plain = constraint_request("square_d0", "desc", None, video)  # no segments: the paper's listing alone
    assert "Query Video Segments" not in plain.prompt and plain.prompt.endswith("Query Video:\n")
    with pytest.raises(VLMError, match="without the video"):
        constraint_request("square_d0", "desc", None, None, segs)
    with pytest.raises(VLMError, match="frames"):
        VideoSegment(1, "x", "y", 5, 5, FPS)


def test_printed_constraint_prompt_lists_the_first_demos_segments(source, tmp_path) -> None:
    out = tmp_path / "prompts"
    write_prompts(source, "square_d0", out, env_factory=lambda _: GreyEnv(), height=SIZE[0], width=SIZE[1])
    prompt = (out / "constraints.prompt.txt").read_text()
    assert all(line in prompt.splitlines() for line in LINES)
    (req,) = [r for r in json.loads((out / "requests.json").read_text())["requests"] if r["name"] == "constraints"]
    assert [(m["kind"], m["frames"]) for m in req["media"]] == [("video", 190), ("videoclip", 35), ("videoclip", 155)]
    assert [m["start_s"] for m in req["media"][1:]] == [0.0, 1.75]


def _gemini(text: str) -> Reply:
    return Reply(200, {"candidates": [{"content": {"role": "model", "parts": [{"text": text}]},
                                       "finishReason": "STOP"}]})


def _openai(text: str) -> Reply:
    return Reply(200, {"id": "c", "object": "chat.completion", "created": 1, "model": "m",
                       "choices": [{"index": 0, "message": {"role": "assistant", "content": text},
                                    "finish_reason": "stop"}]})


def test_gemini_request_body_carries_segment_times_and_clips(server, no_keys, source, monkeypatch) -> None:
    pytest.importorskip("google.genai")
    monkeypatch.setenv("GEMINI_API_KEY", "k")
    server.queue(_gemini(LABELS_ANSWER), _gemini(LABELS_ANSWER), _gemini(PROGRAM_ANSWER))
    analyze_sources(source, "square_d0", vlm="gemini", model="g", base_url=server.url, env_factory=lambda _: GreyEnv(),
                    keypoint_image=np.zeros((8, 8, 3), np.uint8), video_size=SIZE)
    parts = server.seen[-1].json()["contents"][0]["parts"]
    assert parts[0]["text"].startswith("Constraint Extraction:") and parts[0]["text"].endswith("\n".join(LINES) + "\n")
    kinds = [p["inlineData"]["mime_type"] if "inlineData" in p else p["text"][:24] for p in parts[1:]]
    assert kinds == ["image/png", "video/mp4", "Clip of subtask 1: 0.00 ", "video/mp4", "Clip of subtask 2: 1.75 ",
                     "video/mp4"]
    assert parts[3]["text"] == "Clip of subtask 1: 0.00 s to 1.75 s of the query video."
    clip_bytes = [len(base64.urlsafe_b64decode(parts[i]["inlineData"]["data"])) for i in (2, 4, 6)]
    assert all(n > 0 for n in clip_bytes)


def test_openai_request_body_carries_segment_times(server, no_keys, source) -> None:
    pytest.importorskip("openai")
    server.queue(_openai(LABELS_ANSWER), _openai(LABELS_ANSWER), _openai(PROGRAM_ANSWER))
    analyze_sources(source, "square_d0", vlm="openai", model="m", base_url=server.url + "/v1",
                    env_factory=lambda _: GreyEnv(), video_size=SIZE)
    content = server.seen[-1].json()["messages"][0]["content"]
    assert all(line in content[0]["text"].splitlines() for line in LINES)
    notes = [c["text"] for c in content if c["type"] == "text" and c["text"].startswith("Clip of subtask")]
    assert notes == [
        "Clip of subtask 1: 0.00 s to 1.75 s of the query video. (not sent separately: see the frames at "
        "t = 0.00 s to 1.75 s above)",
        "Clip of subtask 2: 1.75 s to 9.50 s of the query video. (not sent separately: see the frames at "
        "t = 1.75 s to 9.50 s above)"]
    assert sum(c["type"] == "image_url" for c in content) == 48  # the one video's frames; no keypoint image here


@pytest.mark.sim
def test_printed_prompt_of_a_collected_square_demo_states_its_grasp_boundary(tmp_path) -> None:
    from hybridgen.cli import main
    from hybridgen.dataset.hdf5 import load_sources
    from hybridgen.segmentation.boundaries import signal_boundaries

    src, out = tmp_path / "src.hdf5", tmp_path / "prompts"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(src), "--seed", "3"]) == 0
    demo = load_sources(src)[0]
    (grasp, end), n = signal_boundaries(demo, get_task("square_d0")), len(demo)
    assert 0 < grasp < end == n
    assert demo.signals["grasp"][grasp] and not demo.signals["grasp"][grasp - 1]  # the grasp signal's onset
    write_prompts(src, "square_d0", out, height=32, width=32)
    lines = [ln for ln in (out / "constraints.prompt.txt").read_text().splitlines() if ln.startswith("- subtask")]
    assert lines == [
        f'- subtask 1 "grasp the square nut by its handle" (object: square_nut): 0.00 s to {grasp / 20:.2f} s, '
        f"frames 0 to {grasp}",
        f'- subtask 2 "insert the nut onto the square peg" (object: square_peg): {grasp / 20:.2f} s to '
        f"{n / 20:.2f} s, frames {grasp} to {n}"]
    media = json.loads((out / "requests.json").read_text())["requests"][-1]["media"]
    assert [m["frames"] for m in media if m["kind"] != "image"] == [n, grasp, n - grasp]
