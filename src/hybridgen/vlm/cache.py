"""On-disk record of every VLM request and answer, keyed by what determines the answer.

Key = sha256 of backend, model, prompt, media hashes and request parameters. A rerun with
the same inputs is answered from disk (no request, no key needed), and the JSON entries
plus the saved media let anyone audit or replay exactly what a model was asked.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError

FORMAT = 1


def cache_key(backend: str, model: str, prompt: str, media_hashes: list[str], params: dict[str, Any]) -> str:
    """Stable hex key of one request."""
    blob = json.dumps({"format": FORMAT, "backend": backend, "model": model, "prompt": prompt,
                       "media": list(media_hashes), "params": params}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass(frozen=True)
class CacheEntry:
    key: str
    text: str
    record: dict


class VLMCache:
    """Directory of ``<key[:2]>/<key>.json`` entries and ``media/<sha256>.<ext>`` blobs."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--vlm-cache {self.root}: cannot create directory ({exc.strerror})") from None

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> CacheEntry | None:
        """The stored answer for ``key``, or None (a corrupt entry counts as a miss)."""
        p = self._path(key)
        try:
            record = json.loads(p.read_text())
            return CacheEntry(key, str(record["response"]), record)
        except (OSError, ValueError, KeyError):
            return None

    def put(self, key: str, record: dict, media: list[tuple[str, str, bytes]] = ()) -> Path:
        """Store one entry atomically; ``media`` = (sha256, extension, bytes) saved once each."""
        for sha, ext, data in media:
            mp = self.root / "media" / f"{sha}.{ext}"
            if not mp.exists():
                _atomic_write(mp, data)
        record = {**record, "key": key, "stored_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        p = self._path(key)
        _atomic_write(p, json.dumps(record, indent=1, sort_keys=True).encode())
        return p

    def __len__(self) -> int:
        return sum(1 for _ in self.root.glob("??/*.json"))


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
