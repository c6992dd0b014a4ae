"""Rewrite a constraint program's keypoint indices (a named key's numbering -> a run's)."""

from __future__ import annotations

import re

from .errors import ConstraintError

_INDEXED = re.compile(r"(\bkeypoints\s*\[\s*)(\d+)(\s*\])")
_GRASP_COST = re.compile(r"(\bget_grasping_cost_by_keypoint_idx\s*\(\s*)(\d+)(\s*\))")
_LISTS = re.compile(r"^(\s*(?:grasp_keypoints|release_keypoints)\s*=\s*\[)([^\]]*)(\])", re.M)


def renumber_program(text: str, mapping: dict[int, int]) -> str:
    """``text`` with every ``keypoints[i]``, ``get_grasping_cost_by_keypoint_idx(i)`` and entry
    ``i >= 0`` of ``grasp_keypoints`` / ``release_keypoints`` replaced by ``mapping[i]``.

    Only literal indices are rewritten (what the bundled programs and the paper's examples use);
    an index the mapping lacks is an error, so a program never silently points at the wrong point.
    """

    def new(i: str) -> str:
        k = int(i)
        if k not in mapping:
            raise ConstraintError(f"keypoint index {k} has no counterpart in the run's numbering {sorted(mapping)}")
        return str(mapping[k])

    def sub(m: re.Match) -> str:
        return m.group(1) + new(m.group(2)) + m.group(3)

    def item(x: str) -> str:
        if not re.fullmatch(r"-?\d+", x):
            raise ConstraintError(f"grasp/release entry {x!r} is not a literal keypoint index")
        return x if int(x) < 0 else new(x)

    def lists(m: re.Match) -> str:
        items = [s.strip() for s in m.group(2).split(",") if s.strip()]
        return m.group(1) + ", ".join(item(x) for x in items) + m.group(3)

    return _LISTS.sub(lists, _GRASP_COST.sub(sub, _INDEXED.sub(sub, text)))
