"""NutAssembly D0 (robosuite ``NutAssembly``, both nuts): spec, scene, checks, one scripted demo.

Solved scenes are set by hand through the nuts' free joints; near misses that would
interpenetrate a peg are only posed (the checks read positions), not stepped.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.sim import make_env
from hybridgen.sources.collect import EXPERTS
from hybridgen.tasks import get_task

from scene_helpers import collect_demo, replays_to_success, set_free
from scene_helpers import settle as _settle

TASK = "nut_assembly_d0"
REST_Z = 0.82 + 0.01 + 0.002  # table top + nut half height + a hair


def test_spec_follows_mimicgen_notes():
    spec = get_task(TASK)
    assert spec.family in EXPERTS and spec.env_name == "NutAssembly"
    assert [(s.object_ref, s.term_signal) for s in spec.subtasks] == [
        ("square_nut", "grasp_square"), ("square_peg", "square_on_peg"), ("round_nut", "grasp_round"), ("round_peg", None)
    ]
    assert all(s.term_signal in spec.signals for s in spec.subtasks[:-1])
    assert spec.movable["square_nut"] == get_task("square_d0").movable["square_nut"]
    assert spec.movable["round_nut"].y == (-0.225, -0.11) and spec.movable["round_nut"].x == (-0.115, -0.11)
    assert spec.fixtures["square_peg"].fixed and spec.fixtures["round_peg"].fixed
    assert spec.grasped == {"square_peg": "square_nut", "round_peg": "round_nut"}
    text = spec.summary()
    assert all(obj in text for obj in spec.objects)


@pytest.fixture(scope="module")
def env():
    e = make_env(TASK)
    yield e
    e.close()


def _set_free(env, name: str, xy, yaw: float = 0.0, z: float = REST_Z) -> None:
    set_free(env, name, [xy[0], xy[1], z], yaw)


@pytest.mark.sim
def test_scene_builds_steps_and_is_not_solved_at_reset(env):
    spec = env.task
    for seed in (0, 1):
        env.reset(seed)
        assert not env.is_success()
        assert env.term_signals() == {"grasp_square": 0, "square_on_peg": 0, "grasp_round": 0}
        poses = env.object_poses()
        for obj, place in {**spec.movable, **spec.fixtures}.items():
            x, y = poses[obj][:2, 3]
            assert place.x[0] - 1e-6 <= x <= place.x[1] + 1e-6 and place.y[0] - 1e-6 <= y <= place.y[1] + 1e-6
        _settle(env, 5)
        assert not env.is_success()
    # the pegs stay where robosuite's arena puts them
    np.testing.assert_allclose(poses["square_peg"][:3, 3], [0.23, 0.10, 0.85], atol=1e-6)
    np.testing.assert_allclose(poses["round_peg"][:3, 3], [0.23, -0.10, 0.85], atol=1e-6)


@pytest.mark.sim
def test_success_needs_both_nuts_on_their_pegs(env):
    env.reset(0)
    square_peg = env.object_pose("square_peg")[:2, 3]
    round_peg = env.object_pose("round_peg")[:2, 3]

    _set_free(env, "square_nut", square_peg)
    _settle(env)
    assert env.term_signals()["square_on_peg"] == 1
    assert not env.is_success()  # only the square nut placed

    _set_free(env, "round_nut", round_peg, yaw=0.7)
    _settle(env)
    assert env.is_success() and env.term_signals()["square_on_peg"] == 1

    _set_free(env, "round_nut", round_peg + [0.0, 0.04])  # beside its peg by 4 cm
    assert not env.is_success()
    _set_free(env, "round_nut", round_peg, yaw=0.7)
    _set_free(env, "square_nut", square_peg + [0.04, 0.0])  # square nut beside its peg by 4 cm
    assert env.term_signals()["square_on_peg"] == 0 and not env.is_success()


@pytest.mark.sim
@pytest.mark.slow
def test_collect_one_demo_replays_to_success(tmp_path):
    out = tmp_path / f"{TASK}.hdf5"
    states, actions, xml, signals = collect_demo(TASK, out)
    firsts = [int(np.flatnonzero(signals[k])[0]) for k in ("grasp_square", "square_on_peg", "grasp_round")]
    assert firsts == sorted(firsts)  # the subtasks happen in order
    assert replays_to_success(TASK, states, actions, xml)
