"""Hand-placed keypoints per task family: the key the bundled (offline) constraint programs use.

``bundled/<family>.json`` ships as package data, read through :mod:`hybridgen.keypoints.serialize`.
"""

from __future__ import annotations

from importlib import resources

from ..constraints.bundled import available_families, family_of
from ..errors import KeypointError
from .keypoint import Keypoint
from .serialize import read_keypoints


def bundled_keypoints(family: str) -> tuple[Keypoint, ...]:
    """Keypoint key of the bundled program of ``family`` (or a task name like 'square_d0'), by index."""
    fam = family if family in available_families() else family_of(family)
    path = resources.files("hybridgen.keypoints").joinpath("bundled", f"{fam}.json")
    if not path.is_file():
        raise KeypointError(f"no bundled keypoint key for task family {family!r}")
    return tuple(sorted(read_keypoints(str(path), path.read_text()), key=lambda k: k.index))
