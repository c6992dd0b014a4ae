"""Frame interpolation, seconds-to-steps mapping, PNG/MP4 encoding, interval parsing."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from hybridgen.errors import VLMError
from hybridgen.vlm import Image, Video, interpolate_video, parse_intervals, seconds_to_steps
from hybridgen.vlm.prompts import CONSTRAINT_EXTRACTION_PROMPT, VIDEO_ANALYSIS_PROMPT, constraint_prompt


def decode_png(data: bytes) -> np.ndarray:
    """Minimal decoder for the filter-0 RGB PNGs encode_png writes."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, size = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    w, h = size
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (rows[:, 0] == 0).all()
    return rows[:, 1:].reshape(h, w, 3)


def test_png_roundtrip() -> None:
    img = np.random.default_rng(1).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    np.testing.assert_array_equal(decode_png(Image(img).encode()), img)


def test_interpolation_10x_values_and_steps() -> None:
    frames = np.stack([np.full((2, 2, 3), v, np.uint8) for v in (0, 100, 200)])
    out = interpolate_video(Video(frames, fps=20.0), 10)
    assert out.num_frames == 30 and out.fps == 20.0 and out.duration == pytest.approx(1.5)
    assert [int(out.frame(k)[0, 0, 0]) for k in (0, 5, 10, 15, 19, 20, 29)] == [0, 50, 100, 150, 190, 200, 200]
    assert [int(f[0, 0, 0]) for f in out.iter_frames()][:3] == [0, 10, 20]
    assert out.step_of_frame[15] == pytest.approx(1.5) and out.step_of_frame[29] == pytest.approx(2.0)


def test_seconds_map_back_to_steps() -> None:
    steps, fps = 150, 20.0  # a 7.5 s demo; 75 s after 10x interpolation at the same frame rate
    clip = interpolate_video(Video(np.zeros((steps, 2, 2, 3), np.uint8), fps=fps), 10)
    assert clip.duration == pytest.approx(75.0)
    assert seconds_to_steps(30, 36, clip, steps) == (60, 72)  # 1 s of video = 2 demo steps
    assert seconds_to_steps(0, 75, clip, steps) == (0, 150)
    assert seconds_to_steps(74, 75, clip, steps) == (148, 150)
    assert seconds_to_steps(0, 1, clip, steps) == (0, 2)
    plain = Video(np.zeros((steps, 2, 2, 3), np.uint8), fps=fps)  # without interpolation: 1 s = 20 steps
    assert seconds_to_steps(2, 4, plain, steps) == (40, 80)


def test_mp4_encode_has_all_frames() -> None:
    import imageio_ffmpeg

    vid = Video(np.random.default_rng(0).integers(0, 255, (12, 16, 16, 3), dtype=np.uint8), fps=20.0)
    data = vid.encoded()
    assert data[4:8] == b"ftyp" and vid.encoded() is data  # encoded once
    import os
    import tempfile

    fd, path = tempfile.mkstemp(suffix=".mp4")
    os.write(fd, data)
    os.close(fd)
    try:
        reader = imageio_ffmpeg.read_frames(path)
        meta = next(reader)
        assert meta["fps"] == 20.0 and tuple(meta["size"]) == (16, 16)
        assert sum(1 for _ in reader) == 12
    finally:
        os.unlink(path)


def test_hash_depends_on_pixels_and_timing() -> None:
    f = np.zeros((3, 4, 4, 3), np.uint8)
    g = f.copy()
    g[1, 1, 1, 1] = 1
    assert Video(f, 20.0).sha256 == Video(f.copy(), 20.0).sha256
    assert Video(f, 20.0).sha256 != Video(g, 20.0).sha256 != Video(f, 10.0).sha256
    assert Video(f, 20.0).sha256 != interpolate_video(Video(f, 20.0)).sha256


def test_bad_frames_rejected() -> None:
    with pytest.raises(VLMError, match="uint8"):
        Video(np.zeros((3, 4, 4, 3), np.float32), 20.0)
    with pytest.raises(VLMError, match="fps"):
        Video(np.zeros((3, 4, 4, 3), np.uint8), 0.0)


@pytest.mark.parametrize("text,expected", [
    ('```json\n[\n{"start": 2, "end": 4},\n{"start": 7, "end": 11}\n]\n```', [(2, 4), (7, 11)]),
    ('The robot inserts the nut. Intervals: [{"start": 30, "end": 38}] as requested.', [(30, 38)]),
    ('Here:\n```\n[{"start": 9, "end": 12}, {"start": 1, "end": 3}, {"start": 11, "end": 14}]\n```', [(1, 3), (9, 14)]),
    ('[{"start": 2.0, "end": 5}]', [(2, 5)]),
    ("Nothing needs an expert.\n```json\n[]\n```", []),
    ('Step [1] looks easy. ```json\n[{"start": 3, "end": 4}]\n```', [(3, 4)]),
])
def test_parse_intervals_accepts(text: str, expected: list) -> None:
    assert parse_intervals(text, duration=40.0) == expected


@pytest.mark.parametrize("text,match", [
    ("", "empty"),
    ("I cannot analyse this video.", "no JSON list"),
    ('{"start": 1, "end": 2}', "no JSON list"),
    ('[{"start": 5, "end": 5}]', "not before"),
    ('[{"start": 8, "end": 3}]', "not before"),
    ('[{"start": -1, "end": 3}]', "outside the video"),
    ('[{"start": 30, "end": 45}]', "outside the video"),
    ('[{"start": 2.5, "end": 4}]', "whole number"),
    ('[{"start": "2", "end": 4}]', "not a number"),
    ('[{"begin": 2, "end": 4}]', "expected"),
    ('[[2, 4]]', "expected"),
])
def test_parse_intervals_rejects_and_quotes(text: str, match: str) -> None:
    with pytest.raises(VLMError, match=match) as info:
        parse_intervals(text, duration=40.0)
    if text:
        assert text[:10].replace('"', '\\"') in str(info.value)


def test_prompts_are_the_papers() -> None:
    assert VIDEO_ANALYSIS_PROMPT.startswith("Video Analysis:\n            In this video, you will see a robotic arm")
    assert '{"start": 7, "end": 11}' in VIDEO_ANALYSIS_PROMPT
    assert CONSTRAINT_EXTRACTION_PROMPT.startswith("Constraint Extraction:\n## Instructions\nSuppose you are")
    assert "get_grasping_cost_by_keypoint_idx(i)" in CONSTRAINT_EXTRACTION_PROMPT
    p = constraint_prompt("pick up the square nut")
    assert p.endswith('## Query\nQuery Task: "pick up the square nut"\nQuery Image:\nQuery Video:\n')
