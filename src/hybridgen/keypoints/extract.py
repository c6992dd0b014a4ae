"""Keypoint extraction end to end: observation + task objects (+ CLIP) -> numbered keypoints.

This is the entry point the pipeline calls; it picks the source (CLIP relevance when
an encoder is given, instance masks otherwise) and records which one was used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KeypointError
from .binding import KeypointSet
from .proposal import (
    DEFAULT_EEF_SITE,
    ProposalConfig,
    assemble,
    eef_anchor,
    heatmap_candidates,
    mask_candidates,
    merge_candidates,
    score_candidates,
    table_workspace,
)
from .relevance import DenseEncoder, relevance_heatmap
from .scene import Observation, observe_env

ROBOT_PREFIXES = ("robot", "gripper", "mount")


@dataclass(frozen=True)
class ProposalResult:
    """The keypoints and, for the CLIP source, the (H, W) heatmap they came from."""

    keypoints: KeypointSet
    heatmap: np.ndarray | None
    candidates: int


def _robot_bodies(model) -> np.ndarray:
    """Ids of robot, gripper and mount bodies (robosuite names): never keypoints except 0."""
    import mujoco

    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(model.nbody)]
    return np.array([b for b, n in enumerate(names) if n.startswith(ROBOT_PREFIXES)], dtype=int)


def propose_keypoints(obs: Observation, model, data, objects: dict[str, int], cfg: ProposalConfig = ProposalConfig(),
                      encoder: DenseEncoder | None = None, text: str | None = None,
                      eef_site: str = DEFAULT_EEF_SITE, source_name: str | None = None) -> ProposalResult:
    """Propose keypoints in ``obs`` for the task ``objects`` {logical name: body id}.

    The task objects' instance masks give the candidates (several per object, by extent);
    with ``encoder`` (and the task ``text``) CLIP relevance scores and ranks those same
    candidates, and only with no task objects does it propose its own from the heatmap
    (all non-robot pixels).
    """
    workspace = cfg.workspace if cfg.workspace is not None else table_workspace(model, data)
    labels = {b: name for name, b in objects.items()}
    eef = eef_anchor(model, data, eef_site)
    meta = {"workspace": [list(map(float, workspace[0])), list(map(float, workspace[1]))] if workspace else None,
            "bandwidth": cfg.bandwidth}
    if encoder is None:
        if not objects:
            raise KeypointError("mask-based proposal needs the task objects' bodies; none were given")
        cands = mask_candidates(obs, list(objects.values()), cfg)
        merged = merge_candidates(cands, cfg, workspace)
        kps = assemble(obs, merged, model, data, eef, "mask", "image", labels, cfg.max_keypoints, meta)
        return ProposalResult(kps, None, len(cands))
    if not text:
        raise KeypointError("the CLIP source needs the task description text")
    heatmap = relevance_heatmap(encoder, obs.rgb, text)
    if objects:
        cands = score_candidates(mask_candidates(obs, list(objects.values()), cfg), heatmap)
    else:
        allowed = (obs.seg > 0) & ~np.isin(obs.seg, _robot_bodies(model))
        cands = heatmap_candidates(obs, heatmap, allowed, cfg.clip_clusters or cfg.clusters_per_object, cfg)
    merged = merge_candidates(cands, cfg, workspace)
    meta["text"] = text
    kps = assemble(obs, merged, model, data, eef, source_name or "clip", "score", labels, cfg.max_keypoints, meta)
    return ProposalResult(kps, heatmap, len(cands))


def task_object_ids(model, objects: dict[str, str]) -> dict[str, int]:
    """{logical name: body name} -> {logical name: body id}, failing on unknown bodies."""
    import mujoco

    out = {}
    for name, body in objects.items():
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise KeypointError(f"task object {name!r}: body {body!r} not in the model")
        out[name] = bid
    return out


def extract_from_env(env, camera: str = "agentview", height: int = 256, width: int = 256,
                     cfg: ProposalConfig = ProposalConfig(), encoder: DenseEncoder | None = None,
                     source_name: str | None = None) -> tuple[ProposalResult, Observation]:
    """Render ``camera`` of a ``hybridgen.sim`` env and propose keypoints for its task."""
    obs = observe_env(env, camera, height, width)
    objects = task_object_ids(env.mj_model, dict(env.task.objects))
    result = propose_keypoints(obs, env.mj_model, env.mj_data, objects, cfg, encoder,
                               getattr(env.task, "description", None), source_name=source_name)
    return result, obs
