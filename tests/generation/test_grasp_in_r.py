"""A grasp inside a replannable run is kept: the planned approach ends where the source closes, then the fingers close.

A model told that grasping is a skill labels approach, grasp and lift R; before, an R run was
executed with the gripper value at its start and the nut was never picked up.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hybridgen.constraints.store import load_stored_program
from hybridgen.dataset.hdf5 import load_sources, write_dataset
from hybridgen.generation.attempt import GRIP_HOLD, gripper_events, run_attempt
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.pipeline import hybrid_generation, hybrid_planner
from hybridgen.generation.replan import ReplanContext
from hybridgen.planning import PlannerConfig
from hybridgen.segmentation.analyze import analyze_sources
from hybridgen.segmentation.boundaries import subtask_segments
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect


def test_gripper_events_are_the_steps_where_the_command_flips():
    g = np.array([-1, -1, 1, 1, 1, -1, -1], dtype=float)
    assert gripper_events(g, 0, 7) == [2, 5]
    assert gripper_events(g, 2, 5) == [] and gripper_events(g, 1, 4) == [2]


@pytest.mark.sim
@pytest.mark.slow
def test_stage1_grasps_inside_an_r_run(tmp_path):
    env = make_env("square_d0")
    src, sources = _grasp_in_r_sources(tmp_path, env)  # synthetic model answer: the grasp subtask is R
    for s in sources:
        end = subtask_segments(s, env.task)[0][1]
        assert any(0 < t < end for t in gripper_events(s.gripper_action[:, 0], 0, len(s)))
    ctx = ReplanContext.from_bundled("square", load_stored_program(src), hybrid_planner())
    cfg = replace(hybrid_generation(GenerationConfig(task="square_d0", num=1)), replan="planner")
    results = [run_attempt(env, sources, cfg, seed, ctx=ctx) for seed in range(3)]
    env.close()
    assert sum(r.success for r in results) >= 1, [r.reason for r in results]
    for r in results:
        closed = np.flatnonzero(np.asarray(r.episode.actions)[:, 6] > 0)
        assert len(closed) and r.failed_subtask != 0, r.reason  # the nut is grasped in every attempt
        held = np.asarray(r.episode.target_pose[closed[0] : closed[0] + GRIP_HOLD])
        assert np.allclose(held, held[0])  # the fingers close with the hand held at the source's grasp pose
    assert ctx.subgoals == {"met": 3}  # "check": each grasp end judged on the handle keypoint, within 2 cm



def _grasp_in_r_sources(tmp_path, env):
    """Two square_d0 sources analysed offline, their whole grasp subtask (approach, grasp, lift) relabelled R."""
    demos, _ = collect(env, 2, seed=1)
    src = tmp_path / "src.hdf5"
    write_dataset(src, demos, env.env_args())
    analyze_sources(src, "square_d0")
    sources = load_sources(src)
    for s in sources:
        lab = np.asarray(s.extra["pose_labels"], dtype="S1").copy()
        lab[: subtask_segments(s, env.task)[0][1]] = b"R"
        s.extra["pose_labels"] = lab
    return src, sources


@pytest.mark.sim
@pytest.mark.slow
def test_the_grasp_stage_subgoal_moves_the_end_of_an_r_run_to_its_keypoint(tmp_path):
    """Stage 1's sub-goal ("hand at keypoint 1") judges where the fingers close: with keypoint 1 moved
    2.5 cm along the nut, "move" ends the planned approach within the 2 cm tolerance of it, while the
    default "check" keeps the source's grasp pose and counts the sub-goal unmet."""
    from hybridgen.keypoints.keypoint import Keypoint, world_points

    env = make_env("square_d0")
    src, sources = _grasp_in_r_sources(tmp_path, env)
    key = ReplanContext.from_bundled("square", None).keypoints
    k1 = key[1]
    moved = Keypoint(k1.index, k1.body, tuple(np.asarray(k1.point) + [0.0, 0.025, 0.0]), k1.name)
    ctx = ReplanContext(load_stored_program(src), [*key[:1], moved, *key[2:]],
                        hybrid_planner(PlannerConfig(subgoal_ends="move")))
    cfg = replace(hybrid_generation(GenerationConfig(task="square_d0", num=1)), replan="planner")
    for seed in range(2):
        r = run_attempt(env, sources, cfg, seed, ctx=ctx)
        closed = np.flatnonzero(np.asarray(r.episode.actions)[:, 6] > 0)
        hold = np.asarray(r.episode.target_pose[closed[0]])
        nut = np.asarray(r.episode.object_poses["square_nut"][closed[0]])
        kp1 = world_points([moved], {"square_nut": nut})[0]
        assert np.linalg.norm(hold[:3, 3] - kp1) <= 0.02 + 1e-3, seed
    assert ctx.subgoals.get("moved", 0) >= 2, ctx.subgoals
    assert set(ctx.subgoals) <= {"met", "moved", "unmet"}
    check = ReplanContext(ctx.program, ctx.keypoints, hybrid_planner())  # the default: judge, keep the pose
    r = run_attempt(env, sources, cfg, 0, ctx=check)
    env.close()
    closed = np.flatnonzero(np.asarray(r.episode.actions)[:, 6] > 0)
    nut = np.asarray(r.episode.object_poses["square_nut"][closed[0]])
    assert np.linalg.norm(np.asarray(r.episode.target_pose[closed[0]])[:3, 3] - world_points([moved], {"square_nut": nut})[0]) > 0.02
    assert check.subgoals == {"unmet": 1}
