"""Configs: bad values are refused with the field and value named; presets are what they say."""

from dataclasses import fields

import pytest

from hybridgen.config import ExecutionConfig, GenerationConfig
from hybridgen.errors import ConfigError
from hybridgen.config import RunConfig
from hybridgen.generation.pipeline import hybrid_generation


@pytest.mark.parametrize(
    "field, value",
    [("servo", -1.0), ("grt_place_weight", -0.5), ("max_grasp_drift", 0.0), ("max_grasp_rot", 0.0), ("catch_up", -1),
     ("grasp_consensus", -0.01)],
)
def test_bad_execution_values_name_the_field(field, value):
    kwargs = {"max_grasp_drift": 0.02} if field == "max_grasp_rot" else {}
    with pytest.raises(ConfigError, match=f"{field}={value}"):
        ExecutionConfig(**{**kwargs, field: value})


@pytest.mark.parametrize("field, value", [("num", 0), ("top_k", 0), ("action_noise", -0.1), ("max_attempts", 0),
                                          ("transform", "warp"), ("replan", "maybe")])
def test_bad_generation_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=f"{field}={value!r}" if isinstance(value, str) else f"{field}={value}"):
        GenerationConfig(**{field: value})


def test_paper_preset_adds_nothing_and_enhanced_turns_every_extra_on():
    paper, enhanced = ExecutionConfig.preset("paper"), ExecutionConfig.preset("enhanced")
    assert paper == ExecutionConfig()
    assert (paper.catch_up, paper.servo, paper.max_grasp_drift, paper.grt_place_weight, paper.grasp_consensus) == (0, 0.0, None, 0.0, None)
    assert (enhanced.catch_up, enhanced.servo, enhanced.max_grasp_drift, enhanced.grt_place_weight) == (60, 2.0, 0.02, 1.0)
    with pytest.raises(ConfigError, match="execution='fast'"):
        ExecutionConfig.preset("fast")
    assert enhanced.with_overrides(servo=0.0, catch_up=None).servo == 0.0
    with pytest.raises(ConfigError, match="servoo"):
        paper.with_overrides(servoo=1.0)


def test_defaults_are_mimicgen_and_hybridgen_changes_transform_selection_and_sources():
    base = GenerationConfig(task="square_d1")
    assert (base.transform, base.selection, base.select_src_per_subtask, base.execution) == (
        "object_centric", None, False, ExecutionConfig())  # selection None: the task's MimicGen setting
    hyb = hybrid_generation(base, "random")
    assert hyb.transform == "grasp_relative" and hyb.selection == "random" and hyb.select_src_per_subtask
    assert hyb.execution == ExecutionConfig() and hyb.task == "square_d1"  # the paper's execution unless asked
    enhanced = ExecutionConfig.preset("enhanced")
    assert hybrid_generation(base, "grt", enhanced).execution == enhanced
    # both methods of `hybridgen run` get the same execution by default: the papers' (nothing added)
    assert RunConfig(method="hybridgen").execution == RunConfig(method="mimicgen").execution == ExecutionConfig()
    assert {f.name for f in fields(ExecutionConfig)} >= {"catch_up", "servo", "max_grasp_drift", "grt_place_weight"}


def test_the_bundled_program_is_recognised_by_its_text_not_its_stored_origin():
    from hybridgen.constraints.bundled import bundled_program_text
    from hybridgen.constraints.program import parse_program
    from hybridgen.generation.pipeline import is_bundled

    text = bundled_program_text("square")
    assert is_bundled(parse_program(text, origin="vlm:someone"), "square")
    assert not is_bundled(parse_program(text, origin="offline:bundled"), "threading")
    edited = text.replace("0.01", "0.02", 1)
    assert edited != text and not is_bundled(parse_program(edited, origin="offline:bundled"), "square")
    assert not is_bundled(None, "square")


def test_mimicgen_selection_per_task_follows_its_core_configs():
    """MimicGen's generate_core_configs.py: nearest_neighbor_object for Square and Nut Assembly, random for the rest."""
    from hybridgen.generation.selection import STRATEGIES
    from hybridgen.tasks import all_tasks, get_task

    names = [t.name for t in all_tasks()]
    assert len(names) == 19 and all(get_task(n).mimicgen_selection in STRATEGIES for n in names)
    nearest = {n for n in names if get_task(n).mimicgen_selection == "nearest_object"}
    assert nearest == {"square_d0", "square_d1", "square_d2", "nut_assembly_d0"}
    assert {get_task(n).mimicgen_selection for n in set(names) - nearest} == {"random"}
    with pytest.raises(ConfigError, match="selection='closest'"):
        GenerationConfig(task="square_d1", selection="closest")
