"""The VLM backend interface: one request in, one answer text out, cached and retried.

Backends differ only in how they send a request and how they read their client's errors;
caching, retries with exponential backoff on rate limits / 5xx / dropped connections, and
the audit record live here once.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable, Union

from ..errors import HybridGenError, VLMError
from .cache import VLMCache, cache_key
from .media import Image, Video, VideoClip

Media = Union[Image, Video]
PURPOSES = ("video_analysis", "constraints")
MAX_BACKOFF_S = 60.0


@dataclass(frozen=True)
class VLMRequest:
    """What to ask: the prompt text and media (sent in this order), and why."""

    purpose: str
    prompt: str
    media: tuple[Media, ...] = ()
    task: str | None = None  # task name; the offline backend picks its bundled answer by it

    def __post_init__(self) -> None:
        if self.purpose not in PURPOSES:
            raise VLMError(f"request purpose {self.purpose!r}: expected one of {PURPOSES}")


@dataclass(frozen=True)
class VLMResponse:
    text: str
    backend: str
    model: str
    cached: bool = False
    key: str | None = None
    attempts: int = 0
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class Failure:
    """A backend's reading of one exception: retry it or raise ``error``."""

    retryable: bool
    error: VLMError
    retry_after_s: float | None = None


@dataclass
class RetryPolicy:
    retries: int = 3
    backoff_s: float = 1.0
    sleep: Callable[[float], None] = field(default=time.sleep, repr=False)

    def delay(self, attempt: int, retry_after_s: float | None) -> float:
        base = self.backoff_s * (2 ** attempt)
        return min(MAX_BACKOFF_S, max(base, retry_after_s or 0.0))


class VLMBackend(ABC):
    """Base of every backend; subclasses implement ``_send`` and ``_classify``."""

    name = "base"

    def __init__(self, model: str, *, cache: VLMCache | None = None, timeout_s: float = 120.0,
                 retry: RetryPolicy | None = None, params: dict | None = None):
        self.model = model
        self.cache = cache
        self.timeout_s = timeout_s
        self.retry = retry or RetryPolicy()
        self.params = dict(params or {})

    @property
    def offline(self) -> bool:
        return False

    def ask(self, request: VLMRequest) -> VLMResponse:
        """The answer to ``request``: from the cache when recorded, else from the service."""
        key = cache_key(self.name, self.model, request.prompt, [m.sha256 for m in request.media],
                        self.cache_params())
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None:
                return VLMResponse(hit.text, self.name, self.model, cached=True, key=key)
        t0 = time.perf_counter()
        text, attempts = self._send_with_retries(request)
        elapsed = time.perf_counter() - t0
        if self.cache is not None:
            self.cache.put(key, self._record(request, text, attempts, elapsed),
                           [(m.sha256, m.extension, m.encoded()) for m in request.media])
        return VLMResponse(text, self.name, self.model, key=key, attempts=attempts, elapsed_s=elapsed)

    def cache_params(self) -> dict:
        """Request parameters that change the answer (part of the cache key)."""
        return dict(self.params)

    def _record(self, request: VLMRequest, text: str, attempts: int, elapsed: float) -> dict:
        media = [media_record(m, f"media/{m.sha256}.{m.extension}") for m in request.media]
        return {"backend": self.name, "model": self.model, "purpose": request.purpose, "task": request.task,
                "prompt": request.prompt, "media": media, "params": self.cache_params(), "response": text,
                "attempts": attempts, "elapsed_s": round(elapsed, 3)}

    def _send_with_retries(self, request: VLMRequest) -> tuple[str, int]:
        attempt = 0
        while True:
            attempt += 1
            try:
                text = self._send(request)
            except HybridGenError:  # our own errors (missing key, oversized media) are final
                raise
            except Exception as exc:  # client errors are classified by the backend
                failure = self._classify(exc)
                if not failure.retryable or attempt > self.retry.retries:
                    suffix = f" (after {attempt} attempts)" if attempt > 1 else ""
                    raise VLMError(f"{failure.error}{suffix}") from exc
                self.retry.sleep(self.retry.delay(attempt - 1, failure.retry_after_s))
                continue
            if not text or not text.strip():
                raise VLMError(f"{self.name} model {self.model!r} returned an empty answer")
            return text, attempt

    @abstractmethod
    def _send(self, request: VLMRequest) -> str:
        """Send one request; return the answer text (raise the client's own errors)."""

    @abstractmethod
    def _classify(self, exc: Exception) -> Failure:
        """Map a client exception to retry-or-raise."""


def media_record(m: Media, file: str) -> dict:
    """How one image or video of a request is described in the cache and in written prompts."""
    timing = ({"fps": m.fps, "frames": m.num_frames, "factor": m.factor, "duration_s": m.duration} if isinstance(m, Video)
              else {"shape": list(m.rgb.shape)})
    clip = {"caption": m.caption, "start_s": m.start_s} if isinstance(m, VideoClip) else {}
    return {"kind": type(m).__name__.lower(), "sha256": m.sha256, "file": file, **timing, **clip}


def status_failure(backend: str, model: str, status: int | None, message: str,
                   retry_after_s: float | None = None) -> Failure:
    """Shared HTTP-status reading: 429/5xx retry; 404 unknown model; 401/403 bad key."""
    if status == 429 or (status is not None and status >= 500):
        return Failure(True, VLMError(f"{backend}: HTTP {status}: {message}"), retry_after_s)
    if status == 404:
        return Failure(False, VLMError(f"{backend}: unknown model {model!r} (HTTP 404: {message})"))
    if status in (401, 403):
        return Failure(False, VLMError(f"{backend}: the API key was refused (HTTP {status}: {message})"))
    return Failure(False, VLMError(f"{backend}: request failed (HTTP {status}: {message})"))


def transport_failure(backend: str, exc: Exception) -> Failure | None:
    """Dropped connections and timeouts are worth retrying; None if ``exc`` is neither."""
    names = {c.__name__ for c in type(exc).__mro__}
    if names & {"TransportError", "APIConnectionError", "APITimeoutError", "TimeoutError", "ConnectionError"}:
        return Failure(True, VLMError(f"{backend}: connection failed: {type(exc).__name__}: {exc}"))
    return None


def retry_after(headers) -> float | None:  # noqa: ANN001 - any mapping of response headers
    """Seconds from a Retry-After header, if present and numeric."""
    try:
        value = headers.get("retry-after") if headers is not None else None
        return float(value) if value is not None else None
    except (TypeError, ValueError):
        return None
