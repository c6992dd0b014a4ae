"""Keypoints on disk: the one reader and writer of their JSON form.

A keypoint is written as ``{"index", "object", "name", "body_frame"}`` (``object`` is
its :attr:`Keypoint.body`). Two kinds of file hold a ``"keypoints"`` list of them: a
run's keypoints.json (``hybridgen keypoints``; each entry adds where the proposal found
it) and the bundled keys of the offline programs. ``local`` is read as the old name of
``body_frame``. A bad file raises :class:`KeypointError` naming the file, the keypoint
and the field, so it can be fixed by hand.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

from ..errors import KeypointError
from .keypoint import END_EFFECTOR, Keypoint

if TYPE_CHECKING:
    from .binding import Detection, KeypointSet

POINT_FIELD = "body_frame"
OLD_POINT_FIELDS = ("local",)  # bundled keys before the single keypoint type
_DIGITS = 6  # proposal records round positions to a micrometre


def keypoint_to_dict(k: Keypoint) -> dict:
    """JSON-ready form of one keypoint; :func:`keypoint_from_dict` gives the same keypoint back."""
    return {"index": k.index, "object": k.body, "name": k.name, POINT_FIELD: list(k.point)}


def keypoint_from_dict(entry: Any, where: str = "<keypoints>", position: int = 0) -> Keypoint:
    """The keypoint an entry of a ``"keypoints"`` list describes; ``where`` names the file in errors."""
    if not isinstance(entry, dict):
        raise KeypointError(f"{where}: keypoint entry {position}: expected an object, got {type(entry).__name__}")
    index = entry.get("index")
    if not _is_int(index) or index < 0:
        raise KeypointError(f"{where}: keypoint entry {position}: field 'index': expected an integer >= 0, got {index!r}")
    label = f"{where}: keypoint {index}"
    body = entry.get("object")
    if not isinstance(body, str):
        raise KeypointError(f"{label}: field 'object': expected a body name, got {body!r}")
    name = entry.get("name", "")
    if not isinstance(name, str):
        raise KeypointError(f"{label}: field 'name': expected a string, got {name!r}")
    field = next((f for f in (POINT_FIELD, *OLD_POINT_FIELDS) if f in entry), POINT_FIELD)
    point = entry.get(field)
    if not (isinstance(point, list) and len(point) == 3 and all(_is_finite(v) for v in point)):
        raise KeypointError(f"{label}: field {field!r}: expected 3 finite numbers (metres), got {point!r}")
    return Keypoint(index, body, tuple(float(v) for v in point), name)


def keypoints_from_record(record: Any, where: str = "<keypoints>") -> tuple[Keypoint, ...]:
    """The keypoints of a parsed file (``{"keypoints": [...]}``), in file order; indices must be unique."""
    entries = record.get("keypoints") if isinstance(record, dict) else None
    if not isinstance(entries, list):
        raise KeypointError(f"{where}: field 'keypoints': expected a list of keypoints")
    out = tuple(keypoint_from_dict(e, where, i) for i, e in enumerate(entries))
    seen: set[int] = set()
    for k in out:
        if k.index in seen:
            raise KeypointError(f"{where}: keypoint {k.index}: field 'index': used twice")
        seen.add(k.index)
    return out


def read_keypoints(path: str | Path, text: str | None = None) -> tuple[Keypoint, ...]:
    """Keypoints of a JSON file in file order (``text``: its contents, when already read)."""
    where = str(path)
    try:
        record = json.loads(Path(path).read_text() if text is None else text)
    except OSError as exc:
        raise KeypointError(f"{where}: cannot read keypoints: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise KeypointError(f"{where}: not JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}") from None
    return keypoints_from_record(record, where)


def read_proposal(path: str | Path) -> tuple[Keypoint, ...]:
    """Keypoints of a run's keypoints.json; keypoint 0 is the hand whatever its recorded object."""
    return tuple(replace(k, body=END_EFFECTOR) if k.index == 0 else k for k in read_keypoints(path))


def write_keypoints(path: str | Path, keypoints: Iterable[Keypoint], **header: Any) -> Path:
    """Write ``{**header, "keypoints": [...]}`` (a bundled key's layout), creating the folder."""
    record = {**header, "keypoints": [keypoint_to_dict(k) for k in keypoints]}
    return write_record(path, record)


def write_record(path: str | Path, record: dict) -> Path:
    """Write a keypoint record as indented JSON (what keypoints.json holds), creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2))
    return path


def detection_to_dict(d: "Detection") -> dict:
    """A proposed keypoint as keypoints.json lists it: the keypoint plus where it was found (rounded)."""
    return {
        "index": d.keypoint.index,
        "world": [round(float(v), _DIGITS) for v in d.world],
        "pixel": [int(d.pixel[0]), int(d.pixel[1])],
        "body": d.mujoco_body,
        "object": d.keypoint.body,
        POINT_FIELD: [round(float(v), _DIGITS) for v in d.keypoint.point],
        "score": round(float(d.score), _DIGITS),
    }


def proposal_to_dict(kps: "KeypointSet") -> dict:
    """A proposal as keypoints.json holds it (the command adds task, seed and candidates)."""
    return {
        "source": kps.source,
        "camera": kps.camera,
        "image_size": list(kps.image_size),
        "keypoints": [detection_to_dict(d) for d in kps.detections],
        **({"meta": kps.meta} if kps.meta else {}),
    }


def placed_to_dict(k: Keypoint, world: Sequence[float]) -> dict:
    """A keypoint with its world position in one scene (keypoints.json's ``bundled`` list)."""
    return {**keypoint_to_dict(k), "world": [round(float(v), _DIGITS) for v in world]}


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
