"""Planner behaviour on small raw-MuJoCo scenes (no robosuite): obstacle, path constraint, reach, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.errors import ConfigError, PlanningError
from hybridgen.planning import PathPlanner, PlannerConfig
from hybridgen.planning import PathProblem
from hybridgen.planning.planner import fine_clearance
from hybridgen.planning.kinematics import PandaIK

from planning_helpers import pose

START, GOAL = pose(0.5, -0.25, 0.35), pose(0.5, 0.25, 0.35)


def stage1_path_constraint1(end_effector, keypoints):
    """ReKep format: the held rod (keypoints 0 -> 1) stays vertical; cost = sine of its tilt."""
    vec = keypoints[1] - keypoints[0]
    return np.linalg.norm(np.cross(vec / np.linalg.norm(vec), np.array([0.0, 0.0, 1.0])))


def _straight(n: int = 50) -> np.ndarray:
    return np.stack([START] + list(G.interpolate_poses(START, GOAL, n)) + [GOAL])


def test_box_obstacle_is_avoided_with_clearance(box_scene):
    straight = fine_clearance(box_scene, _straight(), 0.005)
    assert straight.min() < -0.03  # the straight line goes through the box
    res = PathPlanner().plan(START, GOAL, box_scene)
    assert res.success, res.reason
    assert res.min_clearance >= 0.01
    assert res.goal_error[0] <= 0.005 and res.goal_error[1] <= np.radians(3)
    assert np.allclose(res.poses[-1], GOAL)
    steps = np.linalg.norm(np.diff(res.poses[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= PlannerConfig().step_pos * 1.1  # control-rate targets
    assert res.costs["J_c"] == 0.0 and res.costs["J_l"] > 0.5
    assert res.solve_time_s < 2.0


@pytest.mark.parametrize("solver", ["slsqp", "lbfgsb"])
def test_both_solvers_clear_the_box(box_scene, solver):
    res = PathPlanner(PlannerConfig(solver=solver)).plan(START, GOAL, box_scene)
    assert res.success, res.reason
    assert res.min_clearance >= 0.01


def test_vertical_axis_constraint_holds_at_every_sample(rod_scene):
    goal = pose(0.5, 0.25, 0.35, yaw=np.pi / 2)
    kp = np.array([[0.5, -0.25, 0.39], [0.5, -0.25, 0.31], [0.7, 0.0, 0.0]])  # rod ends (held) + a table point
    res = PathPlanner(PlannerConfig(num_random_starts=6)).plan(
        START, goal, rod_scene, constraints=[stage1_path_constraint1], keypoints=kp, held_keypoints=[0, 1], seed=1
    )
    assert res.success, res.reason
    assert res.min_clearance >= 0.01
    rel = (kp[:2] - START[:3, 3]) @ START[:3, :3]  # rod ends in the start EE frame
    for p in res.poses:
        ends = rel @ p[:3, :3].T + p[:3, 3]
        axis = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
        assert np.degrees(np.arccos(abs(axis[2]))) <= 2.0


def test_held_keypoints_move_rigidly_and_tilt_shows_in_J_p(rod_scene):
    kp = np.array([[0.5, -0.25, 0.39], [0.5, -0.25, 0.31]])
    prob = PathProblem(START, GOAL, rod_scene, [stage1_path_constraint1], kp, [0, 1], PlannerConfig(), None, None)
    x = np.zeros(prob.dim)
    assert prob.evaluate(x)["terms"]["J_p"] == pytest.approx(0.0, abs=1e-9)
    x[3] = 0.6  # tilt the control pose by 0.3 rad about world x
    ev = prob.evaluate(x)
    assert ev["terms"]["J_p"] > 0.1
    assert ev["cvals"].max() == pytest.approx(np.sin(0.3), abs=0.02)


def test_unreachable_goal_fails_with_reason_and_J_ik(box_scene):
    far = pose(1.6, 0.0, 0.35)
    res = PathPlanner().plan(START, far, box_scene)
    assert not res.success
    assert "goal pose unreachable" in res.reason
    assert res.costs["J_ik"] > 0 and res.ik_feasible is False
    ik = PandaIK(np.eye(4))
    assert ik.reach_excess(far) > 0.5 and ik.reach_excess(START) == 0.0


def test_infeasible_ik_raises_J_ik_continuously():
    ik = PandaIK(np.eye(4))
    near, far = ik.track(np.stack([pose(1.0, 0, 0.35)]), None), ik.track(np.stack([pose(1.2, 0, 0.35)]), None)
    assert not near.feasible[0] and not far.feasible[0]
    assert far.cost[0] > near.cost[0] > 1.0


def test_same_seed_same_path(box_scene):
    cfg = PlannerConfig(num_random_starts=4)
    a = PathPlanner(cfg).plan(START, GOAL, box_scene, seed=7)
    b = PathPlanner(cfg).plan(START, GOAL, box_scene, seed=7)
    assert np.array_equal(a.poses, b.poses)


def test_free_segment_is_the_straight_line(box_scene):
    res = PathPlanner().plan(pose(0.5, -0.25, 0.55), pose(0.5, 0.25, 0.55), box_scene)
    assert res.success and res.straight_line and res.n_evals == 1
    assert np.allclose(res.poses[:, 2, 3], 0.55)


def _mid_offsets(results) -> np.ndarray:
    """Each path's midpoint (by sample index) minus the straight line's midpoint."""
    mid = 0.5 * (START[:3, 3] + GOAL[:3, 3])
    return np.stack([r.poses[len(r.poses) // 2, :3, 3] - mid for r in results])


def test_explore_gives_different_feasible_paths_per_seed(box_scene):
    seeds = range(4)
    plain = [PathPlanner().plan(START, GOAL, box_scene, seed=s) for s in seeds]
    explored = [PathPlanner(PlannerConfig(explore=0.1)).plan(START, GOAL, box_scene, seed=s) for s in seeds]
    for r in plain + explored:
        assert r.success, r.reason
        assert r.min_clearance >= 0.0 and np.allclose(r.poses[-1], GOAL)
    spread = lambda rs: np.linalg.norm(_mid_offsets(rs) - _mid_offsets(rs).mean(0), axis=1).mean()  # noqa: E731
    assert spread(plain) < 0.005  # without exploration the seed hardly matters: one optimum
    assert spread(explored) > 0.02  # with it, each seed keeps its own detour around the box
    again = PathPlanner(PlannerConfig(explore=0.1)).plan(START, GOAL, box_scene, seed=2)
    assert np.array_equal(again.poses, explored[2].poses)  # still a function of the seed


def test_bad_input_raises():
    with pytest.raises(ConfigError):
        PlannerConfig(solver="cobyla")
    with pytest.raises(ConfigError):
        PlannerConfig(w_path=-1)
    with pytest.raises(ConfigError, match="explore"):
        PlannerConfig(explore=-0.1)
    with pytest.raises(PlanningError):
        PathPlanner().plan(np.eye(3), GOAL, None)


def test_rekep_densify_follows_its_spacing_and_caps_runaway_legs():
    from bench.rekep_baseline import MAX_SAMPLES_PER_LEG, densify_rekep

    rot = np.stack([np.eye(3)] * 3)
    pos, rots = densify_rekep(np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0, 0]]), rot)
    assert len(pos) == 1 + 5 + 1 and np.allclose(pos[5], [0.1, 0, 0]) and rots.shape == (7, 3, 3)
    # a leg far outside the search box (what SLSQP's local search once produced: 24 GB) stays bounded
    pos, _ = densify_rekep(np.array([[0.0, 0, 0], [1e6, 0, 0]]), rot[:2])
    assert len(pos) == 1 + MAX_SAMPLES_PER_LEG and np.allclose(pos[-1], [1e6, 0, 0])
