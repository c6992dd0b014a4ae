"""Generation config: bad values are refused with the field and value named."""

import pytest

from hybridgen.config import GenerationConfig
from hybridgen.errors import ConfigError
from hybridgen.generation.pipeline import HYBRID_EXECUTION, hybrid_generation


@pytest.mark.parametrize(
    "field, value",
    [("servo", -1.0), ("grt_place_weight", -0.5), ("max_grasp_drift", 0.0), ("max_grasp_rot", 0.0), ("catch_up", -1)],
)
def test_bad_values_name_the_field(field, value):
    kwargs = {"max_grasp_drift": 0.02} if field == "max_grasp_rot" else {}
    with pytest.raises(ConfigError, match=f"{field}={value}"):
        GenerationConfig(**{**kwargs, field: value})


def test_defaults_are_mimicgen_and_hybridgen_turns_on_its_execution():
    base = GenerationConfig(task="square_d1")
    assert (base.transform, base.servo, base.max_grasp_drift, base.grt_place_weight, base.catch_up) == ("object_centric", 0.0, None, 0.0, 0)
    hyb = hybrid_generation(base, "random")
    assert hyb.transform == "grasp_relative" and hyb.selection == "random" and hyb.select_src_per_subtask
    assert all(getattr(hyb, k) == v for k, v in HYBRID_EXECUTION.items()) and hyb.task == "square_d1"
