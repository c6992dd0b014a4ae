"""The tracker's catch-up: a lagging arm gets each target at most twice, within a budget."""

from __future__ import annotations

import numpy as np

from hybridgen import geometry as G
from hybridgen.generation.attempt import CatchUp, Servo, _Tracker


class SlowArm:
    """Moves at most ``vmax`` m per step toward the commanded target (no noise)."""

    def __init__(self, vmax: float):
        self.pos, self.vmax, self.goal = np.zeros(3), vmax, np.zeros(3)

    def eef_pose(self) -> np.ndarray:
        return G.make_pose(self.pos, np.eye(3))

    def target_to_action(self, target: np.ndarray, g: float) -> np.ndarray:
        self.goal = target[:3, 3].copy()
        return np.zeros(7)

    def step(self, action) -> None:
        d = self.goal - self.pos
        n = np.linalg.norm(d)
        self.pos = self.goal.copy() if n <= self.vmax else self.pos + d / n * self.vmax

    def is_success(self) -> bool:
        return False


def _run(catch_up: tuple[int, float]) -> tuple[list[float], SlowArm]:
    """Track 10 targets; ``catch_up`` = (budget, tol)."""
    arm = SlowArm(0.02)
    issued: list[float] = []

    class Rec:  # records only: the tracker steps the arm itself
        def record(self, action, target=None):
            issued.append(float(target[0, 3]))

        def record_outcome(self, success):
            return success

    targets = np.stack([G.make_pose([0.04 * (i + 1), 0, 0], np.eye(3)) for i in range(10)])
    _Tracker(arm, Rec(), 0.0, np.random.default_rng(0))(targets, 1.0, b"D", CatchUp(*catch_up))
    return issued, arm


def test_without_catch_up_every_target_is_issued_once_and_the_arm_ends_behind():
    issued, arm = _run((0, 0.0))
    assert np.allclose(issued, 0.04 * np.arange(1, 11))
    assert abs(arm.pos[0] - 0.4) > 0.15  # 2 cm/step behind a 4 cm/step path


def test_catch_up_repeats_each_lagged_target_once_within_budget():
    issued, arm = _run((100, 0.01))
    vals, counts = np.unique(np.round(issued, 6), return_counts=True)
    assert np.allclose(vals, 0.04 * np.arange(1, 11)) and counts.max() == 2  # half speed, never a stall
    assert len(issued) > 10 and abs(arm.pos[0] - 0.4) < abs(_run((0, 0.0))[1].pos[0] - 0.4)
    capped, _ = _run((3, 0.01))
    assert len(capped) == 13  # the budget bounds the extra steps


class LaggingHand:
    """First-order arm (moves ``alpha`` of the way to its target per step) holding an object
    that sits ``bias`` off where the hand's grasp estimate says it is."""

    def __init__(self, alpha: float, bias: np.ndarray):
        self.pos, self.alpha, self.bias, self.goal = np.zeros(3), alpha, bias, np.zeros(3)

    def eef_pose(self) -> np.ndarray:
        return G.make_pose(self.pos, np.eye(3))

    def object_pose(self, name: str) -> np.ndarray:
        return G.make_pose(self.pos + self.bias, np.eye(3))

    def target_to_action(self, target: np.ndarray, g: float) -> np.ndarray:
        self.goal = target[:3, 3].copy()
        return np.zeros(7)

    def step(self, action) -> None:
        self.pos = self.pos + self.alpha * (self.goal - self.pos)

    def is_success(self) -> bool:
        return False


def _hold(bias, gain: float, gripper: float = 1.0, steps: int = 80) -> np.ndarray:
    """Object error from the wanted object position after holding one target."""
    hand = LaggingHand(0.3, np.asarray(bias, dtype=float))

    class Rec:
        def record(self, action, target=None):
            pass

        def record_outcome(self, success):
            return success

    wanted = G.make_pose([0.1, 0.0, 0.0], np.eye(3))
    targets = np.repeat(wanted[None], steps, axis=0)
    servo = Servo(gain, targets, "nut") if gain else None
    _Tracker(hand, Rec(), 0.0, np.random.default_rng(0))(targets, gripper, b"D", None, servo)
    return hand.object_pose("nut")[:3, 3] - wanted[:3, 3]


def test_object_servo_divides_a_held_object_offset_by_one_plus_gain():
    bias = [0.0, 0.01, 0.0]
    assert np.allclose(_hold(bias, 0.0), bias, atol=1e-6)  # open loop: the offset stays
    for gain in (1.0, 2.0):  # P-correction on the object: the residual is bias / (1 + gain)
        assert np.allclose(_hold(bias, gain), np.asarray(bias) / (1 + gain), atol=1e-6)


def test_object_servo_is_off_while_the_gripper_is_open():
    assert np.allclose(_hold([0.0, 0.01, 0.0], 2.0, gripper=-1.0), [0.0, 0.01, 0.0], atol=1e-6)


def test_object_servo_correction_is_clipped():
    from hybridgen.generation.attempt import SERVO_CLIP, _servo_target

    target = G.make_pose([0.0, 0.0, 0.0], G.axisangle_to_mat([0.0, 0.0, 0.3]))
    far = _servo_target(target, G.make_pose([0.5, 0, 0], np.eye(3)), np.eye(4), 2.0)
    near = _servo_target(target, G.make_pose([0.004, 0, 0], np.eye(3)), np.eye(4), 2.0)
    assert abs(far[0, 3] - 2.0 * SERVO_CLIP) < 1e-12 and abs(near[0, 3] - 0.008) < 1e-12
    assert np.allclose(far[:3, :3], target[:3, :3])  # orientation is left to the transform


def test_noise_is_added_only_where_the_tracker_is_told_to():
    """MimicGen's stitch runs noise-free (apply_noise_during_interpolation = false); segments get the noise."""

    actions: list[np.ndarray] = []

    class Rec:
        def record(self, action, target=None):
            actions.append(np.array(action))

        def record_outcome(self, success):
            return success

    targets = np.stack([G.make_pose([0.01 * (i + 1), 0, 0], np.eye(3)) for i in range(5)])
    track = _Tracker(SlowArm(1.0), Rec(), 0.05, np.random.default_rng(0))
    track(targets, 1.0, b"R", noisy=False)
    track(targets, 1.0, b"D")
    quiet, noisy = np.array(actions[:5]), np.array(actions[5:])
    assert np.all(quiet == 0.0)  # SlowArm's action is zeros: nothing was added
    assert np.all(np.abs(noisy[:, :6]) > 0) and np.all(noisy[:, 6] == 0)  # noise on the arm, never the gripper
    assert 0.02 < noisy[:, :6].std() < 0.08
