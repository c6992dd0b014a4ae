"""Short sample videos for the report: a few demos replayed from their stored states.

Frames come from the project's own renderer (``segmentation.replay.render_demo_video``, the
agentview camera the VLM sees), small, as H.264 MP4 bytes. Offscreen CPU rendering costs about
0.1 s a frame whatever the size, so a clip is a fixed number of frames spread over the demo.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass

import imageio
import numpy as np

from ..errors import DatasetError, HybridGenError
from ..segmentation.replay import DEFAULT_FPS, render_demo_video
from ..sim import make_env
from ..sim.interface import Simulator
from .rundata import DemoTrace, RunData


CLIP_FPS = 8.0


@dataclass(frozen=True)
class Clip:
    label: str
    mp4: bytes
    steps: int  # of the demo
    frames: int  # of the clip

    @property
    def speedup(self) -> float:
        """How much faster than real time the clip plays."""
        return (self.steps / DEFAULT_FPS) / (self.frames / CLIP_FPS) if self.frames else 1.0


def encode_mp4(frames: np.ndarray, fps: float) -> bytes:
    """H.264 MP4 (yuv420p, plays in every browser) of (N, H, W, 3) uint8 frames."""
    fd, path = tempfile.mkstemp(suffix=".mp4")
    os.close(fd)
    try:
        imageio.mimwrite(path, frames, fps=fps, macro_block_size=1, quality=6)
        with open(path, "rb") as f:
            return f.read()
    finally:
        os.unlink(path)


def render_clip(env: Simulator, t: DemoTrace, size: int, frames: int) -> Clip:
    """``frames`` evenly spaced steps of the demo, ``size`` x ``size`` pixels."""
    if t.states is None:
        raise DatasetError(f"{t.name}: no states were read for a video")
    idx = np.unique(np.linspace(0, len(t.states) - 1, min(len(t.states), frames)).round().astype(int))
    video = render_demo_video(env, t.states[idx], model_xml=t.model_xml or None, height=size, width=size)
    return Clip(t.name, encode_mp4(video.frames, CLIP_FPS), len(t.states), len(idx))


def pick_demos(data: RunData, count: int) -> list[tuple[str, str, DemoTrace]]:
    """Up to ``count`` (file, task, demo): the final dataset's first demos, then stage 1's, then a source."""
    order = [f for f in reversed(data.files) if f.name != "source"] + [f for f in data.files if f.name == "source"]
    per_file: list[list[tuple[str, str, DemoTrace]]] = [
        [(f.name, f.task or data.task, t) for t in f.samples if t.states is not None] for f in order]
    picked: list[tuple[str, str, DemoTrace]] = []
    while len(picked) < count and any(per_file):
        for lst in per_file:  # round robin: the grid shows every stage before a second demo of one
            if lst and len(picked) < count:
                picked.append(lst.pop(0))
    rank = {n: i for i, n in enumerate(f.name for f in data.files)}
    return sorted(picked, key=lambda p: (rank[p[0]], p[2].name))


def render_clips(data: RunData, count: int = 4, size: int = 128, frames: int = 32,
                 env_for: Callable[[str], Simulator] = make_env) -> tuple[list[Clip], str]:
    """The sample clips and, when the simulator could not render them, why (the report says so)."""
    envs: dict[str, Simulator] = {}
    clips: list[Clip] = []
    try:
        for name, task, t in pick_demos(data, count):
            env = envs.get(task) or envs.setdefault(task, env_for(task))
            clip = render_clip(env, t, size, frames)
            clips.append(Clip(f"{name} · {t.name}", clip.mp4, clip.steps, clip.frames))
    except HybridGenError as exc:
        return clips, f"videos stopped: {exc}"
    finally:
        for env in envs.values():
            env.close()
    return clips, ""
