"""The offline analyzer: D/R labels from a demo's own physics instead of a VLM.

A pose is expert-dependent (D) where precision matters. Per subtask (:func:`label_subtasks`,
any task): the free-space motion between the last gripper flip (once the fingers settle)
and the moment the mover (the held object, or the end-effector when nothing is held)
comes within a margin of the subtask's target object is replannable (R) -- the approach
before a grasp, the transport before an insertion or placement; the rest is D. R runs
never contain a gripper flip, since stage 1 holds the gripper constant along a run.
The older pair test (:func:`label_from_physics`) marks D while a held object is near its
target and around gripper flips, for records without subtask signals. Both need only the
per-step record; MuJoCo contacts from replayed states can be OR-ed in with a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SegmentationError
from .labels import D, R, labels_from_spans
from .shapes import Box, box_box_distance, point_box_distance


@dataclass(frozen=True)
class PhysicsLabelConfig:
    """Margins in metres, windows in steps."""

    contact_margin: float = 0.03  # held object within this of the target -> D
    hold_margin: float = 0.05  # eef within this of an object while closed -> it is held
    grasp_margin: float = 0.04  # gripper command flips within this of an object -> grasp/release event
    event_before: int = 2  # D steps before a gripper flip
    event_after: int = 12  # D steps after it (fingers take ~10 control steps to close)
    gap_fill: int = 3  # R gaps this short between D spans become D
    min_d_span: int = 1  # shorter D spans are dropped
    approach_margin: float = 0.03  # end-effector within this of a subtask's object -> its contact part begins
    min_r_span: int = 5  # shorter R runs stay D (too short to replan)

    def __post_init__(self) -> None:
        for name in ("contact_margin", "hold_margin", "grasp_margin", "approach_margin"):
            if getattr(self, name) < 0:
                raise SegmentationError(f"{name}={getattr(self, name)}: expected >= 0")
        if min(self.event_before, self.event_after, self.gap_fill, self.min_d_span, self.min_r_span) < 0:
            raise SegmentationError("event windows, gap_fill, min_d_span and min_r_span must be >= 0")


@dataclass
class DemoRecord:
    """What the labeller reads of one demo (robomimic datagen_info + optional states)."""

    eef_pose: np.ndarray  # (T, 4, 4)
    object_poses: dict[str, np.ndarray]  # name -> (T, 4, 4)
    gripper_action: np.ndarray  # (T,) +1 closes
    states: np.ndarray | None = None  # (T, n) flattened MuJoCo states
    model_xml: str | None = None
    name: str = "demo"
    extra: dict = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # subtask term signals (T,)

    def __post_init__(self) -> None:
        self.gripper_action = np.asarray(self.gripper_action, dtype=float).reshape(-1)
        n = len(self.gripper_action)
        if np.shape(self.eef_pose) != (n, 4, 4):
            raise SegmentationError(f"{self.name}: eef_pose has shape {np.shape(self.eef_pose)}; expected ({n}, 4, 4)")
        for k, v in self.object_poses.items():
            if np.shape(v) != (n, 4, 4):
                raise SegmentationError(f"{self.name}: object_poses/{k} has shape {np.shape(v)}; expected ({n}, 4, 4)")

    def __len__(self) -> int:
        return len(self.gripper_action)

    @classmethod
    def from_group(cls, group, name: str = "demo") -> DemoRecord:  # noqa: ANN001 - h5py.Group data/demo_i
        """Read ``data/demo_i`` of a robomimic file with ``datagen_info``."""
        if "datagen_info" not in group:
            raise SegmentationError(f"{name}: no datagen_info (run `hybridgen prepare` first)")
        dg = group["datagen_info"]
        xml = group.attrs.get("model_file")
        return cls(
            eef_pose=dg["eef_pose"][()],
            object_poses={k: dg["object_poses"][k][()] for k in dg["object_poses"]},
            gripper_action=dg["gripper_action"][()],
            states=group["states"][()] if "states" in group else None,
            model_xml=xml.decode() if isinstance(xml, bytes) else xml,
            name=name,
            signals={k: dg["subtask_term_signals"][k][()] for k in dg.get("subtask_term_signals", {})},
        )


def closed_mask(gripper_action: np.ndarray) -> np.ndarray:
    return np.asarray(gripper_action).reshape(-1) > 0


def gripper_events(gripper_action: np.ndarray) -> np.ndarray:
    """Steps where the gripper command flips (open->close or close->open)."""
    c = closed_mask(gripper_action)
    return np.flatnonzero(c[1:] != c[:-1]) + 1


def eef_object_distance(record: DemoRecord, name: str, box: Box) -> np.ndarray:
    """(T,) distance from the grip site to the object's box."""
    return point_box_distance(record.eef_pose[:, None, :3, 3], record.object_poses[name], box)[:, 0]


def contact_d_mask(record: DemoRecord, held: str, target: str, extents: dict[str, Box],
                   cfg: PhysicsLabelConfig, contact: np.ndarray | None = None) -> np.ndarray:
    """Steps where ``held`` is held and within the margin of (or touching) ``target``."""
    gap = box_box_distance(record.object_poses[held], extents[held], record.object_poses[target], extents[target])
    near = gap <= cfg.contact_margin
    if contact is not None:
        near = near | np.asarray(contact, dtype=bool)
    holding = closed_mask(record.gripper_action) & (eef_object_distance(record, held, extents[held]) <= cfg.hold_margin)
    return near & holding


def event_d_mask(record: DemoRecord, objects: list[str], extents: dict[str, Box], cfg: PhysicsLabelConfig) -> np.ndarray:
    """Windows around gripper flips that happen within ``grasp_margin`` of an object."""
    n = len(record)
    mask = np.zeros(n, dtype=bool)
    events = gripper_events(record.gripper_action)
    if len(events) == 0 or not objects:
        return mask
    dist = np.min([eef_object_distance(record, o, extents[o]) for o in objects], axis=0)
    for t in events:
        if dist[t] <= cfg.grasp_margin:
            mask[max(0, t - cfg.event_before): min(n, t + cfg.event_after + 1)] = True
    return mask


def clean_mask(mask: np.ndarray, cfg: PhysicsLabelConfig) -> np.ndarray:
    """Fill short R gaps between D spans, then drop too-short D spans."""
    m = mask.copy()
    idx = np.flatnonzero(m)
    for a, b in zip(idx[:-1], idx[1:]):
        if 1 < b - a <= cfg.gap_fill + 1:
            m[a:b] = True
    out = np.zeros_like(m)
    for a, b in _runs(m):
        if b - a >= cfg.min_d_span:
            out[a:b] = True
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def label_from_physics(record: DemoRecord, pairs: list[tuple[str, str]], extents: dict[str, Box],
                       cfg: PhysicsLabelConfig | None = None, graspable: list[str] | None = None,
                       contacts: dict[tuple[str, str], np.ndarray] | None = None) -> np.ndarray:
    """S1 labels: D for held-near-target steps and gripper events on ``graspable`` objects.

    ``pairs`` = (held object, target object); ``contacts`` optionally gives a per-step
    MuJoCo contact mask per pair (from replayed states), OR-ed with the geometric test.
    """
    cfg = cfg or PhysicsLabelConfig()
    graspable = list(graspable if graspable is not None else {h for h, _ in pairs})
    for name in {*graspable, *(o for p in pairs for o in p)}:
        if name not in record.object_poses:
            raise SegmentationError(f"{record.name}: no object_poses/{name} (have {sorted(record.object_poses)})")
        if name not in extents:
            raise SegmentationError(f"{record.name}: no extents for object {name!r}")
    mask = event_d_mask(record, graspable, extents, cfg)
    for held, target in pairs:
        contact = (contacts or {}).get((held, target))
        mask |= contact_d_mask(record, held, target, extents, cfg, contact)
    return labels_from_spans(len(record), _runs(clean_mask(mask, cfg)))


@dataclass(frozen=True)
class SubtaskProbe:
    """One subtask as the labeller sees it: steps [start, end), what approaches what, how near is contact."""

    start: int
    end: int
    target: str
    mover: str | None = None  # the held object; None: the end-effector
    margin: float = 0.03


def probe_distance(record: DemoRecord, probe: SubtaskProbe, extents: dict[str, Box]) -> np.ndarray:
    """(end - start,) gap between the mover (grip site or held object's box) and the target's box."""
    sl = slice(probe.start, probe.end)
    target, box = record.object_poses[probe.target][sl], extents[probe.target]
    if probe.mover is None:
        return point_box_distance(record.eef_pose[sl, None, :3, 3], target, box)[:, 0]
    return box_box_distance(record.object_poses[probe.mover][sl], extents[probe.mover], target, box)


def contact_entry(gap: np.ndarray, margin: float) -> int | None:
    """First step within ``margin`` after the mover was outside it (0: inside throughout; None: never)."""
    out = np.flatnonzero(gap > margin)
    if len(out) == 0:
        return 0
    inside = np.flatnonzero(gap[out[0]:] <= margin)
    return int(out[0] + inside[0]) if len(inside) else None


def label_subtasks(record: DemoRecord, probes: list[SubtaskProbe], extents: dict[str, Box],
                   cfg: PhysicsLabelConfig | None = None,
                   contacts: dict[tuple[str, str], np.ndarray] | None = None) -> np.ndarray:
    """S1 labels: per probe, R from the last gripper flip (+ ``event_after``) to the contact entry; D elsewhere.

    ``contacts`` optionally gives a per-step MuJoCo contact mask per (mover, target) pair;
    a contact counts as zero gap. A mover that never reaches its target leaves the subtask D.
    """
    cfg = cfg or PhysicsLabelConfig()
    for p in probes:
        for name in filter(None, (p.target, p.mover)):
            if name not in record.object_poses:
                raise SegmentationError(f"{record.name}: no object_poses/{name} (have {sorted(record.object_poses)})")
            if name not in extents:
                raise SegmentationError(f"{record.name}: no extents for object {name!r}")
    flips = gripper_events(record.gripper_action)
    labels = np.full(len(record), D, dtype="S1")
    for p in probes:
        gap = probe_distance(record, p, extents)
        contact = (contacts or {}).get((p.mover, p.target))
        if contact is not None:
            gap = np.where(np.asarray(contact, dtype=bool)[p.start:p.end], 0.0, gap)
        entry = contact_entry(gap, p.margin)
        if entry is None:
            continue
        entry += p.start
        prior = flips[flips < entry]
        r0 = max(p.start, int(prior[-1]) + cfg.event_after + 1) if len(prior) else p.start
        if entry - r0 >= max(1, cfg.min_r_span):
            labels[r0:entry] = R
    return labels
