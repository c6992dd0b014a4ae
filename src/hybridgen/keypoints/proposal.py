"""Keypoint proposal: pixels -> K-means candidates -> 3-D -> workspace filter -> Mean Shift.

Two sources feed the same back end (paper Sec. 3.4, after ReKep):

* ``mask``: the simulator's instance masks of the task objects are back-projected with the
  depth image and each object's surface points are clustered, with a cluster count that
  grows with the object's extent (one per ``part_size``, at most ``clusters_per_object``),
  so an object with parts (a nut's handle and ring, a peg's top and base) gets a keypoint
  on each; the member nearest each centre is a candidate.
* ``clip``: with CLIP weights the same mask candidates are scored by the relevance
  heatmap at their pixels, and the relevance ranks the final keypoints; with no task
  objects, the top-responding pixels of the heatmap are clustered instead.

Candidates are real pixels, so every keypoint lies on a rendered surface; after Mean
Shift merging one member candidate represents each mode (never the mode itself, which
can float in the air between faces). Keypoint 0 is always the end-effector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, KeypointError
from .binding import Detection, KeypointSet, to_body_frame
from .camera import backproject_pixels, project
from .clustering import kmeans, mean_shift, nearest_member
from .keypoint import END_EFFECTOR, Keypoint
from .scene import Observation

DEFAULT_EEF_SITE = "gripper0_right_grip_site"


@dataclass(frozen=True)
class ProposalConfig:
    """Knobs of the proposal; defaults follow ReKep / the paper."""

    clusters_per_object: int = 5  # most keypoints on one object (ReKep's 5)
    part_size: float = 0.04  # metres of an object's extent per keypoint: ceil(extent / part_size) clusters
    bandwidth: float = 0.015  # Mean Shift merge radius, metres: merges duplicates, keeps parts apart
    max_mask_fraction: float = 0.5  # masks larger than this share of the image are background
    top_quantile: float = 0.9  # CLIP: pixels above this response quantile are "high response"
    clip_clusters: int | None = None  # CLIP with no task objects: K for K-means on the heatmap; None = clusters_per_object
    near_centre_fraction: float = 0.3  # CLIP: pick the best response among this nearest share
    max_keypoints: int | None = None  # cap on non-end-effector keypoints (best first)
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.clusters_per_object < 1:
            raise ConfigError(f"clusters_per_object={self.clusters_per_object}: expected >= 1")
        if self.bandwidth <= 0:
            raise ConfigError(f"bandwidth={self.bandwidth}: expected > 0 metres")
        if self.part_size <= 0:
            raise ConfigError(f"part_size={self.part_size}: expected > 0 metres")
        if not 0.0 <= self.top_quantile < 1.0:
            raise ConfigError(f"top_quantile={self.top_quantile}: expected in [0, 1)")
        if not 0.0 < self.near_centre_fraction <= 1.0:
            raise ConfigError(f"near_centre_fraction={self.near_centre_fraction}: expected in (0, 1]")
        if self.max_keypoints is not None and self.max_keypoints < 1:
            raise ConfigError(f"max_keypoints={self.max_keypoints}: expected >= 1 or None")
        if self.workspace is not None and not np.all(np.less(self.workspace[0], self.workspace[1])):
            raise ConfigError(f"workspace={self.workspace}: expected (lo, hi) with lo < hi on every axis")


@dataclass(frozen=True)
class Candidates:
    """Candidate pixels (rows, cols), their world points, body ids and scores."""

    rows: np.ndarray
    cols: np.ndarray
    points: np.ndarray
    bodies: np.ndarray
    scores: np.ndarray

    def take(self, idx: np.ndarray) -> Candidates:
        return Candidates(self.rows[idx], self.cols[idx], self.points[idx], self.bodies[idx], self.scores[idx])

    def __len__(self) -> int:
        return len(self.rows)


def _normalise(points: np.ndarray) -> np.ndarray:
    """Centre and scale isotropically, so K-means sees shape, not metres or object size."""
    centred = points - points.mean(0)
    scale = np.abs(centred).max()
    return centred / scale if scale > 0 else centred


def _valid_depth(obs: Observation) -> np.ndarray:
    """Pixels with a finite, positive depth (not the far plane / sky)."""
    d = obs.depth
    return np.isfinite(d) & (d > 0) & (obs.seg >= 0)


def extent(points: np.ndarray) -> float:
    """Largest spread (m) of a point cloud along its principal axes, 2nd to 98th percentile (robust to strays)."""
    if len(points) < 2:
        return 0.0
    centred = points - points.mean(0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    proj = centred @ vt.T
    lo, hi = np.percentile(proj, [2, 98], axis=0)
    return float((hi - lo).max())


def parts_for(points: np.ndarray, cfg: ProposalConfig) -> int:
    """Clusters for one object's surface points: one per ``part_size`` of extent, 1..clusters_per_object."""
    return int(np.clip(np.ceil(extent(points) / cfg.part_size), 1, cfg.clusters_per_object))


def mask_candidates(obs: Observation, body_ids: list[int], cfg: ProposalConfig) -> Candidates:
    """Candidates from instance masks + depth: K-means per object (K from its extent), nearest member per centre."""
    rows, cols, bodies = [], [], []
    valid = _valid_depth(obs)
    limit = cfg.max_mask_fraction * obs.seg.size
    for j, body in enumerate(body_ids):
        mask = (obs.seg == body) & valid
        n = int(mask.sum())
        if n == 0 or n > limit:
            continue
        r, c = np.nonzero(mask)
        pts = backproject_pixels(obs.camera, obs.depth, r, c)
        feats = _normalise(pts)
        centres, labels = kmeans(feats, parts_for(pts, cfg), seed=cfg.seed + j)
        pick = nearest_member(feats, labels, centres)
        rows.append(r[pick]), cols.append(c[pick]), bodies.append(np.full(len(pick), body))
    if not rows:
        raise KeypointError(f"none of the task bodies {body_ids} is visible in camera {obs.camera_name!r}")
    return _finish(obs, np.concatenate(rows), np.concatenate(cols), np.concatenate(bodies),
                   np.ones(sum(len(r) for r in rows)))


def heatmap_candidates(obs: Observation, heatmap: np.ndarray, allowed: np.ndarray, k: int,
                       cfg: ProposalConfig) -> Candidates:
    """Candidates from the high-response region of a relevance heatmap inside ``allowed`` pixels."""
    if heatmap.shape != obs.seg.shape:
        raise KeypointError(f"heatmap {heatmap.shape} does not match the image {obs.seg.shape}")
    region = allowed & _valid_depth(obs)
    if not region.any():
        raise KeypointError(f"camera {obs.camera_name!r}: no allowed pixel with valid depth to propose from")
    threshold = np.quantile(heatmap[region], cfg.top_quantile)
    top = region & (heatmap >= threshold)
    r, c = np.nonzero(top)
    pts = backproject_pixels(obs.camera, obs.depth, r, c)
    feats = _normalise(pts)
    centres, labels = kmeans(feats, k, seed=cfg.seed)
    picks = []
    for j, centre in enumerate(centres):
        idx = np.flatnonzero(labels == j)
        if len(idx) == 0:
            continue
        dist = ((feats[idx] - centre) ** 2).sum(1)
        near = idx[np.argsort(dist, kind="stable")[: max(1, int(np.ceil(cfg.near_centre_fraction * len(idx))))]]
        picks.append(near[np.argmax(heatmap[r[near], c[near]])])
    picks = np.array(picks, dtype=int)
    return _finish(obs, r[picks], c[picks], obs.seg[r[picks], c[picks]], heatmap[r[picks], c[picks]])


def score_candidates(cands: Candidates, heatmap: np.ndarray, radius: int = 1) -> Candidates:
    """The same candidates, each scored by the mean relevance in a (2r+1)^2 window around its pixel."""
    h, w = heatmap.shape
    scores = np.empty(len(cands))
    for i, (r, c) in enumerate(zip(cands.rows, cands.cols)):
        scores[i] = float(heatmap[max(0, r - radius): min(h, r + radius + 1), max(0, c - radius): min(w, c + radius + 1)].mean())
    return Candidates(cands.rows, cands.cols, cands.points, cands.bodies, scores)


def _finish(obs: Observation, rows, cols, bodies, scores) -> Candidates:
    rows, cols = np.asarray(rows, int), np.asarray(cols, int)
    pts = backproject_pixels(obs.camera, obs.depth, rows, cols)
    return Candidates(rows, cols, pts, np.asarray(bodies, int), np.asarray(scores, float))


def in_workspace(points: np.ndarray, workspace) -> np.ndarray:
    """Boolean mask of points inside the axis-aligned box (lo, hi); all True when no box."""
    if workspace is None:
        return np.ones(len(points), bool)
    lo, hi = np.asarray(workspace[0], float), np.asarray(workspace[1], float)
    return np.all((points >= lo) & (points <= hi), axis=1)


def merge_candidates(cands: Candidates, cfg: ProposalConfig, workspace) -> Candidates:
    """Workspace filter, then Mean Shift; each mode keeps its best-scoring member (ties: nearest)."""
    cands = cands.take(np.flatnonzero(in_workspace(cands.points, workspace)))
    if len(cands) == 0:
        raise KeypointError(f"every candidate lies outside the workspace {workspace}")
    modes, labels = mean_shift(cands.points, cfg.bandwidth)
    keep = []
    for j, mode in enumerate(modes):
        idx = np.flatnonzero(labels == j)
        if len(idx) == 0:
            continue
        dist = np.linalg.norm(cands.points[idx] - mode, axis=1)
        keep.append(idx[np.lexsort((dist, -cands.scores[idx]))[0]])
    return cands.take(np.array(keep, dtype=int))


def table_workspace(model, data, margin: float = 0.05, height: float = 0.5):
    """Box over the robosuite table top: its footprint plus ``margin``, up to ``height`` above it.

    Returns None when the model has no body named ``table`` (then nothing is filtered).
    """
    import mujoco

    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "table")
    if tid < 0:
        return None
    boxes = [g for g in range(model.ngeom) if model.geom_bodyid[g] == tid and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    if not boxes:
        return None
    corners = []
    for g in boxes:
        half = model.geom_size[g]
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        rot = np.asarray(data.geom_xmat[g]).reshape(3, 3)
        corners.append((signs * half) @ rot.T + data.geom_xpos[g])
    c = np.concatenate(corners)
    lo, hi = c.min(0), c.max(0)
    return (tuple(lo[:2] - margin) + (hi[2] - 0.01,), tuple(hi[:2] + margin) + (hi[2] + height,))


def body_name(model, body_id: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(body_id)) or f"body{int(body_id)}"


def eef_anchor(model, data, site: str = DEFAULT_EEF_SITE) -> tuple[np.ndarray, int]:
    """World position of the end-effector site and the body it is attached to."""
    import mujoco

    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise KeypointError(f"end-effector site {site!r} not in the model")
    return np.array(data.site_xpos[sid]), int(model.site_bodyid[sid])


def assemble(obs: Observation, cands: Candidates, model, data, eef: tuple[np.ndarray, int], source: str,
             order: str, labels: dict[int, str] | None = None, max_keypoints: int | None = None,
             meta: dict | None = None) -> KeypointSet:
    """Number the merged candidates after the end-effector (0) and bind each to its body.

    ``order="image"`` numbers by image position (rows, then columns; mask source),
    ``order="score"`` by descending relevance (CLIP source).
    """
    if order == "image":
        idx = np.lexsort((cands.cols, cands.rows))
    elif order == "score":
        idx = np.lexsort((cands.cols, cands.rows, -cands.scores))
    else:
        raise ConfigError(f"order={order!r}: expected 'image' or 'score'")
    if max_keypoints is not None:
        if order == "image":  # keep the best-scoring ones, still numbered by position
            best = set(np.lexsort((cands.cols, cands.rows, -cands.scores))[:max_keypoints].tolist())
            idx = np.array([i for i in idx if i in best], dtype=int)
        else:
            idx = idx[:max_keypoints]
    labels = labels or {}
    eef_pos, eef_body = eef
    uv, _ = project(obs.camera, eef_pos[None])
    kps = [Detection(Keypoint(0, END_EFFECTOR, to_body_frame(model, data, eef_body, eef_pos)), eef_pos,
                     (int(round(uv[0, 0])), int(round(uv[0, 1]))), body_name(model, eef_body), eef_body, 1.0)]
    for n, i in enumerate(idx, start=1):
        b = int(cands.bodies[i])
        p = cands.points[i]
        kps.append(Detection(Keypoint(n, labels.get(b, ""), to_body_frame(model, data, b, p)), p,
                             (int(cands.cols[i]), int(cands.rows[i])), body_name(model, b), b, float(cands.scores[i])))
    return KeypointSet(tuple(kps), source, obs.camera_name, obs.seg.shape, meta or {})
