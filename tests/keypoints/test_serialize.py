"""Keypoints on disk: exact round trips, old field names read, and bad files named precisely."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridgen.errors import KeypointError
from hybridgen.keypoints.keypoint import END_EFFECTOR, Keypoint
from hybridgen.keypoints.serialize import (
    keypoint_from_dict,
    keypoint_to_dict,
    read_keypoints,
    read_proposal,
    write_keypoints,
)


def _random_keypoints(rng: np.random.Generator, n: int = 8) -> list[Keypoint]:
    scales = 10.0 ** rng.integers(-12, 3, size=(n, 3))
    points = rng.normal(size=(n, 3)) * scales
    bodies = [END_EFFECTOR] + [str(b) for b in rng.choice(["square_nut", "peg", "drawer_tray", "mug"], n - 1)]
    names = ["", "nut handle", "rim ° opposite", 'a "quoted" name']
    return [Keypoint(i, bodies[i], points[i], names[i % len(names)]) for i in range(n)]


@pytest.mark.parametrize("seed", range(10))
def test_json_round_trip_is_exact(seed, tmp_path):
    kps = _random_keypoints(np.random.default_rng(seed))
    assert [keypoint_from_dict(keypoint_to_dict(k)) for k in kps] == kps
    path = write_keypoints(tmp_path / "sub" / "key.json", kps, task_family="square")
    assert read_keypoints(path) == tuple(kps)
    assert json.loads(path.read_text())["task_family"] == "square"


def test_old_field_names_read(tmp_path):
    """Bundled keys wrote ``local``; a run's keypoints.json writes ``body_frame`` beside the proposal's extras."""
    old_key = {"keypoints": [{"index": 0, "object": "end_effector", "local": [0.0, 0.0, 0.0], "name": "hand"},
                             {"index": 1, "object": "square_nut", "local": [0.054, 0, 0], "name": "handle"}]}
    (tmp_path / "key.json").write_text(json.dumps(old_key))
    assert read_keypoints(tmp_path / "key.json") == (Keypoint(0, END_EFFECTOR, (0, 0, 0), "hand"),
                                                     Keypoint(1, "square_nut", (0.054, 0, 0), "handle"))
    run = {"task": "square_d0", "seed": 0, "source": "mask", "camera": "agentview", "image_size": [256, 256],
           "keypoints": [
               {"index": 0, "world": [0.1, 0.2, 1.0], "pixel": [3, 4], "body": "gripper0_right_eef",
                "object": "gripper", "body_frame": [0.0, 0.0, 0.097], "score": 1.0},
               {"index": 1, "world": [0.1, 0.1, 0.9], "pixel": [5, 6], "body": "SquareNut_main",
                "object": "square_nut", "body_frame": [0.01, -0.02, 0.003], "score": 0.5}],
           "candidates": 9}
    (tmp_path / "keypoints.json").write_text(json.dumps(run, indent=2))
    assert read_proposal(tmp_path / "keypoints.json") == (Keypoint(0, END_EFFECTOR, (0.0, 0.0, 0.097)),
                                                           Keypoint(1, "square_nut", (0.01, -0.02, 0.003)))


def _key(**changes) -> dict:
    entries = [{"index": 0, "object": "end_effector", "body_frame": [0, 0, 0], "name": "hand"},
               {"index": 1, "object": "mug", "body_frame": [0, 0, 0.05], "name": "grasp"},
               {"index": 2, "object": "mug", "body_frame": [0, 0, 0.07], "name": "rim"}]
    for field, value in changes.items():
        if value is None:
            del entries[2][field]
        else:
            entries[2][field] = value
    return {"keypoints": entries}


@pytest.mark.parametrize(("changes", "where", "field"), [
    ({"body_frame": [0, 0]}, "keypoint 2", "body_frame"),
    ({"body_frame": [0, "x", 0]}, "keypoint 2", "body_frame"),
    ({"body_frame": None}, "keypoint 2", "body_frame"),
    ({"object": None}, "keypoint 2", "object"),
    ({"object": 3}, "keypoint 2", "object"),
    ({"name": ["rim"]}, "keypoint 2", "name"),
    ({"index": "2"}, "keypoint entry 2", "index"),
    ({"index": -1}, "keypoint entry 2", "index"),
    ({"index": True}, "keypoint entry 2", "index"),
    ({"index": 1}, "keypoint 1", "index"),  # used twice
])
def test_a_bad_file_names_the_file_keypoint_and_field(tmp_path, changes, where, field):
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(_key(**changes)))
    with pytest.raises(KeypointError) as err:
        read_keypoints(path)
    msg = str(err.value)
    assert str(path) in msg and f"{where}:" in msg and f"'{field}'" in msg, msg


def test_old_field_name_is_the_one_named_in_its_error(tmp_path):
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"keypoints": [{"index": 4, "object": "pod", "local": [0, 0]}]}))
    with pytest.raises(KeypointError, match=r"old\.json: keypoint 4: field 'local'"):
        read_keypoints(path)


@pytest.mark.parametrize(("text", "needle"), [
    ("{not json", r"not JSON \(line 1"),
    ('{"keypoints": {}}', "field 'keypoints'"),
    ("[]", "field 'keypoints'"),
    ('{"keypoints": [7]}', "keypoint entry 0: expected an object"),
])
def test_a_malformed_file_names_the_file(tmp_path, text, needle):
    path = tmp_path / "kp.json"
    path.write_text(text)
    with pytest.raises(KeypointError, match=rf"kp\.json: {needle}"):
        read_keypoints(path)


def test_a_missing_file_is_a_keypoint_error(tmp_path):
    with pytest.raises(KeypointError, match="nope.json: cannot read"):
        read_keypoints(tmp_path / "nope.json")


def test_every_bundled_key_reads_through_the_one_reader():
    from importlib import resources

    from hybridgen.constraints.bundled import available_families
    from hybridgen.keypoints.bundled import bundled_keypoints

    folder = resources.files("hybridgen.keypoints").joinpath("bundled")
    for family in available_families():
        raw = json.loads(folder.joinpath(f"{family}.json").read_text())["keypoints"]
        assert all("body_frame" in e and "local" not in e for e in raw), family
        key = bundled_keypoints(family)
        assert [keypoint_to_dict(k) for k in key] == [
            {"index": e["index"], "object": e["object"], "name": e["name"], "body_frame": e["body_frame"]}
            for e in sorted(raw, key=lambda e: e["index"])]
