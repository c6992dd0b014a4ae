"""plan_replannable on a real replannable segment: a scripted Square demo, labelled, placed in a square_d1 scene."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen import geometry as G

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def segments():
    from bench.planner_fixtures import source_segments
    from hybridgen.constraints.bundled import bundled_program_text
    from hybridgen.keypoints.bundled import bundled_keypoints
    from hybridgen.constraints.program import parse_program
    from hybridgen.dataset.hdf5 import SourceDemo
    from hybridgen.segmentation.analyze import physics_labels
    from hybridgen.segmentation.physics import DemoRecord
    from hybridgen.sim import make_env
    from hybridgen.sources.collect import collect_one

    src = make_env("square_d0")
    ep = next(e for e in (collect_one(src, seed) for seed in range(4)) if e.success)
    src.close()
    arr = ep.arrays()
    demo = SourceDemo(
        name="demo_0", actions=arr["actions"], states=arr["states"], model_xml=ep.model_xml,
        eef_pose=arr["datagen_info/eef_pose"], target_pose=arr["datagen_info/target_pose"],
        gripper_action=arr["datagen_info/gripper_action"],
        object_poses={k: np.asarray(v) for k, v in ep.object_poses.items()},
        signals={k: np.asarray(v) for k, v in ep.signals.items()},
    )
    rec = DemoRecord(eef_pose=demo.eef_pose, object_poses=demo.object_poses, gripper_action=demo.gripper_action.ravel(),
                     states=demo.states, model_xml=demo.model_xml, name="demo_0")
    labels = physics_labels(rec, src.task).labels
    program = parse_program(bundled_program_text("square"))
    env = make_env("square_d1")
    segs = source_segments(env, demo, labels, program, bundled_keypoints("square"), scene_seed=3)
    yield env, segs
    env.close()


def test_transport_segment_with_the_nut_in_hand(segments):
    from hybridgen.planning.replan import plan_replannable, prepare_replannable

    env, segs = segments
    seg = next(s for s in segs if s.held_indices and not s.note)
    assert seg.stage == 2 and seg.held_bodies == ["square_nut"] and seg.held_indices == [1, 2, 5]
    seg.apply(env)
    # the nut sits rigidly in the hand at the start pose: its handle keypoint is at the grip site
    assert np.linalg.norm(seg.keypoints[1] - env.eef_pose()[:3, 3]) < 0.02
    res = plan_replannable(env, **seg.plan_kwargs())
    assert res.success, res.reason
    assert res.max_constraint_cost <= 0.01 and res.ik_feasible and res.min_clearance_interior >= 0.0
    assert np.allclose(res.poses[-1], seg.goal) and np.all(res.gripper == seg.gripper)
    assert res.solve_time_s < 2.0

    # keypoints seen by the constraints: 0 is the end-effector, the nut's ride rigidly with it
    prob = prepare_replannable(env, **seg.plan_kwargs())
    seen = []
    prob.constraints.append(lambda ee, kp: seen.append((ee.copy(), kp.copy())) or 0.0)
    from hybridgen.planning import PathProblem

    p = PathProblem(prob.start, prob.goal, prob.scene, prob.constraints, prob.keypoints, prob.held, _cfg(), None, None)
    p.constraint_values(res.poses[:, :3, 3], res.poses[:, :3, :3])
    rel0 = (prob.keypoints[[1, 2, 5]] - prob.start[:3, 3]) @ prob.start[:3, :3]
    for pose, (ee, kp) in zip(res.poses, seen):
        assert np.allclose(kp[0], ee) and np.allclose(ee, pose[:3, 3])
        assert np.allclose((kp[[1, 2, 5]] - pose[:3, 3]) @ pose[:3, :3], rel0, atol=1e-9)
        assert np.allclose(kp[3], prob.keypoints[3])  # the peg keypoint stays put
    # the nut stays level along the plan (the program's stage-2 path constraint)
    ends = [kp[[1, 2, 5], 2] for _, kp in seen]
    assert max(abs(h - c) + abs(r - c) for h, c, r in ends) <= 0.01 + 0.01


def test_grasp_approach_uses_the_lead_out_leg(segments):
    from hybridgen.planning.replan import plan_replannable

    env, segs = segments
    seg = next(s for s in segs if s.subtask == 0)
    seg.apply(env)
    res = plan_replannable(env, **seg.plan_kwargs())
    assert res.success, res.reason
    assert res.info["lead_out"]  # the goal has the fingers around the handle: reached straight down the tool axis
    last = res.poses[-5:]
    dirs = np.diff(last[:, :3, 3], axis=0)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    assert np.all(dirs @ seg.goal[:3, 2] > 0.999)
    assert G.rotation_angle(last[0, :3, :3], seg.goal[:3, :3]) < 1e-6


def _cfg():
    from hybridgen.planning import PlannerConfig

    return PlannerConfig()


def test_a_goal_beyond_reach_is_pulled_back_to_the_nearest_reachable_pose(segments):
    """A demo's saturated OSC target can lie outside the arm: plan to where the arm can get."""
    from hybridgen.planning import PlannerConfig
    from hybridgen.planning.replan import plan_replannable, prepare_replannable

    env, segs = segments
    seg = next(s for s in segs if s.held_indices and not s.note)
    seg.apply(env)
    kw = seg.plan_kwargs()
    far = kw["goal"].copy()
    far[:3, 3] += np.array([0.5, 0.0, 0.0])  # half a metre past the peg: outside the workspace
    kw["goal"] = far
    refused = plan_replannable(env, **{**kw, "cfg": PlannerConfig(reach_ends=False)})
    assert not refused.success and refused.reason.startswith("goal pose unreachable")
    prob = prepare_replannable(env, **{k: v for k, v in kw.items() if k != "cfg"})
    assert 0.0 < prob.goal_kept < 1.0 and not prob.start_moved
    on_line = prob.start[:3, 3] + prob.goal_kept * (far[:3, 3] - prob.start[:3, 3])
    assert np.linalg.norm(prob.goal[:3, 3] - on_line) < 1e-9
    res = plan_replannable(env, **kw)
    assert res.success, res.reason
    assert res.info["goal_kept"] == prob.goal_kept and res.ik_feasible
    assert np.linalg.norm(res.poses[-1, :3, 3] - prob.goal[:3, 3]) < 0.005
