"""The sample calls every loaded program must pass: keypoint samples x grasp-helper values.

A function that is well-behaved only while ``get_grasping_cost_by_keypoint_idx`` returns
0 (a branch taken when it returns 1 hangs) would pass a single call; so each function is
called on two keypoint samples with several helper tables: all 0, all 1, "holding" each
grasp keypoint (0 there, 1 elsewhere, as the planner binds it), each index the helper is
called with set alone to 1, and two alternating patterns.
"""

from __future__ import annotations

import numpy as np

WORKSPACE_LOW = np.array([-0.3, -0.3, 0.8])  # a table-top box (metres) for sample keypoints
WORKSPACE_HIGH = np.array([0.3, 0.3, 1.1])
SEEDS = (0, 1)
MAX_VARIANTS = 12


def sample_inputs(num_keypoints: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An end-effector position and ``num_keypoints`` keypoints inside the workspace box."""
    rng = np.random.default_rng(seed)
    kp = rng.uniform(WORKSPACE_LOW, WORKSPACE_HIGH, size=(max(int(num_keypoints), 1), 3))
    ee = rng.uniform(WORKSPACE_LOW, WORKSPACE_HIGH)
    return ee, kp


def grasp_variants(num_keypoints: int, grasp_keypoints: tuple[int, ...] = (),
                   helper_indices: tuple[int, ...] = ()) -> list[tuple[str, np.ndarray]]:
    """(label, helper table) pairs; the first is all zeros (the costs ``check`` prints)."""
    k = max(int(num_keypoints), 1)
    out = [("helper 0", np.zeros(k)), ("helper 1", np.ones(k)),
           ("helper 0/1 alternating", (np.arange(k) % 2).astype(float)),
           ("helper 1/0 alternating", 1.0 - (np.arange(k) % 2))]
    for g in sorted({g for g in grasp_keypoints if 0 <= g < k}):
        t = np.ones(k)
        t[g] = 0.0
        out.append((f"holding keypoint {g}", t))
    for h in sorted({h for h in helper_indices if 0 <= h < k}):
        t = np.zeros(k)
        t[h] = 1.0
        out.append((f"helper 1 at keypoint {h} only", t))
    seen, unique = set(), []
    for label, t in out:
        key = t.tobytes()
        if key not in seen:
            seen.add(key)
            unique.append((label, t))
    return unique[:MAX_VARIANTS]
