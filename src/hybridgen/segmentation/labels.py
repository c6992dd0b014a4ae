"""Per-step pose labels: ``D`` (expert-dependent, replayed from data) / ``R`` (replannable).

Stored per source demo as ``data/<demo>/datagen_info/pose_labels``, shape (T,), dtype S1,
so any HDF5 reader sees one byte per step. Spans are half-open ``[start, end)`` ranges.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence

import h5py
import numpy as np

from ..errors import SegmentationError

D, R = b"D", b"R"
DATASET = "pose_labels"


def as_labels(values: Iterable | str | np.ndarray) -> np.ndarray:
    """Labels as an S1 array; accepts 'DRR...', bytes, str lists, or booleans (True = D)."""
    arr = np.asarray(list(values) if isinstance(values, str) else values)
    if arr.dtype == bool:
        return np.where(arr, D, R).astype("S1")
    arr = np.char.upper(arr.astype("U1")).astype("S1") if arr.dtype.kind in "US" else arr
    if arr.ndim != 1 or arr.dtype != np.dtype("S1") or not np.isin(arr, [D, R]).all():
        raise SegmentationError(f"pose labels must be a 1-D sequence of 'D'/'R'; got dtype {arr.dtype}, "
                                f"shape {arr.shape}")
    return arr


def labels_from_spans(num_steps: int, d_spans: Sequence[tuple[int, int]]) -> np.ndarray:
    """``R`` everywhere except the given half-open ``D`` spans (clipped to the demo)."""
    out = np.full(num_steps, R, dtype="S1")
    for a, b in d_spans:
        out[max(0, a): min(num_steps, b)] = D
    return out


def spans(labels: np.ndarray) -> list[tuple[str, int, int]]:
    """Runs of equal labels as ``(label, start, end)`` with half-open ranges."""
    lab = as_labels(labels)
    if len(lab) == 0:
        return []
    cuts = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(lab)]])
    return [(lab[s].decode(), int(s), int(e)) for s, e in zip(starts, ends)]


def d_spans(labels: np.ndarray) -> list[tuple[int, int]]:
    return [(a, b) for lab, a, b in spans(labels) if lab == "D"]


def label_summary(labels: np.ndarray | None) -> str:
    """One line for ``hybridgen inspect``: share of D steps and every span."""
    if labels is None:
        return "no pose labels (run `hybridgen analyze`)"
    lab = as_labels(labels)
    runs = spans(lab)
    n_d = int((lab == D).sum())
    share = 100.0 * n_d / max(1, len(lab))
    body = " ".join(f"{k}[{a}:{b})" for k, a, b in runs)
    return f"{len(lab)} steps, {n_d} D ({share:.0f}%) in {sum(k == 'D' for k, _, _ in runs)} spans: {body}"


def write_pose_labels(path: str | os.PathLike, labels: dict[str, np.ndarray]) -> None:
    """Write (replace) ``datagen_info/pose_labels`` for each named demo, checking lengths."""
    with h5py.File(path, "a") as f:
        for demo, lab in labels.items():
            g = _datagen_group(f, demo, path)
            arr = as_labels(lab)
            n = len(f["data"][demo]["actions"]) if "actions" in f["data"][demo] else len(arr)
            if len(arr) != n:
                raise SegmentationError(f"{path}: data/{demo} has {n} steps but {len(arr)} labels were given")
            if DATASET in g:
                del g[DATASET]
            g.create_dataset(DATASET, data=arr)


def read_pose_labels(path: str | os.PathLike, demo: str | None = None) -> dict[str, np.ndarray | None]:
    """Labels of every demo (or one); a demo without labels maps to None."""
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise SegmentationError(f"{path}: no 'data' group")
        names = [demo] if demo is not None else sorted(f["data"].keys(), key=_demo_order)
        out: dict[str, np.ndarray | None] = {}
        for name in names:
            if name not in f["data"]:
                raise SegmentationError(f"{path}: no demo {name!r}")
            dg = f["data"][name].get("datagen_info")
            out[name] = as_labels(dg[DATASET][()]) if dg is not None and DATASET in dg else None
        return out


def _datagen_group(f: h5py.File, demo: str, path: str | os.PathLike) -> h5py.Group:
    if "data" not in f or demo not in f["data"]:
        raise SegmentationError(f"{path}: no demo data/{demo}")
    return f["data"][demo].require_group("datagen_info")


def _demo_order(name: str) -> tuple[int, str]:
    tail = name.rsplit("_", 1)[-1]
    return (int(tail), name) if tail.isdigit() else (10**9, name)
