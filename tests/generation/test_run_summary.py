"""`hybridgen run` says what happened even when it fails, and every model-calling command takes the same VLM flags."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from hybridgen import options
from hybridgen.cli import build_parser, main
from hybridgen.config import RunConfig
from hybridgen.errors import ConfigError, GenerationError, VLMError
from hybridgen.generation import generate as gen_mod
from hybridgen.generation import pipeline
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.generate import GenStats, _attempt
from hybridgen.generation.replan import ReplanContext
from hybridgen.vlm.registry import make_backend


def _sub(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def test_run_and_analyze_take_vlm_base_url_and_model():
    run = options.build(RunConfig, _sub("run").parse_args(["--out", "d", "--vlm", "openai", "--vlm-base-url",
                                                           "http://127.0.0.1:9/v1", "--vlm-model", "m"]))
    assert (run.vlm_base_url, run.vlm_model) == ("http://127.0.0.1:9/v1", "m")
    a = _sub("analyze").parse_args(["s.hdf5", "--task", "square_d0", "--vlm-base-url", "http://x/v1", "--vlm-model", "m"])
    assert (a.base_url, a.model) == ("http://x/v1", "m")
    old = _sub("analyze").parse_args(["s.hdf5", "--task", "square_d0", "--base-url", "u", "--model", "n"])
    assert (old.base_url, old.model) == ("u", "n")  # the old spellings still work


def test_the_openai_key_error_names_a_flag_that_exists(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    with pytest.raises(ConfigError) as err:
        make_backend("openai", "m").api_key()
    flags = {s for a in _sub("run")._actions for s in a.option_strings}
    assert "--vlm-base-url" in str(err.value) and "--vlm-base-url" in flags


class _Ctx:
    """A ReplanContext stand-in whose planner fails once per attempt."""

    def __init__(self) -> None:
        self.calls = self.failures = 0
        self.reasons: dict[str, int] = {}

    def snapshot(self) -> tuple[int, int, float]:
        return self.calls, self.failures, 0.0


def test_planner_failure_reasons_are_counted_per_attempt_and_saved(monkeypatch):
    ctx = _Ctx()

    def fake_attempt(env, sources, cfg, seed, cameras, c):  # noqa: ANN001
        c.calls, c.failures = c.calls + 2, c.failures + 1
        c.reasons["goal pose unreachable"] = c.reasons.get("goal pose unreachable", 0) + 1
        return None

    monkeypatch.setattr(gen_mod, "run_attempt", fake_attempt)
    cfg = GenerationConfig(task="square_d0")
    outs = [_attempt(None, [], cfg, i, (), ctx) for i in range(3)]
    assert [o.planner_reasons for o in outs] == [{"goal pose unreachable": 1}] * 3
    stats = GenStats("square_d0", "grt")
    for o in outs:
        gen_mod._account_record(stats, gen_mod._record(o, 0.0))  # what a run logs and a resume re-reads
    assert stats.planner_failure_reasons == {"goal pose unreachable": 3}
    assert stats.as_dict()["planner_failure_reasons"] == {"goal pose unreachable": 3}


def test_a_failed_stage_one_still_writes_run_json(tmp_path, monkeypatch, capsys):
    failed = GenStats("square_d0", "grt", attempts=4, failure_reasons={"subtask 0 (square_nut:grasp) signal never fired": 4},
                      planner_calls=8, planner_failures=2, planner_failure_reasons={"goal pose unreachable": 2})
    monkeypatch.setattr(pipeline, "prepare_sources", lambda cfg, d: Path(d) / "source.hdf5")
    monkeypatch.setattr(pipeline, "analyze_run_sources", lambda cfg, src, image=None: None)
    monkeypatch.setattr(pipeline, "analysis_needed", lambda cfg, src: True)
    monkeypatch.setattr(pipeline, "keypoint_scene", lambda cfg, d, src: SimpleNamespace(image=None))
    monkeypatch.setattr(pipeline, "keypoint_context", lambda cfg, d, src: ReplanContext(None, []))
    monkeypatch.setattr(pipeline, "load_sources", lambda src: [])
    monkeypatch.setattr(pipeline, "_stage", lambda *a, **k: failed)
    out = tmp_path / "run"
    with pytest.raises(GenerationError, match="signal never fired.*goal pose unreachable"):
        pipeline.run_pipeline(RunConfig(out=str(out), stage1=1, num=1))
    summary = json.loads((out / "run.json").read_text())
    assert summary["stage1"]["planner_failure_reasons"] == {"goal pose unreachable": 2}
    assert summary["error"].startswith("GenerationError: stage 1 produced no successful demos")
    assert "stage2" not in summary

    def no_answer(cfg, src, image=None):  # noqa: ANN001
        raise VLMError("openai: connection failed")

    monkeypatch.setattr(pipeline, "analyze_run_sources", no_answer)
    assert main(["run", "--out", str(tmp_path / "run2"), "--stage1", "1", "--num", "1"]) == 2
    assert "connection failed" in capsys.readouterr().err
    assert json.loads((tmp_path / "run2" / "run.json").read_text())["error"] == "VLMError: openai: connection failed"
