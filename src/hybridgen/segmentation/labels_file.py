"""D/R labels a user supplies (``--labels labels.json``): pasted model answers, intervals, or label strings.

A user who asked a model by hand (``hybridgen analyze --print-prompt``) has one answer per
demo video, in seconds of the video the prompt folder holds; the file maps each demo to it::

    {"units": "seconds", "video": {"fps": 20.0, "factor": 10},
     "demos": {"demo_0": "Sure! ```json [{\"start\": 14, \"end\": 22}] ```",
               "demo_1": [{"start": 12, "end": 20}],
               "demo_2": [[12, 20]],
               "demo_3": "RRRRDDDDRR..."}}

An answer string goes through the same parser as a live model's answer; intervals are the
expert-dependent (D) spans; ``"units": "steps"`` gives half-open step ranges instead; a
string of D/R as long as the demo is the labels themselves. ``video`` defaults to how
``--print-prompt`` renders it. A top-level mapping without ``"demos"`` is read as the demos.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from ..errors import SegmentationError, VLMError
from ..vlm.media import INTERPOLATION_FACTOR, step_range
from ..vlm.parse import parse_intervals, quote
from .labels import as_labels, labels_from_spans
from .replay import DEFAULT_FPS

UNITS = ("seconds", "steps")
MAX_BYTES = 16 * 2**20


def read_labels_file(path: str | os.PathLike, lengths: dict[str, int]) -> dict[str, np.ndarray]:
    """Labels per demo of ``lengths`` (demo name -> steps) from ``path``; every demo must be given."""
    data = _load(path)
    demos = data.get("demos", data) if isinstance(data, dict) else None
    if not isinstance(demos, dict):
        raise SegmentationError(f"{path}: expected a JSON object with 'demos' (demo name -> answer); got "
                                f"{type(demos).__name__}")
    units = data.get("units", "seconds")
    if units not in UNITS:
        raise SegmentationError(f"{path}: units={units!r}: expected one of {UNITS}")
    fps, factor = _timing(path, data.get("video", {}))
    unknown = sorted(set(demos) - set(lengths) - {"units", "video", "format"})
    missing = sorted(set(lengths) - set(demos))
    if unknown or missing:
        raise SegmentationError(f"{path}: demos {unknown} are not in the source file; demos {missing} have no labels "
                                f"(the source has {sorted(lengths)})")
    return {name: _labels(path, name, demos[name], n, units, fps, factor) for name, n in lengths.items()}


def _load(path: str | os.PathLike) -> object:
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise SegmentationError(f"--labels {path}: cannot read it ({exc.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise SegmentationError(f"{path}: larger than {MAX_BYTES} bytes")
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SegmentationError(f"{path}: not JSON text ({exc})") from None


def _timing(path: str | os.PathLike, video: object) -> tuple[float, int]:
    if not isinstance(video, dict):
        raise SegmentationError(f"{path}: video={video!r}: expected {{\"fps\": f, \"factor\": k}}")
    fps, factor = video.get("fps", DEFAULT_FPS), video.get("factor", INTERPOLATION_FACTOR)
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise SegmentationError(f"{path}: video.fps={fps!r}: expected a positive number")
    if isinstance(factor, bool) or not isinstance(factor, int) or factor < 1:
        raise SegmentationError(f"{path}: video.factor={factor!r}: expected an integer >= 1")
    return float(fps), factor


def _labels(path, name: str, entry: object, n: int, units: str, fps: float, factor: int) -> np.ndarray:  # noqa: ANN001
    where = f"{path}: demos.{name}"
    if isinstance(entry, str) and entry and set(entry.upper()) <= {"D", "R"}:
        if len(entry) != n:
            raise SegmentationError(f"{where}: {len(entry)} D/R labels for a demo of {n} steps")
        return as_labels(entry)
    if units == "steps":
        return labels_from_spans(n, _step_spans(where, entry, n))
    duration = n * factor / fps
    text = entry if isinstance(entry, str) else json.dumps(_as_interval_dicts(where, entry))
    try:
        seconds = parse_intervals(text, duration)
    except VLMError as exc:
        raise SegmentationError(f"{where}: {exc}") from None
    return labels_from_spans(n, [step_range(s, e, n, fps=fps, factor=factor) for s, e in seconds])


def _as_interval_dicts(where: str, entry: object) -> list:
    """[[s, e], ...] or [{"start": s, "end": e}, ...] as the answer format's dicts."""
    if not isinstance(entry, list):
        raise SegmentationError(f"{where}: {quote(str(entry), 200)} is neither an answer text nor a list of intervals")
    return [{"start": it[0], "end": it[1]} if isinstance(it, list) and len(it) == 2 else it for it in entry]


def _step_spans(where: str, entry: object, n: int) -> list[tuple[int, int]]:
    out = []
    for i, it in enumerate(_as_interval_dicts(where, entry)):
        s, e = (it.get("start"), it.get("end")) if isinstance(it, dict) else (None, None)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (s, e)) or not 0 <= s < e <= n:
            raise SegmentationError(f"{where}: interval {i} is {it!r}; expected whole steps 0 <= start < end <= {n}")
        out.append((s, e))
    return out
