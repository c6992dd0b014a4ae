"""Build a backend from CLI-style options (``--vlm``, ``--model``, ``--vlm-cache``...)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from .backend import RetryPolicy, VLMBackend
from .cache import VLMCache

BACKENDS = ("offline", "gemini", "openai")


def make_backend(name: str = "offline", model: str | None = None, *, cache_dir: str | Path | None = None,
                 base_url: str | None = None, api_key: str | None = None, timeout_s: float = 120.0,
                 retries: int = 3, backoff_s: float = 1.0, **kwargs) -> VLMBackend:
    """A ready backend; keys are read only when a request is actually sent (cache hits need none)."""
    if name not in BACKENDS:
        raise ConfigError(f"--vlm {name!r}: expected one of {BACKENDS}")
    if model is not None and not model.strip():
        raise ConfigError("--model is empty")
    if timeout_s <= 0 or retries < 0 or backoff_s < 0:
        raise ConfigError(f"timeout_s={timeout_s}, retries={retries}, backoff_s={backoff_s}: expected "
                          "timeout > 0 and retries, backoff >= 0")
    retry = RetryPolicy(retries=retries, backoff_s=backoff_s, **({"sleep": kwargs.pop("sleep")} if "sleep" in kwargs
                                                                 else {}))
    cache = VLMCache(cache_dir) if cache_dir is not None else None
    common = dict(cache=cache, timeout_s=timeout_s, retry=retry)
    if name == "offline":
        from .offline import OfflineBackend

        return OfflineBackend(model, **common)
    if name == "gemini":
        from .gemini import GeminiBackend

        return GeminiBackend(model, api_key=api_key, base_url=base_url, **common, **kwargs)
    from .openai_backend import OpenAIBackend

    return OpenAIBackend(model, api_key=api_key, base_url=base_url, **common, **kwargs)
