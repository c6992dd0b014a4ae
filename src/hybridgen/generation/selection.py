"""Source-segment selection strategies (MimicGen's random / nearest object / nearest robot)."""

from __future__ import annotations

import numpy as np

from .. import geometry as G
from ..errors import ConfigError


def select_source(
    strategy: str,
    rng: np.random.Generator,
    candidates: list[np.ndarray],
    current: np.ndarray,
    top_k: int = 3,
    extra: np.ndarray | None = None,
) -> int:
    """Index of the chosen candidate.

    ``candidates[i]`` is the pose that strategy compares for source i (the reference
    object's pose at the segment start, or the eef pose there); ``current`` is the same
    quantity now. Nearest strategies pick uniformly among the ``top_k`` closest
    (distance = position + geodesic angle, plus ``extra[i]`` when given).
    """
    n = len(candidates)
    if n == 0:
        raise ConfigError("no source segments to select from")
    if strategy == "random":
        return int(rng.integers(n))
    if strategy not in ("nearest_object", "nearest_robot", "grt"):
        raise ConfigError(f"unknown selection strategy {strategy!r}")
    d = np.array([G.pose_distance(c, current) for c in candidates])
    if extra is not None:
        d = d + np.asarray(extra, dtype=float)
    k = min(top_k, n)
    best = np.argsort(d, kind="stable")[:k]
    return int(best[rng.integers(k)])
