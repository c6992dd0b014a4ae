"""Body of ``hybridgen keypoints``: render a task scene, propose keypoints, write PNG + JSON.

The CLI only parses arguments and calls :func:`run_keypoints`, so the same code path
serves the command line, the pipeline and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..constraints.bundled import available_families
from ..errors import ConfigError, KeypointError
from ..sim import SimState, make_env
from .annotate import annotate, heatmap_image, save_png
from .bundled import bundled_keypoints
from .extract import extract_from_env
from .binding import Detection
from .camera import project
from .keypoint import Keypoint, env_poses
from .named import resolve_named
from .proposal import ProposalConfig
from .relevance import OpenClipDense, parse_clip_spec
from .serialize import placed_to_dict, write_record


def build_encoder(clip: str | None, device: str = "cpu", input_size: int | None = None) -> OpenClipDense | None:
    """``MODEL[:WEIGHTS]`` -> a dense CLIP encoder; None (mask source) when no spec is given."""
    if clip is None:
        return None
    model, weights = parse_clip_spec(clip)
    return OpenClipDense(model, weights, device=device, input_size=input_size)


def run_keypoints(task: str, seed: int = 0, clip: str | None = None, out_png: str | Path = "kp.png",
                  out_json: str | Path | None = "kp.json", camera: str = "agentview", height: int = 256,
                  width: int = 256, bandwidth: float | None = None, heatmap_png: str | Path | None = None,
                  env=None, part_size: float | None = None) -> dict:
    """Propose keypoints for ``task`` at reset ``seed``; returns the JSON record it writes.

    ``clip`` (``MODEL[:WEIGHTS]``) selects the CLIP source; without it the simulator's
    instance masks are used (no weights can be downloaded on these machines). ``env``
    reuses an existing ``hybridgen.sim`` env instead of building one. ``bandwidth`` /
    ``part_size`` override :class:`ProposalConfig`'s (None: its defaults, the ones ``run`` uses).
    """
    if height < 32 or width < 32:
        raise ConfigError(f"image size {height}x{width}: expected at least 32x32")
    encoder = build_encoder(clip)
    own_env = env is None
    if own_env:
        env = make_env(task)
    try:
        env.reset(seed)
        over = {k: v for k, v in (("bandwidth", bandwidth), ("part_size", part_size)) if v is not None}
        result, obs = extract_from_env(env, camera, height, width, ProposalConfig(**over),
                                       encoder, source_name=f"clip:{encoder.name}" if encoder else None)
        named = bundled_named_keypoints(env)
    finally:
        if own_env:
            env.close()
    record = {"task": task, "seed": seed, **result.keypoints.to_dict(), "candidates": result.candidates}
    if named:
        record["bundled"] = named
    save_png(annotate(obs.rgb, result.keypoints), out_png)
    if heatmap_png is not None and result.heatmap is not None:
        save_png(heatmap_image(result.heatmap), heatmap_png)
    if out_json is not None:
        write_record(out_json, record)
    return record


def bundled_named_keypoints(env) -> list[dict]:  # noqa: ANN001 - a hybridgen.sim SimEnv
    """The offline program's named keypoints in this scene (empty when the family has none).

    They are what stage 1 plans with under the offline backend; placing each on its body
    here also checks that every body the key names exists in the task's model.
    """
    family = env.task.family
    if family not in available_families():
        return []
    out = []
    for k in bundled_keypoints(family):
        try:
            poses = env_poses(env, [k.body])
        except Exception as exc:  # noqa: BLE001 - SimError for a body the model lacks
            raise KeypointError(f"bundled keypoint {k.index} ({k.name}): {exc}") from None
        out.append(placed_to_dict(k, k.world(poses)))
    return out


@dataclass(frozen=True)
class SceneKeypoints:
    """One extraction in one scene: the numbered keypoints, the image they are drawn in, their JSON record.

    The same list is what the model is shown and what the planner places in every new scene
    (through each keypoint's body frame), so index i names one physical point throughout.
    """

    keypoints: tuple[Keypoint, ...]
    image: np.ndarray
    record: dict

    def write(self, out_png: str | Path, out_json: str | Path) -> None:
        save_png(self.image, out_png)
        write_record(out_json, self.record)


def source_scene(first_state, model_xml: str, env, scene: dict | None = None,  # noqa: ANN001
                 named: tuple[Keypoint, ...] | None = None) -> SceneKeypoints:
    """Keypoints of a source demo's first frame (``scene`` describes it in the record).

    With ``named`` (the offline program's hand-placed keypoints) each is resolved onto the
    extraction (:func:`resolve_named`): the record gets ``named_mapping`` {named index: run
    index} and ``named_added`` (the ones no extracted keypoint matched, appended and drawn).
    """
    env.set_state(SimState(flat=first_state, model_xml=model_xml))
    result, obs = extract_from_env(env)
    kset, extra = result.keypoints, {}
    if named:
        run_list, mapping, added = resolve_named(kset.keypoints, named)
        kset = replace(kset, detections=kset.detections + tuple(_detect(env, obs, run_list[i]) for i in added))
        extra = {"named_mapping": {str(k): v for k, v in mapping.items()}, "named_added": added}
    record = {**(scene or {}), **kset.to_dict(), "candidates": result.candidates, **extra}
    placed = bundled_named_keypoints(env)
    if placed:
        record["bundled"] = placed
    return SceneKeypoints(kset.keypoints, annotate(obs.rgb, kset), record)


def _detect(env, obs, k: Keypoint) -> Detection:  # noqa: ANN001 - a SimEnv and its Observation
    """A keypoint placed in the env's scene as a detection (world point, pixel, body) for drawing and the record."""
    world = k.world(env_poses(env, [k.body]))
    uv, _ = project(obs.camera, world[None])
    body = env.task.objects.get(k.body, k.body)  # a task object's MuJoCo body, else the name itself
    return Detection(k, world, (int(round(uv[0, 0])), int(round(uv[0, 1]))), body, env.body_id(body), 1.0)


def annotated_scene(first_state, model_xml: str, env) -> np.ndarray:  # noqa: ANN001 - a hybridgen.sim SimEnv
    """The keypoint-annotated first frame of a source demo, the image the constraint prompt sends."""
    return source_scene(first_state, model_xml, env).image
