"""Pose-label storage in HDF5 and the summaries `hybridgen inspect` shows."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from hybridgen.errors import SegmentationError
from hybridgen.segmentation import as_labels, d_spans, label_summary, labels_from_spans, read_pose_labels, spans
from hybridgen.segmentation import write_pose_labels


def make_file(path, lengths: dict[str, int]) -> None:
    with h5py.File(path, "w") as f:
        for name, n in lengths.items():
            f.create_dataset(f"data/{name}/actions", data=np.zeros((n, 7)))


def test_conversions_and_spans() -> None:
    lab = as_labels("RRDDDrR")
    assert lab.dtype == np.dtype("S1") and lab.tolist() == [b"R", b"R", b"D", b"D", b"D", b"R", b"R"]
    assert as_labels(np.array([True, False])).tolist() == [b"D", b"R"]
    assert spans(lab) == [("R", 0, 2), ("D", 2, 5), ("R", 5, 7)]
    assert d_spans(labels_from_spans(10, [(2, 4), (8, 20)])) == [(2, 4), (8, 10)]
    assert spans(np.array([], dtype="S1")) == []
    with pytest.raises(SegmentationError, match="'D'/'R'"):
        as_labels("DRX")


def test_summary_line() -> None:
    lab = labels_from_spans(10, [(2, 5)])
    assert label_summary(lab) == "10 steps, 3 D (30%) in 1 spans: R[0:2) D[2:5) R[5:10)"
    assert "hybridgen analyze" in label_summary(None)


def test_write_read_roundtrip(tmp_path) -> None:
    path = tmp_path / "src.hdf5"
    make_file(path, {"demo_0": 6, "demo_1": 4, "demo_10": 3, "demo_2": 2})
    write_pose_labels(path, {"demo_0": "RRDDRR", "demo_1": [b"D"] * 4})
    with h5py.File(path, "r") as f:
        ds = f["data/demo_0/datagen_info/pose_labels"]
        assert ds.dtype == np.dtype("S1") and ds.shape == (6,)
    got = read_pose_labels(path)
    assert list(got) == ["demo_0", "demo_1", "demo_2", "demo_10"]  # numeric order
    assert got["demo_0"].tobytes() == b"RRDDRR" and got["demo_1"].tobytes() == b"DDDD"
    assert got["demo_2"] is None
    write_pose_labels(path, {"demo_0": "DDDDDD"})  # replaces
    assert read_pose_labels(path, "demo_0")["demo_0"].tobytes() == b"DDDDDD"
    with pytest.raises(SegmentationError, match="has 4 steps but 3 labels"):
        write_pose_labels(path, {"demo_1": "DDD"})
    with pytest.raises(SegmentationError, match="no demo"):
        write_pose_labels(path, {"demo_9": "D"})
