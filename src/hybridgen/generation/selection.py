"""Source-segment selection strategies: one small class each, in one registry.

Every strategy sees the same three things (as in MimicGen): the end-effector pose now, the
subtask's reference object now (and the held object, if any), and per candidate source the same
poses at its segment start. It returns a distance per candidate, or ``None`` for "any will do";
:func:`select` then picks uniformly among the ``top_k`` nearest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Sequence

import numpy as np

from .. import geometry as G
from ..errors import ConfigError
from .transforms import relative_grasp


@dataclass(frozen=True)
class Poses:
    """The poses a strategy compares: hand, the subtask's reference object, the held object (or None)."""

    eef: np.ndarray
    ref: np.ndarray
    held: np.ndarray | None = None


class Strategy:
    """Base of the registry: ``distances`` (None: uniform) over candidate sources."""

    name: ClassVar[str] = ""

    def distances(self, now: Poses, sources: Sequence[Poses]) -> np.ndarray | None:
        raise NotImplementedError


STRATEGIES: dict[str, type[Strategy]] = {}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Class decorator: make ``cls`` selectable by its ``name`` (``--selection NAME``)."""
    STRATEGIES[cls.name] = cls
    return cls


@register
class Random(Strategy):
    """MimicGen's ``random``: every source equally likely."""

    name = "random"

    def distances(self, now: Poses, sources: Sequence[Poses]) -> np.ndarray | None:
        return None


@register
class NearestObject(Strategy):
    """MimicGen's default: sources whose reference object started nearest to where it is now."""

    name = "nearest_object"

    def distances(self, now: Poses, sources: Sequence[Poses]) -> np.ndarray | None:
        return np.array([G.pose_distance(s.ref, now.ref) for s in sources])


@register
class NearestRobot(Strategy):
    """MimicGen's ``nearest_robot``: sources whose hand started nearest to the hand now."""

    name = "nearest_robot"

    def distances(self, now: Poses, sources: Sequence[Poses]) -> np.ndarray | None:
        return np.array([G.pose_distance(s.eef, now.eef) for s in sources])


@register
class GraspRelative(Strategy):
    """HybridGen's GRT: while holding, sources whose held-to-target pose is nearest to today's.

    ``place_weight`` > 0 also prefers sources recorded where the target object is now (a nearby
    recording was executed by a similar arm configuration). With nothing held: nearest object.
    """

    name = "grt"

    def __init__(self, place_weight: float = 0.0):
        self.place_weight = place_weight

    def distances(self, now: Poses, sources: Sequence[Poses]) -> np.ndarray | None:
        if now.held is None:
            return NearestObject().distances(now, sources)
        rel_now = relative_grasp(now.ref, now.held)
        d = np.array([G.pose_distance(relative_grasp(s.ref, s.held), rel_now) for s in sources])
        if self.place_weight > 0:
            d = d + np.asarray([self.place_weight * G.pose_distance(s.ref, now.ref) for s in sources], dtype=float)
        return d


def make_strategy(name: str, place_weight: float = 0.0) -> Strategy:
    """The registered strategy ``name`` (GRT takes its place weight)."""
    if name not in STRATEGIES:
        raise ConfigError(f"unknown selection strategy {name!r}: expected one of {tuple(STRATEGIES)}")
    return GraspRelative(place_weight) if name == GraspRelative.name else STRATEGIES[name]()


TIES = ("first", "all")
TIE_TOL = 1e-9  # distances this close to the k-th nearest tie with it


def pick(distances: np.ndarray | None, n: int, rng: np.random.Generator, top_k: int = 3, ties: str = "first") -> int:
    """Index among ``n`` candidates: uniform if no distances, else uniform among the ``top_k`` nearest.

    ``ties="first"`` takes the first ``top_k`` in index order among equals (MimicGen's argsort):
    with a fixed reference object every candidate ties, so the same ``top_k`` are always taken.
    ``"all"`` draws among every candidate within ``TIE_TOL`` of the k-th nearest. One ``integers`` call either way.
    """
    if n == 0:
        raise ConfigError("no source segments to select from")
    if distances is None:
        return int(rng.integers(n))
    k = min(top_k, n)
    if ties == "all":
        d = np.asarray(distances, dtype=float)
        best = np.flatnonzero(d <= np.sort(d)[k - 1] + TIE_TOL)
    else:
        best = np.argsort(distances, kind="stable")[:k]
    return int(best[rng.integers(len(best))])


def select(strategy: Strategy, now: Poses, sources: Sequence[Poses], rng: np.random.Generator, top_k: int = 3,
           ref_frames: Sequence[np.ndarray] | None = None, ties: str = "first") -> int:
    """Index of the chosen source.

    ``ref_frames``: equivalent frames of a symmetric reference object now (``now.ref`` among them);
    a source's distance is then its distance in the frame that suits it best.
    """
    if not sources:
        raise ConfigError("no source segments to select from")
    return pick(symmetric_distances(strategy, now, sources, ref_frames), len(sources), rng, top_k, ties)


def symmetric_distances(strategy: Strategy, now: Poses, sources: Sequence[Poses],
                        ref_frames: Sequence[np.ndarray] | None = None) -> np.ndarray | None:
    """The strategy's distances, each the least over the reference object's equivalent frames."""
    if ref_frames is None or len(ref_frames) < 2:
        return strategy.distances(now, sources)
    per_frame = [strategy.distances(Poses(now.eef, f, now.held), sources) for f in ref_frames]
    if per_frame[0] is None:
        return None
    return np.min(np.stack(per_frame), axis=0)
