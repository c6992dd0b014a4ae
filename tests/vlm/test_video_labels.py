"""Live-VLM labels end to end: states -> rendered video -> 10x -> Gemini wire format -> steps."""

from __future__ import annotations

import base64
import os
import tempfile
from dataclasses import dataclass

import numpy as np
import pytest

from hybridgen.segmentation import read_pose_labels
from hybridgen.segmentation.analyze import analyze_file
from hybridgen.segmentation.replay import render_demo_video
from hybridgen.tasks import get_task
from hybridgen.vlm import make_backend

from .conftest import Reply

pytest.importorskip("google.genai")


@dataclass
class FakeFrame:
    rgb: np.ndarray


class FakeEnv:
    """Duck-typed env: each stored state (its step index) renders as a grey level."""

    def __init__(self) -> None:
        self.current = None
        self.calls: list[tuple[str, int, int]] = []

    def set_state(self, state) -> None:  # noqa: ANN001
        self.current = float(state.flat[0])

    def render(self, camera: str = "agentview", height: int = 84, width: int = 84, **_) -> FakeFrame:
        self.calls.append((camera, height, width))
        return FakeFrame(np.full((height, width, 3), int(self.current) % 256, np.uint8))


def test_render_demo_video_sets_each_state() -> None:
    env = FakeEnv()
    vid = render_demo_video(env, np.arange(5.0)[:, None], fps=20.0, height=8, width=12)
    assert vid.frames.shape == (5, 8, 12, 3) and vid.fps == 20.0
    assert vid.frames[:, 0, 0, 0].tolist() == [0, 1, 2, 3, 4]
    assert env.calls[0] == ("agentview", 8, 12)


def _frames_in_mp4(data: bytes) -> int:
    import imageio_ffmpeg

    fd, path = tempfile.mkstemp(suffix=".mp4")
    os.write(fd, data)
    os.close(fd)
    try:
        reader = imageio_ffmpeg.read_frames(path)
        next(reader)
        return sum(1 for _ in reader)
    finally:
        os.unlink(path)


def test_gemini_labels_written_from_answered_seconds(server, tmp_path) -> None:
    from segmentation_synth import square_demo, write_source  # noqa: PLC0415 - see conftest path note

    path = tmp_path / "src.hdf5"
    write_source(path, {"demo_0": square_demo()})  # 190 steps -> 1900 frames at 20 fps = 95 s after 10x
    server.queue(Reply(200, {"candidates": [{"content": {"role": "model", "parts": [
        {"text": '```json\n[{"start": 14, "end": 22}, {"start": 63, "end": 89}]\n```'}]}, "finishReason": "STOP"}]}))
    backend = make_backend("gemini", "gemini-test", base_url=server.url, api_key="k", cache_dir=tmp_path / "cache")
    (res,) = analyze_file(path, get_task("square_d0"), backend, env=FakeEnv(), video_size=(32, 32))
    assert res.method == "vlm:gemini:gemini-test" and res.detail["video_s"] == pytest.approx(95.0)
    assert res.detail["steps"] == [(28, 44), (126, 178)]  # 1 s = 2 steps
    assert read_pose_labels(path)["demo_0"].tobytes() == res.labels.tobytes()
    video = server.seen[0].json()["contents"][0]["parts"][1]["inlineData"]
    assert video["mime_type"] == "video/mp4"
    assert _frames_in_mp4(base64.urlsafe_b64decode(video["data"])) == 1900  # interpolated 10x before analysis
    # a rerun is answered from the cache
    (again,) = analyze_file(path, get_task("square_d0"), backend, env=FakeEnv(), video_size=(32, 32))
    assert again.detail["cached"] and len(server.seen) == 1
