"""Eased timing of planned paths: from rest, at most full speed, back to rest on the goal."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import ConfigError
from hybridgen.planning import PathPlanner, PlannerConfig
from hybridgen.planning.path import eased_progress, resample_control_rate

from planning_helpers import pose


@pytest.mark.parametrize("total,ease", [(30.6, 0.1), (3.0, 0.1), (0.4, 0.1), (50.0, 0.25), (12.0, 1.0)])
def test_eased_speed_starts_and_ends_slow_and_changes_by_at_most_ease(total, ease):
    p = eased_progress(total, ease)
    v = np.diff(np.concatenate([[0.0], p]))
    assert p[-1] == pytest.approx(total, abs=1e-12) and np.all(v > 0)
    assert v.max() <= 1.0 + 1e-12 and v[0] <= ease + 1e-12
    assert np.abs(np.diff(v)).max() <= ease + 1e-9  # bounded acceleration, braking included
    assert v[-1] <= max(ease, np.sqrt(2 * ease * v[-1])) + 1e-9  # arrives slowly


def test_no_ease_is_the_constant_profile_and_ease_costs_about_one_over_ease_steps():
    assert np.array_equal(eased_progress(30.0, 0.0), np.linspace(0.0, 30.0, 31)[1:])
    extra = len(eased_progress(40.0, 0.1)) - 40
    assert 8 <= extra <= 12  # ~1/ease steps spent speeding up and slowing down
    with pytest.raises(ConfigError, match="ease=1.5"):
        PlannerConfig(ease=1.5)


def test_an_eased_plan_keeps_its_path_and_only_retimes_it(box_scene):
    start, goal = pose(0.5, -0.25, 0.55), pose(0.5, 0.25, 0.55)
    fast = PathPlanner().plan(start, goal, box_scene)
    slow = PathPlanner(PlannerConfig(ease=0.1)).plan(start, goal, box_scene)
    assert fast.success and slow.success
    np.testing.assert_allclose(slow.poses[-1], goal, atol=1e-9)
    steps = np.linalg.norm(np.diff(np.concatenate([start[None], slow.poses])[:, :3, 3], axis=0), axis=1)
    assert steps[0] < 0.0015 and steps[-1] < 0.0035 and steps.max() <= 0.0102  # 10 % of 1 cm/step at the ends
    assert len(slow.poses) > len(fast.poses)
    np.testing.assert_allclose(slow.poses[:, 1, 3], slow.poses[:, 1, 3].clip(-0.25, 0.25))
    np.testing.assert_allclose(slow.poses[:, 2, 3], 0.55)  # the same straight line, retimed


def test_resampling_without_ease_is_unchanged():
    pos = np.array([[0.0, 0, 0], [0.1, 0.05, 0], [0.3, 0, 0.02]])
    rots = np.repeat(np.eye(3)[None], 3, axis=0)
    a, ta = resample_control_rate(pos, rots, 0.01, 0.05)
    b, tb = resample_control_rate(pos, rots, 0.01, 0.05, ease=0.0)
    assert np.array_equal(a, b) and np.array_equal(ta, tb)
    c, _ = resample_control_rate(pos, rots, 0.01, 0.05, ease=0.1)
    np.testing.assert_allclose(c[-1], a[-1], atol=1e-12)
