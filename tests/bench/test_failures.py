"""bench/failures.py's per-attempt causes, on hand-made records: a lid sweep after the release is not a drop;
the hand at the release is measured against the source's hand at its own release, from the target object."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from bench import failures
from hybridgen.tasks import get_task


def _poses(xyz: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(xyz), 1, 1))
    out[:, :3, 3] = xyz
    return out


def _coffee_record(slip_at: int | None):
    """40 steps: subtask 0 (0-9, closes at 5), carry 10-29 with the pod in the hand, release at 30, re-close at 34."""
    t = np.arange(40)
    hand = np.stack([0.01 * t, np.zeros(40), np.full(40, 0.9)], axis=1)
    pod = hand - [0, 0, 0.005]
    pod[30:] = pod[29]  # left in the holder at the release; the hand moves on
    if slip_at is not None:
        pod[slip_at:30] = pod[slip_at]  # the pod stays behind while the hand carries on, fingers closed
    grip = np.where((t >= 5) & (t < 30) | (t >= 34), 1.0, -1.0)
    target = hand.copy()
    target[30] += [0.02, 0, 0]  # the hand 2 cm behind its target at the release
    return SimpleNamespace(eef_pose=_poses(hand), target_pose=_poses(target), gripper_action=grip[:, None],
                           object_poses={"coffee_pod": _poses(pod), "coffee_machine": _poses(np.zeros((40, 3)))})


def test_a_closing_after_the_release_is_not_a_drop() -> None:
    task = get_task("coffee_d1")
    bounds = [(0, 10), (10, 40)]
    assert failures._dropped(_coffee_record(None), task, bounds) is None
    assert failures._dropped(_coffee_record(12), task, bounds) == 1  # 17 steps x 1 cm behind: > 3 cm


def test_lag_at_release_reads_the_first_opening_of_the_last_subtask() -> None:
    task = get_task("coffee_d1")
    lag = failures._lag_at_release(_coffee_record(None), task, [(0, 10), (10, 40)])
    assert abs(lag - 0.02) < 1e-9
    assert failures._first_closed_run(_coffee_record(None).gripper_action.ravel(), 10, 40) == (10, 30)


def test_hand_vs_source_compares_the_two_releases_in_the_target_frame() -> None:
    task = get_task("coffee_d1")
    ep = _coffee_record(None)
    prev = task.subtasks[0].term_signal
    src = _coffee_record(None)  # the same record, its hand 6 mm further along machine y at its release
    src.eef_pose = src.eef_pose.copy()
    src.eef_pose[30, 1, 3] += 0.006
    src.signals = {prev: (np.arange(40) >= 10).astype(float)}
    machine = np.tile(np.eye(4), (40, 1, 1))
    machine[:, :3, 3] = [0.5, 0.0, 0.0]  # the source's machine elsewhere: only the hand relative to it counts
    src.object_poses = {**src.object_poses, "coffee_machine": machine}
    src.eef_pose[:, 0, 3] += 0.5
    d = failures._hand_vs_source(ep, task, src, [(0, 10), (10, 40)])
    assert abs(d - 0.006) < 1e-9
    src.signals = {prev: np.zeros(40)}  # the source's previous subtask never ended: nothing to compare
    assert np.isnan(failures._hand_vs_source(ep, task, src, [(0, 10), (10, 40)]))


def test_ref_change_reads_the_turn_and_shift_of_the_reference_object() -> None:
    task = get_task("coffee_d1")
    ep = _coffee_record(None)
    turned = ep.object_poses["coffee_machine"].copy()
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    turned[:, :2, :2] = [[c, -s], [s, c]]
    turned[:, :3, 3] = [0.1, 0.0, 0.0]
    ep.object_poses["coffee_machine"] = turned
    src = SimpleNamespace(object_poses={"coffee_machine": _poses(np.zeros((5, 3)))})
    turn, shift = failures._ref_change(ep, task, src, 10)
    assert abs(turn - 40.0) < 1e-6 and abs(shift - 0.1) < 1e-9


def test_result_line_names_only_the_sides_that_ran() -> None:
    rows = [{"success": True, "cause": None}, {"success": False, "cause": failures.CAUSES[4]},
            {"success": False, "cause": failures.CAUSES[3]}, {"success": False, "cause": failures.CAUSES[2]}]
    assert failures.result_line({"mimicgen": rows}) == "mg_success=0.250 mg_dropped=2 mg_placed_off=1"
    both = failures.result_line({"hybridgen": rows[:1], "mimicgen": rows})
    assert both == "hg_success=1.000 mg_success=0.250 hg_dropped=0 mg_dropped=2 hg_placed_off=0 mg_placed_off=1"


def test_catch_up_gives_both_sides_compares_catch_up_execution() -> None:
    from bench.compare import ROWS

    paper = failures.side_configs("coffee_preparation_d1", 0)
    assert paper["mimicgen"].execution == ROWS["mg_paper"].execution and paper["hybridgen"].execution == ROWS["hg_paper"].execution
    cu = failures.side_configs("coffee_preparation_d1", 0, catch_up=60)
    for side in ("mimicgen", "hybridgen"):
        assert cu[side].execution == ROWS[f"{side[:1]}g_catch_up"].execution and cu[side].execution.catch_up == 60
    assert cu["hybridgen"].replan == "none" and cu["mimicgen"].seed == 0
