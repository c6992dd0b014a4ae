"""The tracker's catch-up: a lagging arm gets each target at most twice, within a budget."""

from __future__ import annotations

import numpy as np

from hybridgen import geometry as G
from hybridgen.generation.attempt import _Tracker


class SlowArm:
    """Moves at most ``vmax`` m per step toward the commanded target (no noise)."""

    def __init__(self, vmax: float):
        self.pos, self.vmax, self.goal = np.zeros(3), vmax, np.zeros(3)

    def eef_pose(self) -> np.ndarray:
        return G.make_pose(self.pos, np.eye(3))

    def target_to_action(self, target: np.ndarray, g: float) -> np.ndarray:
        self.goal = target[:3, 3].copy()
        return np.zeros(7)

    def step(self, action, target=None) -> None:
        d = self.goal - self.pos
        n = np.linalg.norm(d)
        self.pos = self.goal.copy() if n <= self.vmax else self.pos + d / n * self.vmax


def _run(catch_up: tuple[int, float]) -> tuple[list[float], SlowArm]:
    arm = SlowArm(0.02)
    issued: list[float] = []

    class Rec:
        def step(self, action, target=None):
            issued.append(float(target[0, 3]))
            arm.step(action)

    targets = np.stack([G.make_pose([0.04 * (i + 1), 0, 0], np.eye(3)) for i in range(10)])
    _Tracker(arm, Rec(), 0.0, np.random.default_rng(0))(targets, 1.0, b"D", catch_up)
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
