"""K-means and Mean Shift: deterministic, and they find the clusters that are there."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import KeypointError
from hybridgen.keypoints.clustering import kmeans, mean_shift, nearest_member


def _blobs(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.5, 0.2]])
    pts = np.concatenate([c + rng.normal(scale=0.01, size=(40, 3)) for c in centres])
    return pts, centres


def test_kmeans_finds_blobs_and_is_seeded():
    pts, centres = _blobs()
    c1, l1 = kmeans(pts, 3, seed=4)
    c2, l2 = kmeans(pts, 3, seed=4)
    assert np.array_equal(l1, l2) and np.allclose(c1, c2)
    dist = np.linalg.norm(c1[:, None] - centres[None], axis=-1).min(1)
    assert dist.max() < 0.01
    assert sorted(np.bincount(l1).tolist()) == [40, 40, 40]


def test_kmeans_clips_k_and_rejects_empty():
    c, labels = kmeans(np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]]), 5)
    assert len(c) == 2 and set(labels.tolist()) == {0, 1}
    with pytest.raises(KeypointError):
        kmeans(np.zeros((0, 3)), 2)


def test_nearest_member_is_a_real_point():
    pts, _ = _blobs()
    c, labels = kmeans(pts, 3, seed=0)
    idx = nearest_member(pts, labels, c)
    for j, i in enumerate(idx):
        assert labels[i] == j
        assert np.linalg.norm(pts[i] - c[j]) == pytest.approx(np.linalg.norm(pts[labels == j] - c[j], axis=1).min())


def test_mean_shift_merges_within_bandwidth():
    pts, centres = _blobs()
    modes, labels = mean_shift(pts, 0.06)
    assert len(modes) == 3
    assert np.linalg.norm(modes[:, None] - centres[None], axis=-1).min(1).max() < 0.01
    assert sorted(np.bincount(labels).tolist()) == [40, 40, 40]
    # a bandwidth larger than the spread merges everything into one mode
    one, _ = mean_shift(pts, 1.0)
    assert len(one) == 1
    # points 5 cm apart merge at 0.06 m, 10 cm apart stay separate
    assert len(mean_shift(np.array([[0, 0, 0], [0.05, 0, 0]], float), 0.06)[0]) == 1
    assert len(mean_shift(np.array([[0, 0, 0], [0.10, 0, 0]], float), 0.06)[0]) == 2
    with pytest.raises(KeypointError):
        mean_shift(pts, 0.0)
