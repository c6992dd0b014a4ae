"""A local HTTP server speaking canned JSON, for testing API clients without a network."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest


@dataclass
class Reply:
    status: int = 200
    body: object = None  # dict -> JSON; str/bytes -> sent raw
    headers: dict = field(default_factory=dict)


@dataclass
class Seen:
    method: str
    path: str
    headers: dict
    body: bytes

    def json(self) -> dict:
        return json.loads(self.body)


class FakeServer:
    """Answers each POST with the next queued Reply (the last one repeats) and records it."""

    def __init__(self) -> None:
        self.replies: list[Reply] = []
        self.seen: list[Seen] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 - http.server API
                body = self.rfile.read(int(self.headers.get("content-length", 0)))
                fake.seen.append(Seen("POST", self.path, {k.lower(): v for k, v in self.headers.items()}, body))
                reply = fake.replies.pop(0) if len(fake.replies) > 1 else fake.replies[0]
                data = reply.body if isinstance(reply.body, bytes) else (
                    reply.body.encode() if isinstance(reply.body, str) else json.dumps(reply.body).encode())
                self.send_response(reply.status)
                self.send_header("content-type", "application/json")
                self.send_header("content-length", str(len(data)))
                for k, v in reply.headers.items():
                    self.send_header(k, v)
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}"

    def queue(self, *replies: Reply) -> None:
        self.replies = list(replies)

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def server():
    s = FakeServer()
    yield s
    s.close()


@pytest.fixture
def no_keys(monkeypatch):
    for var in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY", "OPENAI_BASE_URL"):
        monkeypatch.delenv(var, raising=False)


class Sleeps(list):
    def __call__(self, seconds: float) -> None:
        self.append(seconds)


@pytest.fixture
def sleeps() -> Sleeps:
    return Sleeps()


def _expose_segmentation_synth() -> None:
    """Let VLM tests reuse the synthetic Square demo of tests/segmentation (no package import games)."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "segmentation" / "synth.py"
    spec = importlib.util.spec_from_file_location("segmentation_synth", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("segmentation_synth", module)
    spec.loader.exec_module(module)


_expose_segmentation_synth()


@dataclass
class Frame:
    rgb: np.ndarray


class GreyEnv:
    """A stand-in simulator: each stored state (its step index) renders as a grey level."""

    def set_state(self, state) -> None:  # noqa: ANN001
        self.level = int(state.flat[0]) % 256

    def render(self, camera: str = "agentview", height: int = 84, width: int = 84, **_) -> Frame:
        return Frame(np.full((height, width, 3), self.level, np.uint8))
