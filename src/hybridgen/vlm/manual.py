"""Requests written to disk so a user without an API key can ask a model by hand.

The files hold exactly what a backend would send (the same prompt text, the same PNG / MP4
bytes, hashed as the cache hashes them); ``requests.json`` lists them with each video's
timing, which is what maps an answer's seconds back to demo steps.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import VLMError
from .backend import VLMRequest, media_record

INDEX = "requests.json"


@dataclass(frozen=True)
class WrittenRequest:
    """One request on disk: its name, purpose, prompt file and media records (file names relative to the folder)."""

    name: str
    purpose: str
    prompt: str
    media: tuple[dict, ...]

    def as_dict(self) -> dict:
        return {"name": self.name, "purpose": self.purpose, "prompt": self.prompt, "media": list(self.media)}


def write_request(request: VLMRequest, out_dir: str | Path, name: str) -> WrittenRequest:
    """``<name>.prompt.txt`` and ``<name>.media<i>.<png|mp4>`` in ``out_dir``, in the order they are sent."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        prompt = f"{name}.prompt.txt"
        (out / prompt).write_text(request.prompt, encoding="utf-8")
        media = []
        for i, m in enumerate(request.media):
            file = f"{name}.media{i}.{m.extension}"
            (out / file).write_bytes(m.encoded())
            media.append(media_record(m, file))
    except OSError as exc:
        raise VLMError(f"cannot write the prompt files to {out}: {exc.strerror}") from None
    return WrittenRequest(name, request.purpose, prompt, tuple(media))


def write_index(out_dir: str | Path, written: list[WrittenRequest], **extra: object) -> Path:
    """``requests.json``: every written request (and ``extra`` keys) for the user and for replay."""
    path = Path(out_dir) / INDEX
    path.write_text(json.dumps({**extra, "requests": [w.as_dict() for w in written]}, indent=1), encoding="utf-8")
    return path
