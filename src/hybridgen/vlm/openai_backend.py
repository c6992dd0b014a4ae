"""Any OpenAI-compatible chat server (OpenAI, vLLM, Ollama...) via the openai client.

Chat APIs take images, not video, so a video goes as up to ``max_frames`` sampled frames,
each preceded by its timestamp, which keeps the answer in the video's seconds. A subtask
segment's clip is named by its times in that video instead of being sampled again (one
video's frames already span every segment; 48 more frames per clip would triple the request).
"""

from __future__ import annotations

import base64
import os

from ..errors import ConfigError, VLMError, require_package
from .backend import Failure, VLMBackend, VLMRequest, retry_after, status_failure, transport_failure
from .media import Image, Video, VideoClip, encode_png

DEFAULT_MODEL = "gpt-4o"


def _image_part(png: bytes) -> dict:
    return {"type": "image_url", "image_url": {"url": "data:image/png;base64," + base64.b64encode(png).decode()}}


def _clip_note(clip: VideoClip) -> str:
    """A subtask clip, named but not sent: its frames would spend the frame budget twice."""
    end = clip.start_s + clip.duration
    return f"{clip.caption} (not sent separately: see the frames at t = {clip.start_s:.2f} s to {end:.2f} s above)"


class OpenAIBackend(VLMBackend):
    name = "openai"

    def __init__(self, model: str | None = None, *, api_key: str | None = None, base_url: str | None = None,
                 temperature: float = 0.0, max_frames: int = 48, **kwargs):
        super().__init__(model or DEFAULT_MODEL, params={"temperature": temperature, "max_frames": max_frames},
                         **kwargs)
        self._api_key = api_key
        self.base_url = base_url or os.environ.get("OPENAI_BASE_URL") or None
        self._client = None

    def api_key(self) -> str:
        """The explicit key, else OPENAI_API_KEY; a custom base_url (local server) needs none."""
        key = self._api_key or os.environ.get("OPENAI_API_KEY")
        if key:
            return key
        if self.base_url:
            return "EMPTY"  # vLLM / Ollama accept any key
        raise ConfigError("the openai backend needs OPENAI_API_KEY, or a base_url of an OpenAI-compatible "
                          "server (--vlm-base-url / OPENAI_BASE_URL), or use --vlm offline")

    def client(self):  # noqa: ANN201 - openai.OpenAI
        if self._client is None:
            openai = require_package("openai", "vlm")
            self._client = openai.OpenAI(api_key=self.api_key(), base_url=self.base_url, timeout=self.timeout_s,
                                         max_retries=0)
        return self._client

    def content(self, request: VLMRequest) -> list[dict]:
        """The user message parts: prompt, then each image / timestamped video frames."""
        parts: list[dict] = [{"type": "text", "text": request.prompt}]
        for m in request.media:
            if isinstance(m, Image):
                parts.append(_image_part(m.encoded()))
                continue
            if isinstance(m, VideoClip):
                parts.append({"type": "text", "text": _clip_note(m)})
                continue
            assert isinstance(m, Video)
            frames = m.sample(self.params["max_frames"])
            parts.append({"type": "text", "text": f"Video: {m.duration:.1f} s long; {len(frames)} frames sampled "
                          "from it follow, each after its timestamp in seconds."})
            for t, rgb in frames:
                parts.append({"type": "text", "text": f"t = {t:.1f} s"})
                parts.append(_image_part(encode_png(rgb)))
        return parts

    def _send(self, request: VLMRequest) -> str:
        resp = self.client().chat.completions.create(
            model=self.model, messages=[{"role": "user", "content": self.content(request)}],
            temperature=self.params["temperature"])
        choices = getattr(resp, "choices", None) or []
        if not choices:
            raise VLMError(f"openai model {self.model!r} returned no choices")
        text = choices[0].message.content if choices[0].message is not None else None
        if not text or not text.strip():
            raise VLMError(f"openai model {self.model!r} returned an empty answer "
                           f"(finish reason: {choices[0].finish_reason})")
        return text

    def _classify(self, exc: Exception) -> Failure:
        openai = require_package("openai", "vlm")
        if isinstance(exc, openai.APIStatusError):
            body = getattr(exc, "body", None)
            msg = body.get("message") if isinstance(body, dict) and body.get("message") else exc.message
            return status_failure(self.name, self.model, exc.status_code, str(msg), retry_after(exc.response.headers))
        return transport_failure(self.name, exc) or Failure(
            False, VLMError(f"openai: malformed response or client error: {type(exc).__name__}: {exc}"))
