"""Seeded K-means and flat-kernel Mean Shift in numpy.

The point sets here are small (thousands of pixels, tens of candidates), so plain
numpy is fast enough and avoids a scikit-learn dependency. Both are deterministic for
a given seed so that the same scene always yields the same numbered keypoints, which
the constraint programs refer to by index.
"""

from __future__ import annotations

import numpy as np

from ..errors import KeypointError


def kmeans(points: np.ndarray, k: int, seed: int = 0, iters: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """K-means++ init then Lloyd iterations; returns (centres (k', D), labels (N,)).

    ``k`` is clipped to the number of distinct points so a small mask still works.
    """
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0:
        raise KeypointError(f"kmeans needs a non-empty (N, D) array, got shape {x.shape}")
    k = int(min(k, len(np.unique(x, axis=0))))
    if k <= 0:
        raise KeypointError(f"kmeans k={k}: expected >= 1")
    rng = np.random.default_rng(seed)
    centres = np.empty((k, x.shape[1]))
    centres[0] = x[rng.integers(len(x))]
    d2 = ((x - centres[0]) ** 2).sum(1)
    for i in range(1, k):
        total = d2.sum()
        idx = rng.choice(len(x), p=d2 / total) if total > 0 else rng.integers(len(x))
        centres[i] = x[idx]
        d2 = np.minimum(d2, ((x - centres[i]) ** 2).sum(1))
    labels = np.full(len(x), -1)
    for _ in range(iters):
        dist = ((x[:, None, :] - centres[None]) ** 2).sum(-1)
        new = dist.argmin(1)
        if np.array_equal(new, labels):
            break
        labels = new
        for j in range(k):
            members = x[labels == j]
            if len(members):
                centres[j] = members.mean(0)
    return centres, labels


def nearest_member(points: np.ndarray, labels: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the member point nearest each centre: a real, on-surface sample, not a mean."""
    out = np.empty(len(centres), dtype=int)
    for j, c in enumerate(centres):
        idx = np.flatnonzero(labels == j)
        if len(idx) == 0:
            idx = np.arange(len(points))
        out[j] = idx[((points[idx] - c) ** 2).sum(1).argmin()]
    return out


def mean_shift(points: np.ndarray, bandwidth: float, max_iter: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Flat-kernel Mean Shift with bin seeding; returns (modes (M, D), labels (N,)).

    Seeds are the centres of occupied bandwidth-sized bins (as scikit-learn's
    ``bin_seeding``); converged modes closer than ``bandwidth`` are merged, keeping the
    one with more support; each point is labelled by its nearest mode.
    """
    x = np.asarray(points, dtype=float)
    if bandwidth <= 0:
        raise KeypointError(f"mean shift bandwidth={bandwidth}: expected > 0 metres")
    if x.ndim != 2 or len(x) == 0:
        raise KeypointError(f"mean shift needs a non-empty (N, D) array, got shape {x.shape}")
    seeds = np.unique(np.round(x / bandwidth), axis=0) * bandwidth
    modes, support = [], []
    for m in seeds:
        for _ in range(max_iter):
            inside = ((x - m) ** 2).sum(1) <= bandwidth**2
            if not inside.any():
                break
            new = x[inside].mean(0)
            done = np.linalg.norm(new - m) < 1e-3 * bandwidth
            m = new
            if done:
                break
        inside = ((x - m) ** 2).sum(1) <= bandwidth**2
        if inside.any():
            modes.append(m)
            support.append(int(inside.sum()))
    order = sorted(range(len(modes)), key=lambda i: (-support[i], tuple(modes[i])))
    kept: list[np.ndarray] = []
    for i in order:
        if all(np.linalg.norm(modes[i] - q) >= bandwidth for q in kept):
            kept.append(modes[i])
    centres = np.array(kept)
    labels = ((x[:, None, :] - centres[None]) ** 2).sum(-1).argmin(1)
    return centres, labels
