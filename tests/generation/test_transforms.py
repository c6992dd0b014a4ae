"""Grasp-relative transform (paper Eq. 4) and the relative grasp pose used by GRT."""

import numpy as np

from hybridgen import geometry as G
from hybridgen.generation.transforms import grasp_relative, object_centric, relative_grasp


def _pose(rng):
    return G.make_pose(rng.normal(size=3), G.axisangle_to_mat(rng.normal(size=3)))


def test_held_object_keeps_its_pose_relative_to_target_object():
    rng = np.random.default_rng(1)
    src_targets = np.stack([_pose(rng) for _ in range(20)])
    src_eef, src_obj = _pose(rng), _pose(rng)  # source grasp at segment start
    src_ref, cur_ref = _pose(rng), _pose(rng)
    cur_eef, cur_obj = _pose(rng), _pose(rng)  # a different grasp now
    out = grasp_relative(src_targets, src_eef, src_obj, src_ref, cur_ref, cur_eef, cur_obj)
    src_grasp = G.pose_inv(src_eef) @ src_obj
    cur_grasp = G.pose_inv(cur_eef) @ cur_obj
    # the object the new targets imply (with the current grasp) sits, relative to the new
    # target object, exactly where the source's implied object sat relative to the old one
    implied_new = out @ cur_grasp
    implied_src = src_targets @ src_grasp
    assert np.abs(G.pose_inv(cur_ref) @ implied_new - G.pose_inv(src_ref) @ implied_src).max() < 1e-9


def test_same_grasp_reduces_to_object_centric():
    rng = np.random.default_rng(2)
    src_targets = np.stack([_pose(rng) for _ in range(5)])
    eef, obj = _pose(rng), _pose(rng)
    src_ref, cur_ref = _pose(rng), _pose(rng)
    offset = _pose(rng)  # move the whole grasp rigidly: same eef-object relation
    out = grasp_relative(src_targets, eef, obj, src_ref, cur_ref, offset @ eef, offset @ obj)
    assert np.abs(out - object_centric(src_targets, src_ref, cur_ref)).max() < 1e-9


def test_relative_grasp_is_invariant_to_moving_both_objects():
    rng = np.random.default_rng(3)
    tgt, held, move = _pose(rng), _pose(rng), _pose(rng)
    assert np.abs(relative_grasp(tgt, held) - relative_grasp(move @ tgt, move @ held)).max() < 1e-9
