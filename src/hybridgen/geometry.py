"""SE(3) pose maths in pure numpy: the shared language of every stage.

Poses are 4x4 homogeneous matrices (float64). Quaternions are explicit about their
order: MuJoCo uses ``wxyz``, robosuite observations use ``xyzw``.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def make_pose(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """4x4 pose from a position (3,) and a rotation matrix (3, 3); batched over leading dims."""
    pos = np.asarray(pos, dtype=float)
    rot = np.asarray(rot, dtype=float)
    out = np.zeros(pos.shape[:-1] + (4, 4))
    out[..., :3, :3] = rot
    out[..., :3, 3] = pos
    out[..., 3, 3] = 1.0
    return out


def pose_inv(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, exact (transpose, not a general matrix inverse)."""
    pose = np.asarray(pose, dtype=float)
    rot_t = np.swapaxes(pose[..., :3, :3], -1, -2)
    pos = -(rot_t @ pose[..., :3, 3:4])[..., 0]
    return make_pose(pos, rot_t)


def quat_wxyz_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion; normalises first."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def mat_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternion with w >= 0 of a single rotation matrix (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s])
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array([(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s])
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = np.array([(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = np.array([(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def axisangle_to_mat(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotation vector (axis * angle) to matrix."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(rotvec))
    if angle < _EPS:
        return np.eye(3) + skew(rotvec)
    k = skew(rotvec / angle)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def mat_to_axisangle(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix, stable near 0 and pi (via the quaternion)."""
    q = mat_to_quat_wxyz(r)
    s = np.linalg.norm(q[1:])
    if s < _EPS:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(s, q[0])
    return q[1:] / s * angle


def rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_angle(r1: np.ndarray, r2: np.ndarray) -> float:
    """Geodesic angle in [0, pi] between two rotations (via the quaternion: exact near 0)."""
    q = mat_to_quat_wxyz(np.asarray(r1).T @ np.asarray(r2))
    return float(2.0 * np.arctan2(np.linalg.norm(q[1:]), abs(q[0])))


def pose_distance(a: np.ndarray, b: np.ndarray, rot_weight: float = 1.0) -> float:
    """Position distance (m) plus weighted geodesic angle (rad): MimicGen's selection metric."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3]) + rot_weight * rotation_angle(a[:3, :3], b[:3, :3]))


def transform_relative(poses: np.ndarray, src_frame: np.ndarray, new_frame: np.ndarray) -> np.ndarray:
    """Move poses rigidly with a frame: new_frame @ inv(src_frame) @ pose.

    This is MimicGen's object-centric transform: every pose keeps its pose relative to
    the frame (the reference object) when the frame moves from ``src_frame`` to ``new_frame``.
    """
    return new_frame @ pose_inv(src_frame) @ np.asarray(poses, dtype=float)


def interpolate_poses(start: np.ndarray, end: np.ndarray, num_steps: int) -> np.ndarray:
    """``num_steps`` poses strictly between start and end (endpoints excluded).

    Linear in position; rotation about the fixed axis of start->end, split evenly.
    Rotations under 0.05 rad are not interpolated (the end rotation is used), as in MimicGen.
    """
    if num_steps <= 0:
        return np.zeros((0, 4, 4))
    fracs = np.arange(1, num_steps + 1) / (num_steps + 1)
    pos = start[:3, 3] + fracs[:, None] * (end[:3, 3] - start[:3, 3])
    delta = mat_to_axisangle(end[:3, :3] @ start[:3, :3].T)
    if np.linalg.norm(delta) < 0.05:
        rots = np.repeat(end[None, :3, :3], num_steps, axis=0)
    else:
        rots = np.stack([axisangle_to_mat(f * delta) @ start[:3, :3] for f in fracs])
    return make_pose(pos, rots)


def slerp_rot(r0: np.ndarray, r1: np.ndarray, t: float) -> np.ndarray:
    """Geodesic interpolation between two rotations, t in [0, 1]."""
    delta = mat_to_axisangle(r1 @ r0.T)
    return axisangle_to_mat(t * delta) @ r0
