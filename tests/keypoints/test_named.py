"""resolve_named: a named keypoint becomes the nearest extracted one on its body, or a new one."""

from __future__ import annotations

from hybridgen.keypoints.keypoint import END_EFFECTOR, Keypoint
from hybridgen.keypoints.named import resolve_named

EXTRACTED = [
    Keypoint(0, END_EFFECTOR, (0.0, 0.0, 0.0)),
    Keypoint(1, "nut", (0.055, -0.016, 0.006)),  # the handle's end
    Keypoint(2, "nut", (-0.023, 0.017, 0.006)),  # the ring
    Keypoint(3, "peg", (0.004, -0.002, 0.1)),  # the peg top
]


def test_matches_within_tolerance_on_the_same_body_else_appends():
    named = [
        Keypoint(0, END_EFFECTOR, (0.0, 0.0, 0.0)),
        Keypoint(1, "nut", (0.06, -0.01, 0.0), "handle"),  # 1 cm from extracted 1
        Keypoint(2, "nut", (0.0, 0.0, 0.0), "hole"),  # 2.9 cm from the ring point: no surface point there
        Keypoint(3, "peg", (0.0, 0.0, 0.1), "top"),  # 4.5 mm from extracted 3
        Keypoint(4, "cup", (0.004, -0.002, 0.1), "rim"),  # as close as the peg top, but another body
    ]
    run, mapping, added = resolve_named(EXTRACTED, named, tol=0.015)
    assert mapping == {0: 0, 1: 1, 2: 4, 3: 3, 4: 5} and added == [4, 5]
    assert run[:4] == EXTRACTED and [k.index for k in run] == list(range(6))
    assert run[4] == Keypoint(4, "nut", (0.0, 0.0, 0.0), "hole") and run[5].body == "cup"
    # a tighter tolerance appends the handle too
    _, mapping, added = resolve_named(EXTRACTED, named, tol=0.005)
    assert mapping[1] == 4 and mapping[3] == 3 and len(added) == 3
