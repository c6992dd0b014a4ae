"""Offline labels of real scripted demos beyond Square: an R run before the D run of every subtask."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sim

# one, four and five subtasks; the last with a drawer and a hooked handle
TASKS = ("threading_d0", "nut_assembly_d0", "coffee_preparation_d0")


@pytest.fixture(scope="module", params=TASKS)
def demo(request):
    from hybridgen.sim import make_env
    from hybridgen.sources.collect import collect_one

    env = make_env(request.param)
    ep = next((ep for seed in range(3) if (ep := collect_one(env, seed)).success), None)
    assert ep is not None, f"the scripted {request.param} expert failed 3 times"
    yield env, ep
    env.close()


def record_of(ep):
    from hybridgen.segmentation import DemoRecord

    return DemoRecord(
        eef_pose=np.asarray(ep.eef_pose), object_poses={k: np.asarray(v) for k, v in ep.object_poses.items()},
        gripper_action=np.asarray(ep.gripper_action).reshape(-1), states=np.asarray(ep.states), model_xml=ep.model_xml,
        name="demo_0", signals={k: np.asarray(v) for k, v in ep.signals.items()},
    )


def test_every_subtask_has_an_r_run_before_its_d_run(demo) -> None:
    from hybridgen.segmentation import FAMILY_EXTENTS, PhysicsLabelConfig, spans
    from hybridgen.segmentation.analyze import physics_labels
    from hybridgen.segmentation.physics import SubtaskProbe, probe_distance

    env, ep = demo
    rec, task, cfg = record_of(ep), env.task, PhysicsLabelConfig()
    res = physics_labels(rec, task)
    bounds = res.detail["subtasks"]
    assert len(bounds) == len(task.subtasks) and bounds[0][0] == 0 and bounds[-1][1] == len(rec)
    counts = []
    for k, (s, e) in enumerate(bounds):
        runs = [(lab, a, b) for lab, a, b in spans(res.labels[s:e])]
        kinds = "".join(lab for lab, _, _ in runs)
        assert kinds in ("RD", "DRD"), f"subtask {k} [{s}:{e}) labelled {runs}"
        _, a, b = next(r for r in runs if r[0] == "R")
        counts.append((b - a, e - s))
        assert b - a >= cfg.min_r_span
        assert len(set(rec.gripper_action[s + a: s + b])) == 1  # no grasp or release inside an R run
        mover = task.held_in(k)
        margin = cfg.contact_margin if mover else cfg.approach_margin
        gap = probe_distance(rec, SubtaskProbe(s, e, task.subtasks[k].object_ref, mover), FAMILY_EXTENTS[task.family])
        assert (gap[a:b] > margin).all() and gap[b] <= margin  # R is free space; D starts at the contact entry
    print(task.name, "R steps / subtask steps:", counts)


def test_model_extents_match_the_family_table(demo) -> None:
    from hybridgen.segmentation import family_extents
    from hybridgen.segmentation.replay import model_extents

    env, ep = demo
    table = family_extents(env.task.family)
    boxes = model_extents(env, sorted(table), np.asarray(ep.states[0]), ep.model_xml)
    for name in table:
        np.testing.assert_allclose(boxes[name].center, table[name].center, atol=1e-3, err_msg=name)
        np.testing.assert_allclose(boxes[name].half, table[name].half, atol=1e-3, err_msg=name)


def test_snapped_boundaries_start_every_later_subtask_with_its_r_run(demo) -> None:
    """--snap-boundaries on real labels: whatever offset the boundary draws, the next subtask opens with R."""
    from hybridgen.segmentation.analyze import physics_labels
    from hybridgen.segmentation.boundaries import snap_to_runs

    env, ep = demo
    rec, task = record_of(ep), env.task
    res = physics_labels(rec, task)
    lab = np.asarray(res.labels, dtype="S1")
    ends = [b for _, b in res.detail["subtasks"]]
    for pick in (0, 1):  # the smallest and the largest offset of every boundary
        cut = [e + task.subtasks[k].term_offset_range[pick] for k, e in enumerate(ends[:-1])]
        edges = [0, *cut, len(rec)]
        snapped = snap_to_runs(list(zip(edges[:-1], edges[1:])), lab)
        assert snapped[0][0] == 0 and snapped[-1][1] == len(rec)
        assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(snapped, snapped[1:]))
        assert [lab[a] for a, _ in snapped[1:]] == [b"R"] * (len(snapped) - 1), (task.name, pick, snapped)
