"""--labels: a user's labels file (pasted model answers, intervals, steps, D/R strings) checked like a model's answer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridgen.errors import SegmentationError
from hybridgen.segmentation.labels_file import read_labels_file

CHATTY = """Looking at the video, the robot first moves freely, then needs precision twice.

```json
[
  {"start": 14, "end": 22},
  {"start": 63, "end": 89}
]
```
Let me know if you need finer segments!"""


def _write(tmp_path, obj) -> str:
    p = tmp_path / "labels.json"
    p.write_text(json.dumps(obj))
    return str(p)


def _d_spans(lab: np.ndarray) -> list[tuple[int, int]]:
    d = np.concatenate([[False], lab == b"D", [False]])
    edges = np.flatnonzero(d[1:] != d[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def test_answers_intervals_steps_and_strings_become_labels(tmp_path):
    # 190 steps at 20 fps, interpolated 10x: 95 s of video, 1 s = 2 steps
    lengths = {"demo_0": 190, "demo_1": 190, "demo_2": 10}
    path = _write(tmp_path, {"demos": {"demo_0": CHATTY, "demo_1": [[14, 22], {"start": 63, "end": 89}],
                                       "demo_2": "RRDDDRRRRD"}})
    got = read_labels_file(path, lengths)
    assert _d_spans(got["demo_0"]) == _d_spans(got["demo_1"]) == [(28, 44), (126, 178)]
    assert got["demo_2"].tobytes() == b"RRDDDRRRRD"
    steps = _write(tmp_path, {"units": "steps", "demo_0": [[5, 9]]})  # a bare mapping, in steps
    assert _d_spans(read_labels_file(steps, {"demo_0": 12})["demo_0"]) == [(5, 9)]
    slow = _write(tmp_path, {"video": {"fps": 20.0, "factor": 1}, "demos": {"demo_0": [[1, 2]]}})
    assert _d_spans(read_labels_file(slow, {"demo_0": 100})["demo_0"]) == [(20, 40)]


@pytest.mark.parametrize("obj, match", [
    ({"demos": {"demo_0": CHATTY}}, r"demos \[\] .*demos \['demo_1'\] have no labels"),
    ({"demos": {"demo_0": CHATTY, "demo_1": CHATTY, "demo_7": "RD"}}, r"demos \['demo_7'\] are not in the source"),
    ({"demos": {"demo_0": "no intervals here", "demo_1": CHATTY}}, r"demos\.demo_0: .*no JSON list"),
    ({"demos": {"demo_0": [[3.5, 9]], "demo_1": CHATTY}}, r"demos\.demo_0: interval 0: start=3.5 is not a whole"),
    ({"demos": {"demo_0": [[14, 999]], "demo_1": CHATTY}}, r"demos\.demo_0: interval 0: \[14, 999\] s is outside"),
    ({"demos": {"demo_0": "RRD", "demo_1": CHATTY}}, r"demos\.demo_0: 3 D/R labels for a demo of 190 steps"),
    ({"units": "steps", "demos": {"demo_0": [[5, 400]], "demo_1": [[1, 2]]}}, r"demos\.demo_0: interval 0"),
    ({"units": "frames", "demos": {}}, r"units='frames'"),
    ({"video": {"fps": 0}, "demos": {}}, r"video\.fps=0"),
    ([1, 2], r"expected a JSON object"),
])
def test_bad_files_name_the_file_the_key_and_the_value(tmp_path, obj, match):
    path = _write(tmp_path, obj)
    with pytest.raises(SegmentationError, match=match) as err:
        read_labels_file(path, {"demo_0": 190, "demo_1": 190})
    assert str(err.value).startswith(path)


def test_unreadable_or_non_json_files_are_typed_errors(tmp_path):
    with pytest.raises(SegmentationError, match="cannot read"):
        read_labels_file(tmp_path / "missing.json", {"demo_0": 3})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SegmentationError, match="not JSON"):
        read_labels_file(bad, {"demo_0": 3})
