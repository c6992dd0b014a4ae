"""The per-subtask time segments the constraint query pre-annotates on the demo video.

The paper (Sec. "Constraint generation") pre-annotates each subtask's temporal segment
in the demonstration video so the model writes constraints per subtask, not for vague
phases. A segment is a half-open frame range of the query video; its seconds are frame /
fps of that video, so the times in the prompt and the clips sent name the same frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import VLMError
from .media import Video, VideoClip


@dataclass(frozen=True)
class VideoSegment:
    """Subtask ``subtask`` (1-based) plays frames ``[start_frame, end_frame)`` of the query video."""

    subtask: int
    description: str
    object_ref: str
    start_frame: int
    end_frame: int
    fps: float

    def __post_init__(self) -> None:
        if not 0 <= self.start_frame < self.end_frame or not self.fps > 0:
            raise VLMError(f"subtask {self.subtask} segment frames [{self.start_frame}, {self.end_frame}) at "
                           f"{self.fps} fps: expected 0 <= start < end and fps > 0")

    @property
    def start_s(self) -> float:
        return self.start_frame / self.fps

    @property
    def end_s(self) -> float:
        return self.end_frame / self.fps

    def line(self) -> str:
        """How the prompt states this segment."""
        return (f'- subtask {self.subtask} "{self.description}" (object: {self.object_ref}): '
                f"{self.start_s:.2f} s to {self.end_s:.2f} s, frames {self.start_frame} to {self.end_frame}")


def frame_of_step(video: Video, step: int) -> int:
    """First playback frame of ``video`` showing demo step ``step`` (``num_frames`` past the end)."""
    return int(np.searchsorted(np.asarray(video.source_steps), step, side="left")) * int(video.factor)


def video_segments(video: Video, spans: Sequence[tuple[int, int]],
                   subtasks: Sequence[tuple[str, str]]) -> tuple[VideoSegment, ...]:
    """Segments of ``video`` from per-subtask demo-step spans and their (description, object) pairs."""
    if len(spans) != len(subtasks):
        raise VLMError(f"{len(spans)} subtask spans for {len(subtasks)} subtasks")
    return tuple(VideoSegment(k + 1, desc, obj, frame_of_step(video, a), frame_of_step(video, b), video.fps)
                 for k, ((a, b), (desc, obj)) in enumerate(zip(spans, subtasks)))


def segment_clip(video: Video, seg: VideoSegment) -> VideoClip:
    """The frames of one segment as their own clip (Gemini gets one MP4 per subtask)."""
    f = int(video.factor)
    lo, hi = seg.start_frame // f, -(-seg.end_frame // f)
    if hi > len(video.frames) or seg.fps != video.fps:
        raise VLMError(f"subtask {seg.subtask} segment ends at frame {seg.end_frame} ({seg.fps} fps) but the video "
                       f"has {video.num_frames} frames at {video.fps} fps")
    caption = f"Clip of subtask {seg.subtask}: {seg.start_s:.2f} s to {seg.end_s:.2f} s of the query video."
    return VideoClip(video.frames[lo:hi], video.fps, f, np.asarray(video.source_steps)[lo:hi], video.mime,
                     caption=caption, start_s=seg.start_s)


__all__ = ["VideoSegment", "frame_of_step", "segment_clip", "video_segments"]
