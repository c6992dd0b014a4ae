"""The two questions HybridGen asks a VLM, as functions returning checked results."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..constraints import ConstraintProgram, parse_program
from ..errors import ConstraintError, VLMError
from .backend import VLMBackend, VLMRequest, VLMResponse
from .media import INTERPOLATION_FACTOR, Image, Video, interpolate_video, seconds_to_steps
from .parse import parse_intervals, quote
from .prompts import VIDEO_ANALYSIS_PROMPT, constraint_prompt
from .segments import VideoSegment, segment_clip


@dataclass(frozen=True)
class VideoAnalysis:
    """Expert-dependent spans in seconds of the interpolated video and in demo steps."""

    seconds: list[tuple[int, int]]
    steps: list[tuple[int, int]]  # half-open [a, b) demo-step ranges
    response: VLMResponse
    video_duration_s: float


def video_request(video: Video, *, task: str | None = None, factor: int = INTERPOLATION_FACTOR) -> VLMRequest:
    """The video-analysis question exactly as sent (the video interpolated ``factor``x first)."""
    clip = interpolate_video(video, factor) if factor > 1 else video
    return VLMRequest("video_analysis", VIDEO_ANALYSIS_PROMPT, (clip,), task)


def constraint_request(task: str, description: str, image: Image | None = None, video: Video | None = None,
                       segments: Sequence[VideoSegment] = ()) -> VLMRequest:
    """The constraint question exactly as sent: task text and the video's subtask segments, then the
    keypoint image, the demo video and one clip per segment (so each subtask can be watched alone)."""
    if segments and video is None:
        raise VLMError("subtask segments were given without the video they annotate")
    clips = tuple(segment_clip(video, s) for s in segments) if video is not None else ()
    media = tuple(m for m in (image, video) if m is not None) + clips
    return VLMRequest("constraints", constraint_prompt(description, segments), media, task)


def analyze_video(backend: VLMBackend, video: Video, num_steps: int, *, task: str | None = None,
                  factor: int = INTERPOLATION_FACTOR) -> VideoAnalysis:
    """Ask which spans need expert data; interpolate ``factor``x first, map seconds to steps."""
    req = video_request(video, task=task, factor=factor)
    clip = req.media[0]
    resp = backend.ask(req)
    seconds = parse_intervals(resp.text, clip.duration)
    steps = [seconds_to_steps(s, e, clip, num_steps) for s, e in seconds]
    return VideoAnalysis(seconds, steps, resp, clip.duration)


@dataclass(frozen=True)
class ProposedProgram:
    program: ConstraintProgram
    response: VLMResponse


def propose_constraints(backend: VLMBackend, task: str, description: str, image: Image | None = None,
                        video: Video | None = None, segments: Sequence[VideoSegment] = ()) -> ProposedProgram:
    """Ask for a constraint program (task text + keypoint image + demo video and its segments) and check it."""
    resp = backend.ask(constraint_request(task, description, image, video, segments))
    origin = f"{resp.backend}:{resp.model}"
    try:
        program = parse_program(resp.text, origin=origin)
    except ConstraintError as exc:
        raise VLMError(f"{resp.backend} model {resp.model!r} wrote a constraint program that was rejected: "
                       f"{exc}\nanswer: {quote(resp.text, 1200)}") from exc
    return ProposedProgram(program, resp)
