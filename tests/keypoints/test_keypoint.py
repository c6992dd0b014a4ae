"""The one keypoint type: its point rides rigidly with its body, and nothing else moves it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hybridgen.errors import KeypointError
from hybridgen.keypoints.keypoint import END_EFFECTOR, Keypoint, end_effector_index, env_poses, world_points

SEEDS = range(25)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _rigid(rng: np.random.Generator, reach: float = 2.0) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = _rotation(rng), rng.uniform(-reach, reach, 3)
    return pose


@pytest.mark.parametrize("seed", SEEDS)
def test_a_keypoint_moves_rigidly_with_its_body(seed):
    rng = np.random.default_rng(seed)
    kp = Keypoint(1, "nut", rng.uniform(-0.2, 0.2, 3), "handle")
    pose, move = _rigid(rng), _rigid(rng)
    before = kp.world({"nut": pose})
    after = kp.world({"nut": move @ pose})
    assert np.abs(after - (move[:3, :3] @ before + move[:3, 3])).max() < 1e-9
    # distances between points on one body are what a rigid move keeps
    other = Keypoint(2, "nut", rng.uniform(-0.2, 0.2, 3))
    gap = np.linalg.norm(other.world({"nut": pose}) - before)
    assert abs(np.linalg.norm(other.world({"nut": move @ pose}) - after) - gap) < 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_moving_one_body_leaves_the_others_keypoints_put(seed):
    rng = np.random.default_rng(seed)
    kps = [Keypoint(0, END_EFFECTOR, (0, 0, 0)), Keypoint(1, "nut", rng.normal(size=3) * 0.1),
           Keypoint(2, "peg", rng.normal(size=3) * 0.1)]
    poses = {END_EFFECTOR: _rigid(rng), "nut": _rigid(rng), "peg": _rigid(rng)}
    before = world_points(kps, poses)
    after = world_points(kps, {**poses, "nut": _rigid(rng) @ poses["nut"]})
    assert np.array_equal(before[[0, 2]], after[[0, 2]])
    assert np.allclose(before[0], poses[END_EFFECTOR][:3, 3], atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_list_helper_is_the_same_code_as_one_keypoint(seed):
    rng = np.random.default_rng(seed)
    kps = [Keypoint(i, b, rng.normal(size=3)) for i, b in enumerate(["a", "b", "a", END_EFFECTOR])]
    poses = {b: _rigid(rng) for b in ("a", "b", END_EFFECTOR)}
    got = world_points(kps, poses)
    assert got.shape == (4, 3)
    assert all(np.array_equal(got[i], k.world(poses)) for i, k in enumerate(kps))
    assert world_points([], poses).shape == (0, 3)


def test_a_body_without_a_pose_names_the_keypoint():
    with pytest.raises(KeypointError, match=r"keypoint 4: no pose for its body 'lid'"):
        Keypoint(4, "lid", (0, 0, 0)).world({"nut": np.eye(4)})


@pytest.mark.parametrize("point", [(0.0, 1.0), (0.0, 0.0, 0.0, 1.0), (0.0, float("nan"), 0.0)])
def test_a_point_is_three_finite_numbers(point):
    with pytest.raises(KeypointError, match="keypoint 3"):
        Keypoint(3, "nut", point)


def test_keypoints_are_values_that_pickle():
    k = Keypoint(np.int64(2), "nut", np.array([0.054, 0.0, -1e-17]), "handle")
    assert k.index == 2 and type(k.index) is int and k.point == (0.054, 0.0, -1e-17)
    assert k == Keypoint(2, "nut", [0.054, 0, -1e-17], "handle") and hash(k) == hash(pickle.loads(pickle.dumps(k)))
    with pytest.raises(AttributeError):
        k.body = "peg"  # frozen


class _FakeEnv:
    def __init__(self, rng: np.random.Generator):
        self.hand, self.bodies, self.asked = _rigid(rng), {"nut": _rigid(rng), "peg": _rigid(rng)}, []

    def eef_pose(self) -> np.ndarray:
        self.asked.append(END_EFFECTOR)
        return self.hand

    def object_pose(self, name: str) -> np.ndarray:
        self.asked.append(name)
        return self.bodies[name]


def test_env_poses_asks_once_per_named_body_and_puts_the_hand_at_the_grip_site():
    env = _FakeEnv(np.random.default_rng(0))
    poses = env_poses(env, ["nut", END_EFFECTOR, "nut"])
    assert env.asked == ["nut", END_EFFECTOR] and set(poses) == {"nut", END_EFFECTOR}
    assert poses[END_EFFECTOR] is env.hand
    hand = np.eye(4)
    assert env_poses(env, [END_EFFECTOR], ee_pose=hand)[END_EFFECTOR] is hand


def test_end_effector_index_is_the_first_hand_keypoint():
    kps = [Keypoint(0, "nut", (0, 0, 0)), Keypoint(1, END_EFFECTOR, (0, 0, 0))]
    assert end_effector_index(kps) == 1 and kps[1].on_hand and not kps[0].on_hand
    assert end_effector_index(kps[:1]) is None
