"""Subtask boundaries of a source demo (MimicGen): term-signal changes plus random offsets.

The offline labeller probes each subtask between these boundaries and generation splits a
source into the segments it transforms, so both read them from here.
"""

from __future__ import annotations

import numpy as np

from ..dataset.hdf5 import SourceDemo
from ..errors import SegmentationError
from ..tasks import TaskSpec

TERM_MIN_ON = 3  # steps a term signal must stay on to end a subtask


def debounce(signal: np.ndarray, min_on: int) -> np.ndarray:
    """The signal as booleans with 'on' runs shorter than ``min_on`` steps removed.

    robosuite's contact-based grasp test blips: a one-step contact is not a grasp.
    """
    out = np.asarray(signal).astype(bool)
    padded = np.concatenate([[False], out, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < min_on:
            out[a:b] = False
    return out


def _closing_mask(demo: SourceDemo, task: TaskSpec, k: int) -> np.ndarray:
    """Where subtask ``k`` ends by grasping what the next subtask carries, its signal counts only
    while the gripper is commanded closed: open fingers brushing the object (both pads touching)
    also fire robosuite's grasp check, and a boundary there puts the approach into the carry."""
    n = len(demo)
    nxt = task.held_in(k + 1) if k + 1 < len(task.subtasks) else None
    closed = np.asarray(demo.gripper_action).reshape(n, -1)[:, 0] > 0
    if nxt is None or nxt != task.subtasks[k].object_ref or not closed.any():
        return np.ones(n, dtype=bool)
    return closed


def signal_boundaries(demo: SourceDemo, task: TaskSpec, min_on: int = TERM_MIN_ON) -> list[int]:
    """End index (exclusive) of each subtask, before offsets.

    A subtask ends at the first step, after the previous boundary, where its term signal
    switches on and stays on for ``min_on`` steps; the last subtask ends with the demo.
    """
    ends: list[int] = []
    prev = 0
    n = len(demo)
    for k, sub in enumerate(task.subtasks):
        if sub.term_signal is None:
            ends.append(n)
            continue
        if sub.term_signal not in demo.signals:
            raise SegmentationError(f"{demo.name}: no term signal {sub.term_signal!r}; has {sorted(demo.signals)}")
        sig = np.asarray(demo.signals[sub.term_signal]).astype(bool) & _closing_mask(demo, task, k)
        sig = debounce(sig, min_on)
        on = np.flatnonzero(sig[prev + 1 :] & ~sig[prev:-1]) + prev + 1
        if len(on) == 0:
            hits = np.flatnonzero(sig[prev:]) + prev
            if len(hits) == 0:
                raise SegmentationError(f"{demo.name}: term signal {sub.term_signal!r} never turns on after step {prev}")
            on = hits
        prev = int(on[0])
        ends.append(prev)
    return ends


def subtask_segments(demo: SourceDemo, task: TaskSpec, rng: np.random.Generator | None = None,
                     snap: bool = False) -> list[tuple[int, int]]:
    """(start, end) per subtask; with ``rng`` every boundary gets its random offset; ``snap``: see
    :func:`snap_to_runs` (it draws nothing, so the offsets are the same either way)."""
    ends = signal_boundaries(demo, task)
    n = len(demo)
    out: list[tuple[int, int]] = []
    start = 0
    for sub, end in zip(task.subtasks, ends):
        if sub.term_signal is not None and rng is not None:
            lo, hi = sub.term_offset_range
            end = end + int(rng.integers(lo, hi + 1))
        end = int(np.clip(end, start + 1, n))
        out.append((start, end))
        start = end
    if out and out[-1][1] != n:
        out[-1] = (out[-1][0], n)
    labels = demo.extra.get("pose_labels")
    return snap_to_runs(out, np.asarray(labels, dtype="S1")) if snap and labels is not None else out


SNAP_MAX_STEPS = 60  # 3 s at 20 Hz: nut assembly's release and lift run 53 steps past its boundary


def snap_to_runs(spans: list[tuple[int, int]], labels: np.ndarray, max_steps: int = SNAP_MAX_STEPS) -> list[tuple[int, int]]:
    """Spans with every inner boundary that falls inside an expert (D) run moved to that run's end.

    A term signal fires mid-interaction (the mug is on the plate before the hand lets go and
    lifts), so the signal + offset boundary leaves the release and the lift at the head of
    the next subtask, where they are carried relative to the *next* object: in a scene where
    the two objects moved apart the hand is sent back to where the previous object stood in
    the source. Ending the previous subtask where its D run ends keeps them with the object
    they were made against, and the next subtask starts with its R (approach) run. A run
    longer than ``max_steps`` or one reaching the next boundary is left alone.
    """
    out = list(spans)
    for k in range(len(out) - 1):
        (a, b), (_, nxt) = out[k], out[k + 1]
        if not (a < b < len(labels) and labels[b - 1] == b"D" and labels[b] == b"D"):
            continue
        r, stop = b, min(nxt, len(labels))
        while r < stop and labels[r] == b"D":
            r += 1
        if r - b <= max_steps and r < stop:
            out[k], out[k + 1] = (a, r), (r, nxt)
    return out


__all__ = ["SNAP_MAX_STEPS", "TERM_MIN_ON", "debounce", "signal_boundaries", "snap_to_runs", "subtask_segments"]
