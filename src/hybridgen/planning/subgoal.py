"""Sub-goal constraints at the end of a replanned run: where a stage's grasp or release happens.

A model may leave a grasp or release inside a plannable run (the paper's prompt calls grasping
a skill); the planned approach then ends at the source's pose of that event, transformed into
the new scene. The stage's sub-goal constraints say where that end must be relative to the
keypoints (the hand at the nut handle, the nut 5 cm down the peg). The end is kept when they
hold (summed cost <= ``tol``); otherwise it is moved by the smallest translation that brings the
cost to ``tol``, at most ``max_shift``. The source's orientation is kept: it is what makes the
expert's grasp work, and the sub-goal costs the prompt asks for are about positions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from .. import geometry as G

Subgoal = Callable[[np.ndarray, np.ndarray], float]


@dataclass(frozen=True)
class SubgoalResult:
    """The end pose to use, the sub-goal cost there before and after, and how far the end moved (m)."""

    goal: np.ndarray
    cost_before: float
    cost_after: float
    shift: float

    @property
    def refined(self) -> bool:
        return self.shift > 0.0

    def met(self, tol: float) -> bool:
        return self.cost_after <= tol * (1 + 1e-6) + 1e-12  # the shortest move lands on tol itself


def keypoints_at(goal: np.ndarray, keypoints: np.ndarray, moving: Sequence[int], hand: np.ndarray,
                 ee_index: int | None) -> np.ndarray:
    """Keypoints with the hand at ``goal``: those in ``moving`` ride rigidly with the hand from ``hand``."""
    kp = np.array(keypoints, dtype=float, copy=True)
    idx = [int(i) for i in moving]
    if idx:
        to_goal = goal @ G.pose_inv(hand)
        kp[idx] = kp[idx] @ to_goal[:3, :3].T + to_goal[:3, 3]
    if ee_index is not None and 0 <= ee_index < len(kp):
        kp[ee_index] = goal[:3, 3]
    return kp


def subgoal_cost(subgoals: Sequence[Subgoal], goal: np.ndarray, keypoints: np.ndarray, moving: Sequence[int],
                 hand: np.ndarray, ee_index: int | None) -> float:
    """Summed sub-goal cost with the hand at ``goal`` (a program's functions take (end_effector, keypoints))."""
    kp = keypoints_at(goal, keypoints, moving, hand, ee_index)
    return float(sum(float(c(goal[:3, 3].copy(), kp)) for c in subgoals))


def refine_goal(goal: np.ndarray, subgoals: Sequence[Subgoal], keypoints: np.ndarray, moving: Sequence[int],
                hand: np.ndarray, ee_index: int | None = 0, tol: float = 0.02, max_shift: float = 0.03) -> SubgoalResult:
    """The run's end moved (translation only) to satisfy its stage's sub-goal constraints (see module doc).

    Two small SLSQP solves over the translation d (|d| <= ``max_shift``): the lowest cost
    reachable, then, if that meets ``tol``, the shortest d that still meets it. An end that
    cannot be brought to ``tol`` within the cap gets the lowest-cost end found (``met`` False).
    """
    goal = np.asarray(goal, dtype=float)
    if not subgoals:
        return SubgoalResult(goal, 0.0, 0.0, 0.0)

    def at(d: np.ndarray) -> np.ndarray:
        g = goal.copy()
        g[:3, 3] += d
        return g

    def cost(d: np.ndarray) -> float:
        return subgoal_cost(subgoals, at(d), keypoints, moving, hand, ee_index)

    c0 = cost(np.zeros(3))
    if c0 <= tol:
        return SubgoalResult(goal, c0, c0, 0.0)
    ball = {"type": "ineq", "fun": lambda d: max_shift**2 - float(d @ d)}
    low = minimize(cost, np.zeros(3), method="SLSQP", constraints=[ball], options={"maxiter": 60, "ftol": 1e-9})
    d_low = _clip(np.asarray(low.x, dtype=float), max_shift)
    c_low = cost(d_low)
    if c_low >= c0:
        return SubgoalResult(goal, c0, c0, 0.0)
    if c_low <= tol:
        meets = {"type": "ineq", "fun": lambda d: tol - cost(d)}
        short = minimize(lambda d: float(d @ d), d_low, method="SLSQP", constraints=[meets, ball],
                         options={"maxiter": 60, "ftol": 1e-12})
        d_short = _clip(np.asarray(short.x, dtype=float), max_shift)
        c_short = cost(d_short)
        if c_short <= tol * (1 + 1e-3) and np.linalg.norm(d_short) < np.linalg.norm(d_low):
            d_low, c_low = d_short, c_short
    return SubgoalResult(at(d_low), c0, c_low, float(np.linalg.norm(d_low)))


def _clip(d: np.ndarray, max_shift: float) -> np.ndarray:
    n = float(np.linalg.norm(d))
    return d * (max_shift / n) if n > max_shift else d
