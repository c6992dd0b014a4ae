"""Images and videos sent to a VLM: raw frames, stable hashes, encodings, interpolation.

A backend needs bytes (PNG, MP4) while the cache needs a hash that does not depend on the
encoder, so both hash the raw pixels plus the timing. The paper interpolates every video
10x before analysis because Gemini answers in whole seconds: played at the control rate,
the 10x video is 10x longer, so one answered second is a tenth as many demo steps.
"""

from __future__ import annotations

import hashlib
import os
import struct
import tempfile
import zlib
from dataclasses import dataclass, field

import numpy as np

from ..errors import VLMError

INTERPOLATION_FACTOR = 10  # the paper's frame interpolation before video analysis


def _memo(obj: object, fn) -> bytes:  # noqa: ANN001
    blob = obj.__dict__.get("_blob")
    if blob is None:
        blob = fn()
        object.__setattr__(obj, "_blob", blob)
    return blob


def _check_frames(frames: np.ndarray) -> np.ndarray:
    arr = np.asarray(frames)
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8 or len(arr) == 0:
        raise VLMError(f"video frames have shape {arr.shape} dtype {arr.dtype}; expected (N, H, W, 3) uint8, N >= 1")
    return arr


def encode_png(rgb: np.ndarray) -> bytes:
    """Lossless PNG of an (H, W, 3) uint8 image, with no imaging library."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise VLMError(f"image has shape {img.shape}; expected (H, W, 3)")
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


@dataclass(frozen=True)
class Image:
    """One RGB image (e.g. the keypoint-annotated scene)."""

    rgb: np.ndarray
    mime: str = "image/png"

    @property
    def sha256(self) -> str:
        h = hashlib.sha256(b"image")
        h.update(str(self.rgb.shape).encode())
        h.update(np.ascontiguousarray(self.rgb).tobytes())
        return h.hexdigest()

    def encode(self) -> bytes:
        return encode_png(self.rgb)

    def encoded(self) -> bytes:
        """``encode()`` once per object (the request and the cache share the bytes)."""
        return _memo(self, self.encode)

    @property
    def extension(self) -> str:
        return "png"


@dataclass(frozen=True)
class Video:
    """Source frames played at ``fps``, optionally ``factor``x interpolated (computed lazily).

    Frame ``k`` shows source position ``k / factor`` (a linear blend of its two neighbours;
    the last source frame is held for its ``factor`` slots), so a long interpolated video
    never sits in memory. ``source_steps[i]`` is the demo step source frame ``i`` shows.
    """

    frames: np.ndarray  # (N, H, W, 3) uint8 source frames
    fps: float
    factor: int = 1
    source_steps: np.ndarray = field(default=None)  # type: ignore[assignment]
    mime: str = "video/mp4"

    def __post_init__(self) -> None:
        _check_frames(self.frames)
        if not self.fps > 0:
            raise VLMError(f"video fps={self.fps}: expected > 0")
        if int(self.factor) != self.factor or self.factor < 1:
            raise VLMError(f"interpolation factor {self.factor}: expected an integer >= 1")
        if self.source_steps is None:
            object.__setattr__(self, "source_steps", np.arange(len(self.frames), dtype=float))

    @property
    def num_frames(self) -> int:
        return len(self.frames) * int(self.factor)

    @property
    def duration(self) -> float:
        """Seconds of playback."""
        return self.num_frames / self.fps

    def frame(self, k: int) -> np.ndarray:
        """Playback frame ``k`` (blended on the fly)."""
        n, f = len(self.frames), int(self.factor)
        lo, rem = divmod(int(k), f)
        lo = min(lo, n - 1)
        hi = min(lo + 1, n - 1)
        if rem == 0 or hi == lo:
            return self.frames[lo]
        w = rem / f
        blend = self.frames[lo].astype(np.float32) * (1 - w) + self.frames[hi].astype(np.float32) * w
        return np.rint(blend).astype(np.uint8)

    def iter_frames(self):  # noqa: ANN201 - Iterator[np.ndarray]
        for k in range(self.num_frames):
            yield self.frame(k)

    @property
    def step_of_frame(self) -> np.ndarray:
        """Demo step (fractional) shown by each playback frame."""
        pos = np.arange(self.num_frames) / self.factor
        return np.interp(pos, np.arange(len(self.frames)), self.source_steps)

    @property
    def sha256(self) -> str:
        h = hashlib.sha256(b"video")
        h.update(f"{self.frames.shape}|{self.fps!r}|{int(self.factor)}".encode())
        h.update(np.ascontiguousarray(self.frames).tobytes())
        return h.hexdigest()

    def encode(self) -> bytes:
        """H.264 MP4 via the ffmpeg that ships inside imageio-ffmpeg."""
        import imageio_ffmpeg

        h, w = self.frames.shape[1:3]
        fd, path = tempfile.mkstemp(suffix=".mp4")
        os.close(fd)
        try:
            writer = imageio_ffmpeg.write_frames(path, (w, h), fps=self.fps, macro_block_size=1, quality=8,
                                                 ffmpeg_log_level="error")
            writer.send(None)
            for f in self.iter_frames():
                writer.send(np.ascontiguousarray(f))
            writer.close()
            with open(path, "rb") as fh:
                return fh.read()
        finally:
            os.unlink(path)

    def encoded(self) -> bytes:
        """``encode()`` once per object (the request and the cache share the bytes)."""
        return _memo(self, self.encode)

    @property
    def extension(self) -> str:
        return "mp4"

    def sample(self, max_frames: int) -> list[tuple[float, np.ndarray]]:
        """Up to ``max_frames`` evenly spaced (timestamp seconds, frame) pairs, first and last included."""
        n = self.num_frames
        idx = np.unique(np.linspace(0, n - 1, num=min(max_frames, n)).round().astype(int))
        return [(float(i / self.fps), self.frame(int(i))) for i in idx]


@dataclass(frozen=True)
class VideoClip(Video):
    """A part of a longer video sent on its own, with the caption that says which part.

    ``start_s`` is where the clip begins in the video it was cut from; backends that cannot
    send video point the model at those times of the full video instead.
    """

    caption: str = ""
    start_s: float = 0.0

    @property
    def sha256(self) -> str:
        h = hashlib.sha256(b"clip")
        h.update(f"{self.start_s!r}|{self.caption}|".encode())
        h.update(Video.sha256.fget(self).encode())
        return h.hexdigest()


def interpolate_video(video: Video, factor: int = INTERPOLATION_FACTOR) -> Video:
    """The same video with ``factor``x as many frames at the same frame rate (``factor``x longer)."""
    if factor < 1:
        raise VLMError(f"interpolation factor {factor}: expected >= 1")
    return Video(video.frames, video.fps, int(video.factor) * int(factor), video.source_steps, video.mime)


def seconds_to_steps(start_s: float, end_s: float, video: Video, num_steps: int) -> tuple[int, int]:
    """Half-open demo-step range ``[a, b)`` played between two times of ``video``."""
    return step_range(start_s, end_s, num_steps, fps=video.fps, factor=int(video.factor),
                      source_steps=video.source_steps)


def step_range(start_s: float, end_s: float, num_steps: int, *, fps: float, factor: int,
               source_steps: np.ndarray | None = None) -> tuple[int, int]:
    """``seconds_to_steps`` from the video's timing alone (an answer given for a video shown elsewhere).

    Time ``t`` is frame position ``t * fps``; its demo step is interpolated from the source
    frames' steps (default: one frame per step); a time at or past the end maps to ``num_steps``.
    """
    src_steps = np.arange(num_steps, dtype=float) if source_steps is None else np.asarray(source_steps, dtype=float)
    n = len(src_steps) * int(factor)

    def step_at(t: float) -> float:
        p = t * fps
        if p >= n:
            return float(num_steps)
        return float(np.interp(p / factor, np.arange(len(src_steps), dtype=float), src_steps))

    a = int(np.floor(step_at(max(start_s, 0.0)) + 1e-9))
    b = int(np.ceil(step_at(max(end_s, 0.0)) - 1e-9))
    a = min(max(a, 0), num_steps - 1)
    return a, min(max(b, a + 1), num_steps)
