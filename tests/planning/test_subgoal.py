"""Sub-goal constraints at a run's end: kept when met, moved by the shortest translation when not."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.constraints.program import parse_program
from hybridgen.errors import ConfigError
from hybridgen.planning import PlannerConfig
from hybridgen.planning.replan import program_subgoal_constraints
from hybridgen.planning.subgoal import keypoints_at, refine_goal, subgoal_cost


def _pose(p, rot_z: float = 0.0) -> np.ndarray:
    c, s = np.cos(rot_z), np.sin(rot_z)
    out = np.eye(4)
    out[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    out[:3, 3] = p
    return out


def _hand_at(i: int):
    def cost(ee, kp):
        return float(np.linalg.norm(ee - kp[i]))
    return cost


KP = np.array([[0.0, 0.0, 1.0], [0.1, 0.2, 0.9], [0.3, 0.0, 0.8]])


def test_a_met_subgoal_keeps_the_end_exactly():
    goal = _pose([0.11, 0.2, 0.9])
    res = refine_goal(goal, [_hand_at(1)], KP, [], goal, tol=0.02)
    assert res.shift == 0.0 and not res.refined and res.met(0.02)
    assert np.array_equal(res.goal, goal)
    assert res.cost_before == pytest.approx(0.01, abs=1e-12)


def test_a_missed_subgoal_moves_the_end_the_shortest_way_to_the_tolerance():
    goal = _pose([0.14, 0.2, 0.9], rot_z=0.7)
    res = refine_goal(goal, [_hand_at(1)], KP, [], np.eye(4), tol=0.02, max_shift=0.05)
    assert res.cost_before == pytest.approx(0.04, abs=1e-9)
    assert res.met(0.02) and res.cost_after == pytest.approx(0.02, abs=5e-4)
    assert res.shift == pytest.approx(0.02, abs=1e-3)  # 4 cm off, 2 cm allowed: a 2 cm move
    step = res.goal[:3, 3] - goal[:3, 3]
    assert np.allclose(step / np.linalg.norm(step), [-1, 0, 0], atol=0.02)  # straight toward the keypoint
    assert np.allclose(res.goal[:3, :3], goal[:3, :3])  # orientation kept (the source's grasp)


def test_the_move_is_capped_and_then_reports_the_subgoal_unmet():
    goal = _pose([0.2, 0.2, 0.9])
    res = refine_goal(goal, [_hand_at(1)], KP, [], np.eye(4), tol=0.02, max_shift=0.03)
    assert res.shift == pytest.approx(0.03, abs=1e-6)
    assert not res.met(0.02) and res.cost_after == pytest.approx(0.07, abs=1e-3)


def test_held_keypoints_ride_with_the_hand_to_the_new_end():
    hand = _pose([0.0, 0.0, 1.0], rot_z=0.3)
    held = KP.copy()
    held[2] = hand[:3, 3] + [0.0, 0.0, -0.05]  # a held object's point 5 cm below the hand
    moved = keypoints_at(_pose([0.5, 0.5, 1.0], rot_z=0.3), held, [2], hand, ee_index=0)
    assert np.allclose(moved[2], [0.5, 0.5, 0.95]) and np.allclose(moved[0], [0.5, 0.5, 1.0])
    assert np.array_equal(moved[1], held[1])  # a keypoint on another body stays

    def over(ee, kp):  # the held point 10 cm above keypoint 1 (a transport sub-goal)
        return float(np.linalg.norm(kp[2] - (kp[1] + [0, 0, 0.10])))

    goal = _pose([0.13, 0.2, 1.05], rot_z=0.3)  # held point at (0.13, 0.2, 1.00): 3 cm off
    res = refine_goal(goal, [over], held, [2], hand, tol=0.005, max_shift=0.05)
    assert res.cost_before == pytest.approx(0.03, abs=1e-9) and res.met(0.005)
    after = keypoints_at(res.goal, held, [2], hand, ee_index=0)
    assert np.linalg.norm(after[2] - [0.1, 0.2, 1.0]) <= 0.005 + 5e-4
    assert subgoal_cost([over], res.goal, held, [2], hand, 0) == pytest.approx(res.cost_after)


def test_program_subgoals_run_in_the_sandbox_and_see_the_grasp_helper():
    text = """
num_stages = 2

def stage1_subgoal_constraint1(end_effector, keypoints):
    \"\"\"hand at keypoint 2\"\"\"
    return np.linalg.norm(end_effector - keypoints[2])

def stage2_subgoal_constraint1(end_effector, keypoints):
    \"\"\"hand at keypoint 1, only while keypoint 2 is held\"\"\"
    return np.linalg.norm(end_effector - keypoints[1]) + get_grasping_cost_by_keypoint_idx(2)

grasp_keypoints = [2, -1]
release_keypoints = [-1, 2]
"""
    program = parse_program(text, origin="test")
    goal = _pose([0.14, 0.2, 0.9])
    held = program_subgoal_constraints(program.stages[1], [2])
    free = program_subgoal_constraints(program.stages[1], [])
    assert subgoal_cost(held, goal, KP, [], np.eye(4), 0) == pytest.approx(0.04, abs=1e-9)
    assert subgoal_cost(free, goal, KP, [], np.eye(4), 0) == pytest.approx(1.04, abs=1e-9)
    res = refine_goal(goal, held, KP, [], np.eye(4), tol=0.02, max_shift=0.05)
    assert res.met(0.02) and res.shift == pytest.approx(0.02, abs=1e-3)


def test_config_rejects_negative_subgoal_limits():
    with pytest.raises(ConfigError, match="subgoal_tol=-0.1"):
        PlannerConfig(subgoal_tol=-0.1)
    assert PlannerConfig().subgoal_ends and PlannerConfig().subgoal_max_shift == 0.03
