"""Named (hand-placed) keypoints resolved onto a run's extracted numbering.

The offline oracle's programs are written against a family's named keypoints (a nut's handle,
its hole, a peg's top). A run has one numbering, the extraction's; each named keypoint
becomes the extracted keypoint on the same body nearest it (in that body's frame) when one
lies within ``tol``, and is appended as a new, numbered keypoint otherwise (a hole's centre
is no surface point, so no mask cluster lands on it). The program is then renumbered to
that list (:func:`hybridgen.constraints.renumber.renumber_program`), so the image, the
stored list, the program and the planner share one numbering, as on the live path.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .keypoint import Keypoint


def resolve_named(
    extracted: Sequence[Keypoint], named: Sequence[Keypoint], tol: float = 0.015
) -> tuple[list[Keypoint], dict[int, int], list[int]]:
    """(the run's list: extracted + appended, {named index: run index}, run indices appended)."""
    out = list(extracted)
    mapping: dict[int, int] = {}
    added: list[int] = []
    for k in named:
        if k.on_hand:
            hand = next((e for e in extracted if e.on_hand), None)
            if hand is not None:
                mapping[k.index] = hand.index
                continue
        same = [e for e in extracted if e.body == k.body and not e.on_hand]
        if same:
            d = [float(np.linalg.norm(np.subtract(e.point, k.point))) for e in same]
            j = int(np.argmin(d))
            if d[j] <= tol:
                mapping[k.index] = same[j].index
                continue
        new = Keypoint(len(out), k.body, k.point, k.name)
        out.append(new)
        mapping[k.index] = new.index
        added.append(new.index)
    return out, mapping, added
