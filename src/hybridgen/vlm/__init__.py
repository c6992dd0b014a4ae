"""VLM layer: backends (offline default, gemini, openai-compatible), cache, prompts, parsing.

Importing this package loads no client library; google-genai / openai load on first use
(``pip install 'hybridgen[vlm]'``).
"""

from .backend import RetryPolicy, VLMBackend, VLMRequest, VLMResponse
from .cache import VLMCache, cache_key
from .media import INTERPOLATION_FACTOR, Image, Video, VideoClip, interpolate_video, seconds_to_steps
from .parse import parse_intervals
from .prompts import CONSTRAINT_EXTRACTION_PROMPT, VIDEO_ANALYSIS_PROMPT, constraint_prompt
from .registry import BACKENDS, make_backend
from .segments import VideoSegment, video_segments
from .tasks import analyze_video, propose_constraints

__all__ = [
    "BACKENDS", "CONSTRAINT_EXTRACTION_PROMPT", "INTERPOLATION_FACTOR", "Image", "RetryPolicy",
    "VIDEO_ANALYSIS_PROMPT", "VLMBackend", "VLMCache", "VLMRequest", "VLMResponse", "Video", "VideoClip",
    "VideoSegment", "analyze_video",
    "cache_key", "constraint_prompt", "interpolate_video", "make_backend", "parse_intervals",
    "propose_constraints", "seconds_to_steps", "video_segments",
]
