"""Coffee Preparation: mug onto the machine, pod out of the drawer into the holder, lid shut.

Per variant: the scene builds and steps and is not solved at reset (the pod lies in the
closed drawer); success is true for a hand-placed solved scene and false for near misses
(pod seated but mug beside the machine; mug placed but lid open; mug half off the drip plate); the mug-placed and
drawer-open signals follow the scene; one CLI collect whose demo replays to success.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.sim import make_env
from hybridgen.sim.checks import DRAWER_OPEN, mug_placed
from hybridgen.sim.objects.cabinet import in_interior
from hybridgen.sim.objects.dims import COFFEE, MUG, POD
from hybridgen.sources.collect import EXPERTS
from hybridgen.tasks import get_task

from scene_helpers import collect_demo, replays_to_success
from scene_helpers import set_free as _set_free, set_joint as _set_joint, settle as _settle

VARIANTS = ["coffee_preparation_d0", "coffee_preparation_d1"]


def test_variants_registered_with_expert_and_notes_ranges():
    for name in VARIANTS:
        spec = get_task(name)
        assert spec.family in EXPERTS and spec.env_kwargs["task_name"] == name
        assert [s.object_ref for s in spec.subtasks] == ["mug", "coffee_machine", "drawer", "coffee_pod", "coffee_machine"]
        assert spec.subtasks[-1].term_signal is None and all(s.term_signal in spec.signals for s in spec.subtasks[:-1])
        assert [spec.held_in(k) for k in range(5)] == [None, "mug", None, None, "coffee_pod"]
        assert spec.movable["coffee_pod"].relative_to == "drawer:interior" and "in drawer:interior" in spec.summary()
        assert spec.fixtures["drawer"].x == (0.15, 0.15) and spec.fixtures["drawer"].rot == pytest.approx((np.pi, np.pi))
    d0, d1 = get_task("coffee_preparation_d0"), get_task("coffee_preparation_d1")
    assert d0.fixtures["coffee_machine"].fixed and d0.movable["mug"].x == (0.05, 0.2) and d0.movable["mug"].y == (0.05, 0.25)
    assert d1.fixtures["coffee_machine"].rot == pytest.approx((-np.pi / 6, np.pi / 6)) and d1.movable["mug"].x == (-0.15, 0.2)
    # a mug's handle clears the pedestal at any yaw when centred on the drip plate
    assert COFFEE.mug_area_y - COFFEE.pedestal_half[1] > MUG.outer + MUG.handle_reach + MUG.handle_radius


# ----------------------------------------------------------------------------- simulator
@pytest.mark.sim
@pytest.mark.parametrize("name", VARIANTS)
def test_scene_builds_steps_and_pod_starts_in_the_drawer(name):
    env = make_env(name)
    try:
        for seed in (0, 1):
            env.reset(seed)
            assert not env.is_success() and set(env.term_signals().values()) == {0}
            assert env.env.joint_qpos("drawer", "slide") == pytest.approx(0.0)
            assert env.env.joint_qpos("coffee_machine", "lid_hinge") == pytest.approx(COFFEE.lid_open)
            for obj, place in {**env.task.fixtures, "mug": env.task.movable["mug"]}.items():
                xy = env.object_pose(obj)[:2, 3]
                assert place.x[0] - 1e-6 <= xy[0] <= place.x[1] + 1e-6 and place.y[0] - 1e-6 <= xy[1] <= place.y[1] + 1e-6
            _settle(env, 5)
            pod = env.object_pose("coffee_pod")[:3, 3]
            assert in_interior(env.env, pod) and not env.is_success()
            assert pod[2] - env.env.site_pos("drawer", "interior")[2] == pytest.approx(POD.half_height, abs=2e-3)  # resting on the floor
    finally:
        env.close()


@pytest.mark.sim
def test_success_signals_and_near_misses():
    env = make_env("coffee_preparation_d0")
    try:
        env.reset(0)
        machine = env.object_pose("coffee_machine")
        yaw = float(np.arctan2(machine[1, 0], machine[0, 0]))
        area = env.env.site_pos("coffee_machine", "mug_area")
        holder = env.env.site_pos("coffee_machine", "holder")
        beside = machine[:3, 3] + machine[:3, :3] @ [0.15, 0.1, 0.0]

        _set_joint(env, "drawer", "slide", DRAWER_OPEN + 0.02)
        assert env.term_signals()["drawer_open"] == 1
        _set_joint(env, "drawer", "slide", 0.05)
        assert env.term_signals()["drawer_open"] == 0

        _set_free(env, "coffee_pod", holder + [0, 0, POD.half_height + 0.001])
        _set_free(env, "mug", beside + [0, 0, 0.001], yaw + np.pi / 2)
        _set_joint(env, "coffee_machine", "lid_hinge", 0.0)
        _settle(env)
        assert env.term_signals()["mug_place"] == 0 and not env.is_success()  # pod seated, lid shut, mug beside the machine

        _set_free(env, "mug", area + [0, 0, 0.001], yaw + np.pi / 2)
        _settle(env)
        assert env.term_signals()["mug_place"] == 1 and env.is_success()  # all three

        _set_joint(env, "coffee_machine", "lid_hinge", COFFEE.lid_open)
        _settle(env, 5)
        assert env.term_signals()["mug_place"] == 1 and not env.is_success()  # mug placed, lid open

        _set_joint(env, "coffee_machine", "lid_hinge", 0.0)
        _set_free(env, "mug", area + machine[:3, :3] @ [0.03, 0.0, 0.0] + [0, 0, 0.001], yaw - np.pi / 2)
        _settle(env)
        assert env.term_signals()["mug_place"] == 1 and env.is_success()  # 3 cm off the plate's centre: MimicGen tests no position

        edge = area + machine[:3, :3] @ [COFFEE.mug_plate_half[0], 0.0, 0.0]
        _set_free(env, "mug", edge + [0, 0, 0.001], yaw - np.pi / 2)
        _settle(env)
        tilt = np.degrees(np.arccos(env.object_pose("mug")[2, 2]))
        assert tilt > 2.6 and env.term_signals()["mug_place"] == 0 and not env.is_success()  # half off the plate: tilted

        _set_free(env, "mug", area + [0, 0, 0.02], yaw - np.pi / 2)
        assert not mug_placed(env.env)  # upright above the plate, not touching it
    finally:
        env.close()


@pytest.mark.sim
@pytest.mark.slow
def test_collect_one_demo_replays_to_success(tmp_path):
    out = tmp_path / "coffee_preparation_d0.hdf5"
    states, actions, xml, signals = collect_demo("coffee_preparation_d0", out)
    signals = {k: signals[k] for k in ("mug_grasp", "mug_place", "drawer_open", "pod_grasp")}
    firsts = [int(np.argmax(signals[k] > 0)) for k in ("mug_grasp", "mug_place", "drawer_open", "pod_grasp")]
    assert all(signals[k].any() for k in signals) and firsts == sorted(firsts)  # subtasks happen in order
    assert replays_to_success("coffee_preparation_d0", states, actions, xml)
