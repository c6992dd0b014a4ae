"""Gemini through google-genai: the prompt, image and MP4 video in one generateContent call.

A subtask segment's clip goes as its own MP4 after a text part with its caption.
"""

from __future__ import annotations

import os

from ..errors import ConfigError, VLMError, require_package
from .backend import Failure, VLMBackend, VLMRequest, retry_after, status_failure, transport_failure
from .media import VideoClip

DEFAULT_MODEL = "gemini-2.5-flash"
KEY_VARS = ("GEMINI_API_KEY", "GOOGLE_API_KEY")
MAX_INLINE_BYTES = 20 * 1024 * 1024  # the API's inline request limit


class GeminiBackend(VLMBackend):
    name = "gemini"

    def __init__(self, model: str | None = None, *, api_key: str | None = None, base_url: str | None = None,
                 temperature: float = 0.0, **kwargs):
        super().__init__(model or DEFAULT_MODEL, params={"temperature": temperature}, **kwargs)
        self._api_key, self.base_url = api_key, base_url
        self._client = None

    def api_key(self) -> str:
        """The explicit key, else GEMINI_API_KEY / GOOGLE_API_KEY."""
        key = self._api_key or next((os.environ[v] for v in KEY_VARS if os.environ.get(v)), None)
        if not key:
            raise ConfigError("the gemini backend needs an API key: set GEMINI_API_KEY (or GOOGLE_API_KEY), "
                              "or use --vlm offline")
        return key

    def client(self):  # noqa: ANN201 - google.genai.Client
        if self._client is None:
            genai = require_package("google.genai", "vlm", "google-genai")
            types = require_package("google.genai.types", "vlm", "google-genai")
            opts = types.HttpOptions(base_url=self.base_url, timeout=int(self.timeout_s * 1000))
            self._client = genai.Client(api_key=self.api_key(), http_options=opts)
        return self._client

    def _contents(self, request: VLMRequest) -> list:
        types = require_package("google.genai.types", "vlm", "google-genai")
        parts = [types.Part.from_text(text=request.prompt)]
        total = 0
        for m in request.media:
            data = m.encoded()
            total += len(data)
            if isinstance(m, VideoClip):  # a subtask segment's clip: say which before it plays
                parts.append(types.Part.from_text(text=m.caption))
            parts.append(types.Part.from_bytes(data=data, mime_type=m.mime))
        if total > MAX_INLINE_BYTES:
            raise VLMError(f"gemini: media total {total / 1e6:.1f} MB exceeds the {MAX_INLINE_BYTES // 2**20} MB "
                           "inline limit; render the video smaller")
        return [types.Content(role="user", parts=parts)]

    def _send(self, request: VLMRequest) -> str:
        types = require_package("google.genai.types", "vlm", "google-genai")
        config = types.GenerateContentConfig(temperature=self.params["temperature"])
        resp = self.client().models.generate_content(model=self.model, contents=self._contents(request),
                                                     config=config)
        return _response_text(resp, self.model)

    def _classify(self, exc: Exception) -> Failure:
        errors = require_package("google.genai.errors", "vlm", "google-genai")
        if isinstance(exc, errors.APIError):
            headers = getattr(getattr(exc, "response", None), "headers", None)
            return status_failure(self.name, self.model, exc.code, exc.message or exc.status or str(exc),
                                  retry_after(headers))
        return transport_failure(self.name, exc) or Failure(
            False, VLMError(f"gemini: malformed response or client error: {type(exc).__name__}: {exc}"))


def _response_text(resp, model: str) -> str:  # noqa: ANN001 - GenerateContentResponse
    """Answer text, or an error saying why there is none (blocked, empty, cut off)."""
    cands = resp.candidates or []
    if not cands:
        block = getattr(getattr(resp, "prompt_feedback", None), "block_reason", None)
        raise VLMError(f"gemini model {model!r} returned no candidates" + (f" (blocked: {block})" if block else ""))
    parts = (cands[0].content.parts if cands[0].content is not None else None) or []
    text = "".join(p.text for p in parts if getattr(p, "text", None))
    if not text.strip():
        raise VLMError(f"gemini model {model!r} returned an empty answer (finish reason: {cands[0].finish_reason})")
    return text

