"""Hammer Cleanup and Mug Cleanup: the cabinet's drawer, the success test and the scripted expert.

Per variant: the scene builds and steps and is not solved at reset; per task: success is
true for a hand-placed solved scene (object in the closed drawer) and false for near
misses (drawer left open; object beside the closed cabinet); the drawer-open signal
follows the slide joint; one CLI collect per task whose demo replays to success.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.sim import make_env
from hybridgen.sim.checks import DRAWER_OPEN
from hybridgen.sim.objects.dims import CABINET, HAMMER, MUG
from hybridgen.sources.collect import EXPERTS
from hybridgen.tasks import get_task

from scene_helpers import collect_demo, replays_to_success, set_joint
from scene_helpers import set_free as _set_free, settle as _settle

FAMILIES = ("hammer_cleanup", "mug_cleanup")
VARIANTS = [f"{f}_d{i}" for f in FAMILIES for i in range(2)]
OBJECT = {"hammer_cleanup": ("hammer", HAMMER.head_half), "mug_cleanup": ("mug", 0.0)}


def test_variants_registered_with_expert_and_notes_ranges():
    for name in VARIANTS:
        spec = get_task(name)
        assert spec.family in EXPERTS and spec.env_kwargs["task_name"] == name
        assert [s.object_ref for s in spec.subtasks] == ["drawer", OBJECT[spec.family][0], "drawer"]
        assert spec.subtasks[-1].term_signal is None and all(s.term_signal in spec.signals for s in spec.subtasks[:-1])
    assert get_task("hammer_cleanup_d0").fixtures["drawer"].fixed
    assert get_task("hammer_cleanup_d0").movable["hammer"].x == (0.10, 0.18)
    assert get_task("hammer_cleanup_d1").fixtures["drawer"].rot == pytest.approx((-np.pi / 6, np.pi / 6))
    assert get_task("mug_cleanup_d0").fixtures["drawer"].x == (0.0, 0.0)
    assert get_task("mug_cleanup_d1").movable["mug"].y == (-0.3, -0.15)


def test_drawer_interior_takes_the_objects():
    hx, hy, hz = CABINET.interior_half
    hammer_len = HAMMER.handle_length + 2 * HAMMER.head_half
    assert hammer_len < 2 * hy and 2 * hz > 2 * HAMMER.head_half
    assert 2 * (MUG.outer + MUG.handle_reach + MUG.handle_radius) < 2 * hx and MUG.height < 2 * hz
    assert CABINET.slide_range >= 0.2 and CABINET.handle_standoff - CABINET.handle_radius > 0.03  # closed fingers fit behind the bar


# ----------------------------------------------------------------------------- simulator
def _set_drawer(env, opening: float) -> None:
    set_joint(env, "drawer", "slide", opening)


@pytest.mark.sim
@pytest.mark.parametrize("name", VARIANTS)
def test_scene_builds_steps_and_is_not_solved_at_reset(name):
    env = make_env(name)
    try:
        for seed in (0, 1):
            env.reset(seed)
            assert not env.is_success() and env.term_signals() == {"open": 0, "grasp": 0}
            assert env.env.joint_qpos("drawer", "slide") == pytest.approx(0.0)
            for obj, place in {**env.task.movable, **env.task.fixtures}.items():
                xy = env.object_pose(obj)[:2, 3]
                assert place.x[0] - 1e-6 <= xy[0] <= place.x[1] + 1e-6 and place.y[0] - 1e-6 <= xy[1] <= place.y[1] + 1e-6
            _settle(env, 5)
            assert not env.is_success()
    finally:
        env.close()


@pytest.mark.sim
@pytest.mark.parametrize("family", FAMILIES)
def test_in_closed_drawer_and_near_misses(family):
    obj, rest_z = OBJECT[family]
    env = make_env(f"{family}_d1")
    env.reset(3)  # a turned cabinet
    cab = env.object_pose("drawer")
    cab_yaw = float(np.arctan2(cab[1, 0], cab[0, 0]))
    yaw = cab_yaw + np.pi / 2  # object x along the drawer's depth

    def place_in_drawer(opening: float) -> None:
        _set_drawer(env, opening)
        _set_free(env, obj, env.env.site_pos("drawer", "interior") + [0, 0, rest_z + 0.002], yaw)
        _settle(env)

    place_in_drawer(0.0)
    assert env.is_success() and env.term_signals()["open"] == 0
    place_in_drawer(0.15)
    assert not env.is_success() and env.term_signals()["open"] == 1  # inside, drawer left open
    _set_drawer(env, DRAWER_OPEN - 0.01)
    assert env.term_signals()["open"] == 0
    _set_drawer(env, 0.0)
    beside = cab[:3, 3] + cab[:3, 0] * (CABINET.half[0] + 0.08) + [0, 0, rest_z + 0.002]
    _set_free(env, obj, beside, yaw)
    _settle(env)
    assert not env.is_success()  # beside the cabinet, drawer closed
    env.close()


@pytest.mark.sim
def test_drawer_slides_and_stops_at_its_range():
    env = make_env("hammer_cleanup_d0")
    env.reset(0)
    tray = env.body_id("drawer_tray")
    pull = -env.object_pose("drawer")[:3, 1] * 20.0
    for _ in range(30):
        env.mj_data.xfrc_applied[tray, :3] = pull
        env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
    assert env.env.joint_qpos("drawer", "slide") == pytest.approx(CABINET.slide_range, abs=0.005)
    env.mj_data.xfrc_applied[tray, :3] = 0.0
    _settle(env, 10)
    assert env.env.joint_qpos("drawer", "slide") > CABINET.slide_range - 0.01  # friction holds it
    env.close()


@pytest.mark.sim
@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_collect_one_demo_replays_to_success(family, tmp_path):
    name = f"{family}_d0"
    states, actions, xml, signals = collect_demo(name, tmp_path / f"{name}.hdf5")
    assert signals["open"].max() == 1 and signals["grasp"].max() == 1
    assert replays_to_success(name, states, actions, xml)


def test_object_held_only_while_placing():
    for name in VARIANTS:
        spec = get_task(name)
        obj = OBJECT[spec.family][0]
        assert [spec.held_in(k) for k in range(3)] == [None, None, obj]
