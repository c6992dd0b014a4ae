"""Threading, Coffee and Three-Piece Assembly in the generic HybridTable env.

Per variant: the scene builds and steps, success is false at reset; per task: success is
true for a hand-placed solved scene and false for near misses; one collect per task
(CLI) whose demo replays to success.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.sim import make_env
from hybridgen.sim.objects.dims import ASSEMBLY, COFFEE, NEEDLE, POD, TRIPOD
from hybridgen.sources.collect import EXPERTS, collect_one
from hybridgen.tasks import all_tasks, get_task

from scene_helpers import collect_demo, replays_to_success
from scene_helpers import set_free as _set_free, settle as _settle

VARIANTS = [f"{f}_d{i}" for f in ("threading", "coffee", "three_piece_assembly") for i in range(3)]
FAMILIES = ("threading", "coffee", "three_piece_assembly")


def test_variants_registered_with_expert_and_summary():
    names = {t.name for t in all_tasks()}
    assert set(VARIANTS) <= names
    for name in VARIANTS:
        spec = get_task(name)
        assert spec.family in EXPERTS and spec.env_kwargs["task_name"] == name
        text = spec.summary()
        for obj in spec.objects:
            assert obj in text
        assert spec.subtasks[-1].term_signal is None and all(s.term_signal in spec.signals for s in spec.subtasks[:-1])


def test_ranges_follow_mimicgen_notes():
    assert get_task("threading_d0").fixtures["tripod"].fixed
    assert get_task("threading_d1").fixtures["tripod"].rot == pytest.approx((np.pi / 6, 5 * np.pi / 6))
    assert get_task("coffee_d0").movable["coffee_pod"].x == (-0.13, -0.07)
    assert get_task("coffee_d2").fixtures["coffee_machine"].rot == pytest.approx((2 * np.pi / 3, 7 * np.pi / 6))
    assert get_task("three_piece_assembly_d2").movable["piece_2"].rot == pytest.approx((0.0, np.pi))


# ----------------------------------------------------------------------------- simulator
@pytest.mark.sim
@pytest.mark.parametrize("name", VARIANTS)
def test_scene_builds_steps_and_is_not_solved_at_reset(name):
    env = make_env(name)
    try:
        for seed in (0, 1):
            env.reset(seed)
            assert not env.is_success()
            assert all(v == 0 for v in env.term_signals().values())
            spec = env.task
            for obj, place in {**spec.movable, **spec.fixtures}.items():
                xy = env.object_pose(obj)[:2, 3]
                assert place.x[0] - 1e-6 <= xy[0] <= place.x[1] + 1e-6 and place.y[0] - 1e-6 <= xy[1] <= place.y[1] + 1e-6
            _settle(env, 5)
            assert not env.is_success()
        assert env.env_args()["env_kwargs"]["task_name"] == name
    finally:
        env.close()


@pytest.mark.sim
def test_threading_through_ring_and_near_misses():
    env = make_env("threading_d0")
    env.reset(0)
    ring = env.env.site_pos("tripod", "ring")
    axis = env.object_pose("tripod")[:3, 0]
    yaw = float(np.arctan2(axis[1], axis[0]))

    def needle_with_tip_at(depth: float, lateral: float = 0.0) -> bool:
        side = np.array([-axis[1], axis[0], 0.0])
        origin = ring + axis * (depth - NEEDLE.rod_end) + side * lateral
        _set_free(env, "needle", origin, yaw)
        return env.is_success()

    assert needle_with_tip_at(0.03)
    assert not needle_with_tip_at(-0.01)  # tip short of the ring
    assert not needle_with_tip_at(0.03, lateral=TRIPOD.ring_inner + TRIPOD.ring_tube + 0.01)  # beside the ring
    assert not needle_with_tip_at(NEEDLE.rod_end - NEEDLE.rod_start + 0.02)  # pushed all the way past
    env.close()


@pytest.mark.sim
def test_coffee_lid_starts_open_like_mimicgen_and_the_expert_shuts_it():
    """MimicGen's Coffee resets the lid to 2 pi / 3 (leaning back); the expert pushes it shut from its top edge."""
    env = make_env("coffee_d1")
    env.reset(3)
    assert env.env.joint_qpos("coffee_machine", "lid_hinge") == pytest.approx(2 * np.pi / 3, abs=1e-6)
    _settle(env, 20)  # friction holds it there: it neither falls shut nor swings back to its stop
    assert env.env.joint_qpos("coffee_machine", "lid_hinge") == pytest.approx(2 * np.pi / 3, abs=0.01)
    # the lid's outer corner clears the housing's front by more than a closed finger (2.2 cm)
    corner_y = COFFEE.hinge[1] + 2 * COFFEE.lid_half[1] * np.cos(COFFEE.lid_open) - 2 * COFFEE.lid_half[2] * np.sin(COFFEE.lid_open)
    assert corner_y - (COFFEE.hinge[1] - COFFEE.housing_gap) > 0.03
    ep = collect_one(env, 3)
    assert ep.success
    assert env.env.joint_qpos("coffee_machine", "lid_hinge") < np.deg2rad(15)
    env.close()


@pytest.mark.sim
def test_coffee_pod_seated_and_lid_closed():
    env = make_env("coffee_d0")
    env.reset(0)
    machine = env.object_pose("coffee_machine")
    holder = env.env.site_pos("coffee_machine", "holder")
    lid = env.env.objects["coffee_machine"].joint_name("lid_hinge")

    _set_free(env, "coffee_pod", holder + [0, 0, POD.half_height + 0.001])
    _settle(env)
    assert not env.is_success()  # pod in, lid still open
    env.sim.data.set_joint_qpos(lid, 0.0)
    env.sim.forward()
    _settle(env)
    assert env.is_success()
    env.sim.data.set_joint_qpos(lid, np.deg2rad(25))
    env.sim.forward()
    assert not env.is_success()  # lid ajar
    beside = machine[:3, 3] + machine[:3, :3] @ [0.0, 0.12, 0.0] + [0, 0, POD.half_height + 0.001]
    _set_free(env, "coffee_pod", beside)
    env.sim.data.set_joint_qpos(lid, 0.0)
    env.sim.forward()
    _settle(env)
    assert not env.is_success()  # pod beside the holder, lid closed
    assert COFFEE.rim_z > COFFEE.floor_z + 2 * POD.half_height  # a seated pod lets the lid close
    env.close()


@pytest.mark.sim
def test_three_piece_assembled_and_near_misses():
    env = make_env("three_piece_assembly_d0")
    env.reset(0)
    socket = env.env.site_pos("base", "socket")
    base_yaw = float(np.arctan2(*env.object_pose("base")[1::-1, 0]))
    _set_free(env, "piece_1", socket + [0, 0, ASSEMBLY.p1_half[2] + 0.001], base_yaw + np.pi / 2)
    _settle(env, 5)
    peg = env.env.site_pos("piece_1", "peg_base")
    _set_free(env, "piece_2", peg + [0.06, 0.06, ASSEMBLY.p2_half_h + 0.05])
    _settle(env)
    assert env.term_signals()["insert_1"] == 1 and not env.is_success()  # piece 2 not on the peg
    peg = env.env.site_pos("piece_1", "peg_base")
    _set_free(env, "piece_2", peg + [0, 0, ASSEMBLY.p2_half_h + 0.001], 0.3)
    _settle(env)
    assert env.is_success()
    _set_free(env, "piece_1", socket + [0.1, 0.1, ASSEMBLY.p1_half[2] + 0.001])
    _settle(env)
    assert not env.is_success() and env.term_signals()["insert_1"] == 0  # piece 1 beside the socket
    env.close()


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_collect_one_demo_replays_to_success(family, tmp_path):
    name = f"{family}_d0"
    out = tmp_path / f"{name}.hdf5"
    states, actions, xml, _ = collect_demo(name, out)
    assert replays_to_success(name, states, actions, xml)
