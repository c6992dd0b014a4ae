"""Every registered task family ships a bundled program that passes the checker with its keypoints."""

from __future__ import annotations

import io

import numpy as np
import pytest

from hybridgen import geometry as G
from hybridgen.constraints import available_families, bundled_program_text, parse_program
from hybridgen.keypoints.bundled import bundled_keypoints
from hybridgen.constraints.check import check_file
from hybridgen.generation.replan import ReplanContext
from hybridgen.tasks import all_tasks

FAMILIES = sorted({t.family for t in all_tasks()})
# MuJoCo bodies a key may name besides task objects: articulated parts of fixtures
PART_BODIES = {"drawer_tray": "drawer", "coffee_machine_lid": "coffee_machine"}


def family_task(family: str):
    return next(t for t in all_tasks() if t.family == family)


def test_every_family_has_a_bundled_program() -> None:
    assert set(FAMILIES) <= set(available_families())


@pytest.mark.parametrize("family", FAMILIES)
def test_program_passes_the_checker_with_its_keypoints(family: str, tmp_path) -> None:
    key = bundled_keypoints(family)
    assert [k.index for k in key] == list(range(len(key)))
    assert key[0].body == "end_effector"
    task = family_task(family)
    for k in key[1:]:
        owner = PART_BODIES.get(k.body, k.body)
        assert owner in task.objects, f"keypoint {k.index} names {k.body!r}, not a body of {task.name}"
        assert len(k.point) == 3 and k.name
    path = tmp_path / f"{family}.py"
    path.write_text(bundled_program_text(family))
    out = io.StringIO()
    assert check_file(path, num_keypoints=len(key), out=out) == 0, out.getvalue()
    assert "ACCEPTED" in out.getvalue()


@pytest.mark.parametrize("family", FAMILIES)
def test_stages_follow_the_subtasks(family: str) -> None:
    """One grasp stage per carried object, in subtask order, each followed by a transport stage
    whose path constraints ask that the object is still held."""
    task = family_task(family)
    program = parse_program(bundled_program_text(family))
    key = bundled_keypoints(family)
    carried = [task.held_in(k) for k in range(len(task.subtasks)) if task.held_in(k)]
    grasped = [key[s.grasp_keypoint].body for s in program.stages if s.is_grasp]
    assert grasped == carried
    for s in program.stages:
        if s.is_grasp:
            nxt = program.stages[s.index]  # 0-based list: the stage after s
            assert nxt.paths and nxt.release_keypoint in (-1, s.grasp_keypoint)
            assert any("grasping" in c.doc for c in nxt.paths)


class FakeEnv:
    """Object poses for keypoint placement: every body at its own spot, no rotation."""

    def __init__(self, where: dict[str, np.ndarray], eef: np.ndarray):
        self.where, self.eef = where, eef

    def eef_pose(self) -> np.ndarray:
        return G.make_pose(self.eef, np.eye(3))

    def object_pose(self, name: str) -> np.ndarray:
        return G.make_pose(self.where[name], np.eye(3))


def _context(family: str) -> ReplanContext:
    return ReplanContext.from_bundled(family, parse_program(bundled_program_text(family)))


def test_run_stages_in_a_two_nut_program() -> None:
    ctx = _context("nut_assembly")
    env = FakeEnv({"square_nut": np.array([-0.1, 0.15, 0.83]), "round_nut": np.array([-0.1, -0.15, 0.83]),
                   "square_peg": np.array([0.23, 0.1, 0.85]), "round_peg": np.array([0.23, -0.1, 0.85])},
                   eef=np.array([0.0, 0.0, 1.0]))
    assert ctx.stage_for_run(env, "square_nut", np.eye(4)).index == 2  # transport after grasping the square nut
    assert ctx.stage_for_run(env, "round_nut", np.eye(4)).index == 5
    near_round = G.make_pose(np.array([-0.04, -0.15, 0.84]), np.eye(3))  # just above the round nut's handle
    assert ctx.stage_for_run(env, None, near_round).index == 4
    near_square = G.make_pose(np.array([-0.046, 0.15, 0.84]), np.eye(3))
    assert ctx.stage_for_run(env, None, near_square).index == 1


def test_run_stages_skip_sub_goals_that_ignore_the_hand() -> None:
    """Coffee preparation: an approach ends at the drawer handle (stage 4) or the pod (stage 6);
    the pull, lid and placement sub-goals do not move with the end-effector."""
    ctx = _context("coffee_preparation")
    env = FakeEnv({"mug": np.array([0.15, 0.1, 0.8]), "coffee_machine": np.array([-0.15, -0.25, 0.8]),
                   "coffee_machine_lid": np.array([-0.15, -0.28, 0.93]), "drawer": np.array([0.15, -0.35, 0.8]),
                   "drawer_tray": np.array([0.15, -0.357, 0.8]), "coffee_pod": np.array([0.15, -0.30, 0.84])},
                   eef=np.array([0.0, 0.0, 1.0]))
    handle = ctx.world_keypoints(env)[5]
    assert ctx.stage_for_run(env, None, G.make_pose(handle + [0, 0.02, 0], np.eye(3))).index == 4
    pod = ctx.world_keypoints(env)[8]
    assert ctx.stage_for_run(env, None, G.make_pose(pod + [0, 0, 0.01], np.eye(3))).index == 6
    assert ctx.stage_for_run(env, "mug", np.eye(4)).index == 2
    assert ctx.stage_for_run(env, "coffee_pod", np.eye(4)).index == 7
