"""CLI options are the config dataclasses: every field has a flag (or a stated reason not to), flags round-trip."""

import argparse

import pytest

from hybridgen import options
from hybridgen.cli import build_parser, main
from hybridgen.config import ExecutionConfig, GenerationConfig, PlannerConfig, RunConfig

# A field without a flag needs a reason here.
NO_FLAG: dict[str, str] = {}


def _sub(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


@pytest.mark.parametrize("command, cls", [("generate", GenerationConfig), ("generate", ExecutionConfig),
                                          ("run", RunConfig), ("run", ExecutionConfig), ("run", PlannerConfig)])
def test_every_config_field_has_a_flag(command, cls):
    prefix = "planner_" if cls is PlannerConfig else ""
    assert options.require_fields(cls, _sub(command), NO_FLAG, prefix) == []


def test_require_fields_reports_a_field_without_a_flag():
    bare = argparse.ArgumentParser()
    bare.add_argument("--task")
    missing = options.require_fields(ExecutionConfig, bare, NO_FLAG)
    assert "ExecutionConfig.servo" in missing and "ExecutionConfig.catch_up" in missing


def test_unset_flags_keep_the_dataclass_defaults():
    args = _sub("generate").parse_args(["--source", "s.hdf5", "--out", "o.hdf5", "--task", "square_d1"])
    assert options.build(GenerationConfig, args) == GenerationConfig(task="square_d1")
    run = options.build(RunConfig, _sub("run").parse_args(["--out", "x"]))
    assert run == RunConfig(out="x") and run.execution == ExecutionConfig()


def test_flags_reach_their_fields_with_their_types():
    argv = ["--source", "s", "--out", "o", "--task", "square_d2", "--selection", "grt", "--top-k", "5",
            "--max-attempts", "7", "--select-src-per-subtask", "--transform", "grasp_relative",
            "--execution", "enhanced", "--servo", "0", "--max-grasp-drift", "none"]
    cfg = options.build(GenerationConfig, _sub("generate").parse_args(argv))
    assert (cfg.task, cfg.selection, cfg.top_k, cfg.max_attempts, cfg.select_src_per_subtask) == ("square_d2", "grt", 5, 7, True)
    enhanced = ExecutionConfig.preset("enhanced")
    # the preset, with each given field overriding it; "none" is a value, not "unset"
    assert cfg.execution.catch_up == enhanced.catch_up and cfg.execution.servo == 0.0
    run = options.build(RunConfig, _sub("run").parse_args(["--out", "d", "--catch-up", "9", "--planner-w-path", "5"]))
    assert run.execution == ExecutionConfig(catch_up=9) and run.planner == PlannerConfig(w_path=5.0)


def test_a_bad_value_is_an_error_naming_the_field(capsys):
    assert main(["run", "--out", "d", "--servo", "-1"]) == 2
    assert "servo=-1.0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--source", "s", "--out", "o", "--task", "t", "--selection", "nearest_banana"])
    with pytest.raises(SystemExit):
        main(["generate", "--source", "s", "--out", "o"])  # --task is required
