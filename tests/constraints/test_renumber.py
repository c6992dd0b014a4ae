"""renumber_program: a program moved to another numbering computes the same costs on the moved keypoints."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.constraints.bundled import bundled_program_text
from hybridgen.constraints.errors import ConstraintError
from hybridgen.constraints.program import parse_program
from hybridgen.constraints.renumber import renumber_program

MAPPING = {0: 0, 1: 4, 2: 9, 3: 5, 4: 10, 5: 11}  # what a square_d1 run resolved the named keys to


def test_renumbered_square_program_has_the_same_costs_on_the_moved_keypoints():
    text = bundled_program_text("square")
    old, new = parse_program(text), parse_program(renumber_program(text, MAPPING))
    assert [s.grasp_keypoint for s in new.stages] == [4, -1, -1]
    assert [s.release_keypoint for s in new.stages] == [-1, -1, 4]
    assert new.max_keypoint_index == 11 and "keypoints[1]" not in new.source_text
    rng = np.random.default_rng(0)
    kp_old = rng.normal(size=(20, 6, 3))
    kp_new = rng.normal(size=(20, 12, 3))  # the unmapped slots hold other points, which must not matter
    for i, j in MAPPING.items():
        kp_new[:, j] = kp_old[:, i]
    ee = kp_old[:, 0]
    grasp_old = lambda k: float(k == 1)  # noqa: E731 - "holding keypoint 1" in the old numbering
    grasp_new = lambda k: float(k == 4)  # noqa: E731 - the same point in the new one
    names = [c.name for c in old.constraints]
    assert names == [c.name for c in new.constraints]
    a = old.evaluate(names, ee, kp_old, grasp_cost=grasp_old)
    b = new.evaluate(names, ee, kp_new, grasp_cost=grasp_new)
    assert a.shape == (20, len(names)) and np.allclose(a, b, atol=1e-12)


def test_an_index_without_a_counterpart_is_an_error():
    with pytest.raises(ConstraintError, match="keypoint index 5 has no counterpart"):
        renumber_program(bundled_program_text("square"), {0: 0, 1: 1, 2: 2, 3: 3, 4: 4})
    with pytest.raises(ConstraintError, match="not a literal keypoint index"):
        renumber_program("grasp_keypoints = [k, -1]\n", {0: 0})
