"""Gemini and OpenAI backends against a local server speaking each API's wire format."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from hybridgen.errors import ConfigError, VLMError
from hybridgen.vlm import Image, VLMRequest, Video, analyze_video, make_backend, propose_constraints

from .conftest import Reply

pytest.importorskip("google.genai")
pytest.importorskip("openai")

MODEL = "gemini-test-model"


def gemini_ok(text: str) -> Reply:
    return Reply(200, {"candidates": [{"content": {"role": "model", "parts": [{"text": text}]},
                                       "finishReason": "STOP"}], "usageMetadata": {"promptTokenCount": 5}})


def gemini_err(code: int, status: str, headers: dict | None = None) -> Reply:
    return Reply(code, {"error": {"code": code, "message": f"canned {status}", "status": status}}, headers or {})


def openai_ok(text: str | None) -> Reply:
    return Reply(200, {"id": "c1", "object": "chat.completion", "created": 1, "model": "m",
                       "choices": [{"index": 0, "message": {"role": "assistant", "content": text},
                                    "finish_reason": "stop"}]})


def openai_err(code: int, message: str, headers: dict | None = None) -> Reply:
    return Reply(code, {"error": {"message": message, "type": "error", "code": None}}, headers or {})


def media() -> tuple[Image, Video]:
    rng = np.random.default_rng(0)
    img = Image(rng.integers(0, 255, (8, 8, 3), dtype=np.uint8))
    vid = Video(rng.integers(0, 255, (6, 16, 16, 3), dtype=np.uint8), fps=2.0)
    return img, vid


def gemini(server, sleeps, **kw):
    return make_backend("gemini", MODEL, base_url=server.url, api_key=kw.pop("api_key", "test-key"),
                        sleep=sleeps, timeout_s=10, **kw)


def openai_backend(server, sleeps, **kw):
    return make_backend("openai", kw.pop("model", "test-vlm"), base_url=server.url + "/v1",
                        api_key=kw.pop("api_key", "sk-test"), sleep=sleeps, timeout_s=10, **kw)


# ----------------------------------------------------------------------------- gemini
def test_gemini_request_shape_and_answer(server, sleeps) -> None:
    server.queue(gemini_ok("hello"))
    img, vid = media()
    resp = gemini(server, sleeps).ask(VLMRequest("constraints", "PROMPT TEXT", (img, vid), "square_d0"))
    assert resp.text == "hello" and resp.attempts == 1 and not resp.cached
    (req,) = server.seen
    assert req.path.endswith(f"/models/{MODEL}:generateContent")
    assert req.headers["x-goog-api-key"] == "test-key"
    body = req.json()
    parts = body["contents"][0]["parts"]
    assert body["contents"][0]["role"] == "user" and parts[0] == {"text": "PROMPT TEXT"}
    assert parts[1]["inlineData"]["mime_type"] == "image/png"
    assert base64.urlsafe_b64decode(parts[1]["inlineData"]["data"])[:8] == b"\x89PNG\r\n\x1a\n"
    assert parts[2]["inlineData"]["mime_type"] == "video/mp4"
    assert b"ftyp" in base64.urlsafe_b64decode(parts[2]["inlineData"]["data"])[:16]
    assert body["generationConfig"]["temperature"] == 0.0


def test_gemini_retries_rate_limit_with_backoff_and_retry_after(server, sleeps) -> None:
    server.queue(gemini_err(429, "RESOURCE_EXHAUSTED"), gemini_err(503, "UNAVAILABLE", {"Retry-After": "7"}),
                 gemini_ok("fine"))
    resp = gemini(server, sleeps, backoff_s=0.5).ask(VLMRequest("constraints", "p"))
    assert resp.text == "fine" and resp.attempts == 3
    assert len(server.seen) == 3
    assert sleeps == [0.5, 7.0]  # 0.5 * 2**0, then the server's Retry-After


def test_gemini_gives_up_after_retries(server, sleeps) -> None:
    server.queue(gemini_err(500, "INTERNAL"))
    with pytest.raises(VLMError, match=r"HTTP 500.*after 3 attempts"):
        gemini(server, sleeps, retries=2, backoff_s=1.0).ask(VLMRequest("constraints", "p"))
    assert len(server.seen) == 3 and sleeps == [1.0, 2.0]


def test_gemini_unknown_model_is_not_retried(server, sleeps) -> None:
    server.queue(gemini_err(404, "NOT_FOUND"))
    with pytest.raises(VLMError, match=f"unknown model '{MODEL}'"):
        gemini(server, sleeps).ask(VLMRequest("constraints", "p"))
    assert len(server.seen) == 1 and sleeps == []


@pytest.mark.parametrize("reply,match", [
    (Reply(200, {"candidates": []}), "no candidates"),
    (Reply(200, {"candidates": [], "promptFeedback": {"blockReason": "SAFETY"}}), "blocked"),
    (Reply(200, {"candidates": [{"content": {"role": "model", "parts": [{"text": "  "}]},
                                 "finishReason": "MAX_TOKENS"}]}), "empty answer.*MAX_TOKENS"),
    (Reply(200, "this is not json"), "malformed"),
    (gemini_err(403, "PERMISSION_DENIED"), "API key was refused"),
])
def test_gemini_bad_answers_give_clear_errors(server, sleeps, reply, match) -> None:
    server.queue(reply)
    with pytest.raises(VLMError, match=match):
        gemini(server, sleeps).ask(VLMRequest("constraints", "p"))
    assert sleeps == []


def test_gemini_missing_key(server, sleeps, no_keys) -> None:
    server.queue(gemini_ok("x"))
    backend = make_backend("gemini", MODEL, base_url=server.url)
    with pytest.raises(ConfigError, match="GEMINI_API_KEY"):
        backend.ask(VLMRequest("constraints", "p"))
    assert server.seen == []


def test_gemini_key_from_env(server, sleeps, no_keys, monkeypatch) -> None:
    monkeypatch.setenv("GOOGLE_API_KEY", "env-key")
    server.queue(gemini_ok("x"))
    make_backend("gemini", MODEL, base_url=server.url).ask(VLMRequest("constraints", "p"))
    assert server.seen[0].headers["x-goog-api-key"] == "env-key"


def test_cache_hit_makes_no_request_and_needs_no_key(server, sleeps, no_keys, tmp_path) -> None:
    server.queue(gemini_ok("cached answer"))
    img, vid = media()
    req = VLMRequest("constraints", "p", (img, vid), "square_d0")
    first = gemini(server, sleeps, cache_dir=tmp_path).ask(req)
    assert not first.cached and len(server.seen) == 1
    again = make_backend("gemini", MODEL, base_url=server.url, cache_dir=tmp_path).ask(req)  # no key at all
    assert again.cached and again.text == "cached answer" and again.key == first.key
    assert len(server.seen) == 1
    entry = json.loads(next(tmp_path.glob("??/*.json")).read_text())
    assert entry["prompt"] == "p" and entry["response"] == "cached answer" and entry["model"] == MODEL
    assert [m["kind"] for m in entry["media"]] == ["image", "video"]
    assert (tmp_path / entry["media"][1]["file"]).read_bytes()[4:8] == b"ftyp"
    # a different prompt, model or media is a different key
    server.queue(gemini_ok("other"))
    assert gemini(server, sleeps, cache_dir=tmp_path).ask(VLMRequest("constraints", "q", (img, vid))).text == "other"
    assert len(server.seen) == 2


def test_gemini_video_analysis_end_to_end(server, sleeps) -> None:
    frames = np.zeros((30, 16, 16, 3), dtype=np.uint8)  # 30 steps at 20 Hz -> 300 frames, 15 s after 10x
    server.queue(gemini_ok('Sure! The precise part is:\n```json\n[{"start": 5, "end": 10}]\n```\nHope it helps.'))
    result = analyze_video(gemini(server, sleeps), Video(frames, fps=20.0), num_steps=30)
    assert result.video_duration_s == pytest.approx(15.0)
    assert result.seconds == [(5, 10)] and result.steps == [(10, 20)]
    parts = server.seen[0].json()["contents"][0]["parts"]
    assert "Video Analysis:" in parts[0]["text"] and parts[1]["inlineData"]["mime_type"] == "video/mp4"


def test_gemini_interval_outside_video_quotes_answer(server, sleeps) -> None:
    server.queue(gemini_ok('[{"start": 12, "end": 40}]'))
    with pytest.raises(VLMError, match=r'outside the video.*\[\{\\"start\\": 12'):
        analyze_video(gemini(server, sleeps), Video(np.zeros((30, 8, 8, 3), np.uint8), fps=20.0), num_steps=30)


# ----------------------------------------------------------------------------- openai
def test_openai_request_shape_with_timestamped_frames(server, sleeps) -> None:
    server.queue(openai_ok("answer"))
    img, vid = media()
    resp = openai_backend(server, sleeps, max_frames=4).ask(VLMRequest("constraints", "PROMPT", (img, vid)))
    assert resp.text == "answer"
    (req,) = server.seen
    assert req.path == "/v1/chat/completions" and req.headers["authorization"] == "Bearer sk-test"
    body = req.json()
    assert body["model"] == "test-vlm" and body["temperature"] == 0.0
    content = body["messages"][0]["content"]
    assert body["messages"][0]["role"] == "user" and content[0] == {"type": "text", "text": "PROMPT"}
    assert content[1]["image_url"]["url"].startswith("data:image/png;base64,")
    stamps = [c["text"] for c in content if c["type"] == "text" and c["text"].startswith("t = ")]
    assert stamps == ["t = 0.0 s", "t = 1.0 s", "t = 1.5 s", "t = 2.5 s"]  # frames 0, 2, 3, 5 of 6 at 2 fps
    assert sum(c["type"] == "image_url" for c in content) == 5


def test_openai_retries_then_succeeds(server, sleeps) -> None:
    server.queue(openai_err(429, "slow down", {"retry-after": "2"}), openai_err(502, "bad gateway"), openai_ok("ok"))
    assert openai_backend(server, sleeps, backoff_s=0.25).ask(VLMRequest("constraints", "p")).text == "ok"
    assert len(server.seen) == 3 and sleeps == [2.0, 0.5]


@pytest.mark.parametrize("reply,match,calls", [
    (openai_err(404, "The model `test-vlm` does not exist"), "unknown model 'test-vlm'", 1),
    (openai_err(401, "invalid api key"), "API key was refused", 1),
    (openai_err(400, "bad image"), "HTTP 400: bad image", 1),
    (openai_ok(None), "empty answer", 1),
    (Reply(200, {"id": "c1", "object": "chat.completion", "created": 1, "model": "m", "choices": []}),
     "no choices", 1),
    (openai_err(503, "overloaded"), r"HTTP 503.*after 2 attempts", 2),
])
def test_openai_errors(server, sleeps, reply, match, calls) -> None:
    server.queue(reply)
    with pytest.raises(VLMError, match=match):
        openai_backend(server, sleeps, retries=1).ask(VLMRequest("constraints", "p"))
    assert len(server.seen) == calls


def test_openai_key_rules(server, sleeps, no_keys) -> None:
    with pytest.raises(ConfigError, match="OPENAI_API_KEY"):
        make_backend("openai", "m").ask(VLMRequest("constraints", "p"))
    server.queue(openai_ok("local"))
    local = make_backend("openai", "m", base_url=server.url + "/v1")  # vLLM / Ollama style: no key
    assert local.ask(VLMRequest("constraints", "p")).text == "local"
    assert server.seen[0].headers["authorization"] == "Bearer EMPTY"


def test_openai_constraint_program_checked(server, sleeps) -> None:
    from hybridgen.constraints import bundled_program_text

    server.queue(openai_ok("Plan:\n```python\n" + bundled_program_text("square") + "```"))
    prop = propose_constraints(openai_backend(server, sleeps), "square_d0", "place the nut on the peg")
    assert prop.program.num_stages == 3 and prop.program.origin == "openai:test-vlm"
    assert 'Query Task: "place the nut on the peg"' in server.seen[0].json()["messages"][0]["content"][0]["text"]
    server.queue(openai_ok("```python\nimport os\n```"))
    with pytest.raises(VLMError, match=r"(?s)rejected.*module-statement.*answer: \"```python\\nimport os"):
        propose_constraints(openai_backend(server, sleeps), "square_d0", "x")


# ----------------------------------------------------------------------------- offline / registry
def test_offline_backend_bundled_answer_and_refusals() -> None:
    backend = make_backend()
    assert backend.offline and backend.model == "bundled"
    prop = propose_constraints(backend, "square_d1", "pick up the square nut and place it onto the square peg")
    assert prop.program.grasp_keypoints == (1, -1, -1) and prop.program.origin == "offline:bundled"
    assert propose_constraints(backend, "threading_d0", "x").program.num_stages == 3  # every family has one
    with pytest.raises(VLMError, match="no bundled constraint program"):
        propose_constraints(backend, "no_such_family_d0", "x")
    with pytest.raises(VLMError, match="physics"):
        backend.ask(VLMRequest("video_analysis", "p", (), "square_d0"))
    with pytest.raises(ConfigError, match="one model"):
        make_backend("offline", "gpt-4o")
    with pytest.raises(ConfigError, match="expected one of"):
        make_backend("claude")
