"""Pose maths properties (pure numpy)."""

import numpy as np
import pytest

from hybridgen import geometry as G


def _random_pose(rng):
    rot = G.axisangle_to_mat(rng.normal(size=3))
    return G.make_pose(rng.normal(size=3), rot)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def test_inverse_is_two_sided(rng):
    for _ in range(20):
        T = _random_pose(rng)
        np.testing.assert_allclose(T @ G.pose_inv(T), np.eye(4), atol=1e-12)
        np.testing.assert_allclose(G.pose_inv(T) @ T, np.eye(4), atol=1e-12)


def test_inverse_of_composition(rng):
    A, B = _random_pose(rng), _random_pose(rng)
    np.testing.assert_allclose(G.pose_inv(A @ B), G.pose_inv(B) @ G.pose_inv(A), atol=1e-12)


def test_axisangle_round_trip_including_near_pi(rng):
    vecs = [rng.normal(size=3) for _ in range(20)] + [np.array([np.pi - 1e-7, 0, 0]), np.array([0, 0, 1e-9])]
    for v in vecs:
        ang = np.linalg.norm(v)
        v = v if ang <= np.pi else v / ang * (2 * np.pi - ang) * -1
        R = G.axisangle_to_mat(v)
        np.testing.assert_allclose(G.axisangle_to_mat(G.mat_to_axisangle(R)), R, atol=1e-9)


def test_quaternion_round_trip_and_order(rng):
    for _ in range(20):
        R = G.axisangle_to_mat(rng.normal(size=3))
        q = G.mat_to_quat_wxyz(R)
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(G.quat_wxyz_to_mat(q), R, atol=1e-12)
        np.testing.assert_allclose(G.xyzw_to_wxyz(G.wxyz_to_xyzw(q)), q)


def test_rotation_angle_is_geodesic():
    assert G.rotation_angle(np.eye(3), G.rot_z(0.3)) == pytest.approx(0.3, abs=1e-12)
    assert G.rotation_angle(np.eye(3), G.rot_z(np.pi)) == pytest.approx(np.pi, abs=1e-7)


def test_interpolation_excludes_endpoints_and_is_even(rng):
    A, B = _random_pose(rng), _random_pose(rng)
    mids = G.interpolate_poses(A, B, 5)
    assert mids.shape == (5, 4, 4)
    steps = np.diff(np.concatenate([A[None, :3, 3], mids[:, :3, 3], B[None, :3, 3]]), axis=0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), np.linalg.norm(B[:3, 3] - A[:3, 3]) / 6, atol=1e-12)
    total = G.rotation_angle(A[:3, :3], B[:3, :3])
    angles = [G.rotation_angle(A[:3, :3], m[:3, :3]) for m in mids]
    np.testing.assert_allclose(angles, total * np.arange(1, 6) / 6, atol=1e-9)


def test_small_rotation_is_not_interpolated():
    A = np.eye(4)
    B = G.make_pose([0.1, 0, 0], G.rot_z(0.01))
    mids = G.interpolate_poses(A, B, 3)
    for m in mids:
        np.testing.assert_allclose(m[:3, :3], B[:3, :3])


def test_transform_keeps_pose_relative_to_frame(rng):
    poses = np.stack([_random_pose(rng) for _ in range(30)])
    src, new = _random_pose(rng), _random_pose(rng)
    moved = G.transform_relative(poses, src, new)
    rel_before = G.pose_inv(src) @ poses
    rel_after = G.pose_inv(new) @ moved
    assert np.abs(rel_before - rel_after).max() < 1e-9


def test_pose_distance_adds_position_and_angle():
    A = np.eye(4)
    B = G.make_pose([0.03, 0.04, 0], G.rot_z(0.5))
    assert G.pose_distance(A, B) == pytest.approx(0.05 + 0.5, abs=1e-12)
