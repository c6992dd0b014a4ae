"""Pose transforms that carry a source segment into a new scene.

``object_centric``: MimicGen's; poses keep their pose relative to the reference object.
``grasp_relative``: HybridGen's (paper Eq. 4): the *grasped* object keeps its pose relative to
the target object, and the end-effector keeps the grasp it has *now*::

    T_W^E = T_W^O (T_W'^O')^-1 T_W'^G' T_G^E

so a source segment is usable whatever grasp it was recorded with ("free subtask selection").
"""

from __future__ import annotations

import numpy as np

from .. import geometry as G


def object_centric(poses: np.ndarray, src_ref: np.ndarray, cur_ref: np.ndarray) -> np.ndarray:
    """T_new = T_W^O (T_W'^O')^-1 T_src for every pose."""
    return G.transform_relative(poses, src_ref, cur_ref)


def relative_grasp(target_obj: np.ndarray, grasped_obj: np.ndarray) -> np.ndarray:
    """T_O^G = (T_W^O)^-1 T_W^G: where the held object is, seen from the target object."""
    return G.pose_inv(target_obj) @ grasped_obj


def grasp_relative(
    src_targets: np.ndarray,
    src_eef_at_start: np.ndarray,
    src_grasped_at_start: np.ndarray,
    src_ref: np.ndarray,
    cur_ref: np.ndarray,
    cur_eef: np.ndarray,
    cur_grasped: np.ndarray,
) -> np.ndarray:
    """Eq. 4 applied to commanded (target) poses.

    A source target pose implies a grasped-object pose through the source's own grasp
    T_E'^G' (measured at the segment start, rigid while held): T_W'^G'(t) = T_tgt(t) T_E'^G'.
    That object pose is moved with the target object, then the current grasp T_G^E is applied.
    """
    src_grasp = G.pose_inv(src_eef_at_start) @ src_grasped_at_start  # T_E'^G'
    cur_grasp = G.pose_inv(cur_grasped) @ cur_eef  # T_G^E
    src_obj_traj = np.asarray(src_targets) @ src_grasp  # T_W'^G'(t)
    return cur_ref @ G.pose_inv(src_ref) @ src_obj_traj @ cur_grasp


def grasp_drift(eef: np.ndarray, grasped: np.ndarray, closed: np.ndarray) -> tuple[float, float]:
    """Largest change of the grasp T_E^G over the closed-gripper steps, from the first: (m, rad).

    Eq. 4 assumes the held object is rigid in the hand. A source in which it slid or swung
    (a lucky success) breaks that assumption: its object path cannot be re-created by moving
    the hand, so such segments are poor sources for the grasp-relative transform.
    """
    idx = np.flatnonzero(np.asarray(closed, dtype=bool))
    if len(idx) < 2:
        return 0.0, 0.0
    g = G.pose_inv(np.asarray(eef)[idx]) @ np.asarray(grasped)[idx]
    dp = np.linalg.norm(g[:, :3, 3] - g[0, :3, 3], axis=1).max()
    rel = np.einsum("ji,njk->nik", g[0, :3, :3], g[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return float(dp), float(np.arccos(cos).max())


def symmetric_frames(frame: np.ndarray, n: int) -> np.ndarray:
    """(n, 4, 4): ``frame`` turned by 360 j / n deg about its own z axis, j = 0..n-1 (j = 0 first).

    For an object that fits the same in each (a square peg: n = 4), all are valid frames for a
    segment recorded relative to it; the turn a segment asks of the hand is then at most 180 / n deg
    about z instead of up to 180.
    """
    turns = np.repeat(np.eye(4)[None], n, axis=0)
    for j in range(1, n):
        turns[j, :3, :3] = G.rot_z(2.0 * np.pi * j / n)
    out = np.asarray(frame, dtype=float) @ turns
    out[0] = frame  # the pose itself, bit for bit: n = 1 changes nothing
    return out


def least_stitch(first_targets: np.ndarray, eef_now: np.ndarray) -> int:
    """Index of the candidate whose first target asks the hand now for the smallest turn.

    A large turn of the held object is what fails (Square D1 traces: success falls from 87 % under
    30 deg to 44 % over 90 deg; the stitch's length matters little); position breaks near-ties.
    """
    return int(np.argmin([G.pose_distance(t, eef_now, rot_weight=10.0) for t in first_targets]))
