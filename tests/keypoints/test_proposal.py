"""Proposal on a tiny rendered two-box scene: mask source, CLIP source with planted relevance, binding."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from hybridgen.errors import ConfigError, KeypointError
from hybridgen.keypoints import (
    MujocoViewer,
    ProposalConfig,
    annotate,
    positions_from_poses,
    propose_keypoints,
    save_png,
    world_positions,
)
from hybridgen.keypoints.camera import project

from .conftest import WORKSPACE, body_surface_distance


@pytest.fixture(scope="module")
def scene(tiny):
    model, data = tiny
    viewer = MujocoViewer(model, 96, 128)
    obs = viewer.observe(data, "cam")
    viewer.close()
    ids = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("boxA", "boxB", "hand")}
    return model, data, obs, ids


def _cfg(**kw) -> ProposalConfig:
    return ProposalConfig(workspace=WORKSPACE, **kw)


def test_mask_proposal_on_surfaces_and_numbered(scene):
    model, data, obs, ids = scene
    objects = {"red": ids["boxA"], "blue": ids["boxB"]}
    res = propose_keypoints(obs, model, data, objects, _cfg(), eef_site="grip")
    kps = res.keypoints
    # a 10 cm cube (13 cm seen across) and a 16 cm bar: ceil(extent / 4 cm) = 4 parts each
    assert kps.source == "mask" and res.heatmap is None and res.candidates == 8
    assert [k.keypoint.index for k in kps.detections] == list(range(len(kps)))
    k0 = kps.detections[0]
    assert k0.mujoco_body == "hand" and k0.keypoint.body == "end_effector" and np.allclose(k0.world, [0.0, 0.1, 0.4])
    rest = kps.detections[1:]
    assert {k.mujoco_body for k in rest} == {"boxA", "boxB"}
    for k in rest:
        assert body_surface_distance(model, data, k.body_id, k.world) < 0.01
        # the stored pixel is where the point projects
        uv, _ = project(obs.camera, k.world[None])
        assert np.abs(uv[0] - np.array(k.pixel)).max() <= 0.5 + 1e-6
    # numbered by image position (rows, then columns)
    rows = [k.pixel[1] for k in rest]
    assert rows == sorted(rows)
    assert sum(k.mujoco_body == "boxA" for k in rest) == 4 and sum(k.mujoco_body == "boxB" for k in rest) == 4
    # Mean Shift at 1.5 cm leaves no two keypoints of the set closer than the bandwidth
    pts = kps.world[1:]
    gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
    assert gaps.min() >= 0.015 - 1e-9
    # a 6 cm bandwidth (one keypoint per object, the old default) merges parts
    coarse = propose_keypoints(obs, model, data, objects, _cfg(bandwidth=0.06), eef_site="grip").keypoints
    assert len(coarse) < len(kps)
    json.dumps(kps.to_dict())


def test_keypoints_per_object_grow_with_its_extent(scene):
    from hybridgen.keypoints.proposal import extent

    model, data, obs, ids = scene
    objects = {"red": ids["boxA"], "blue": ids["boxB"]}

    def per_body(**kw):
        kps = propose_keypoints(obs, model, data, objects, _cfg(**kw), eef_site="grip").keypoints
        return [sum(k.body_id == ids[b] for k in kps.detections) for b in ("boxA", "boxB")]

    assert per_body(part_size=1.0) == [1, 1]  # a part bigger than either box: one keypoint each
    assert per_body(part_size=0.07) == [2, 3]  # 13 cm / 7 -> 2, 16 cm / 7 -> 3
    assert per_body(part_size=0.01, clusters_per_object=5) == [5, 5]  # capped
    # extent is the principal-axis spread: a 10 x 2 x 1 cm slab of points measures ~10 cm whatever its rotation
    rng = np.random.default_rng(0)
    slab = rng.uniform([-0.05, -0.01, -0.005], [0.05, 0.01, 0.005], (2000, 3))
    c, s_ = np.cos(0.6), np.sin(0.6)
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    assert abs(extent(slab @ rot.T) - 0.096) < 0.003
    with pytest.raises(ConfigError, match="part_size"):
        ProposalConfig(part_size=0.0)


def test_mask_proposal_is_deterministic(scene):
    model, data, obs, ids = scene
    a = propose_keypoints(obs, model, data, {"red": ids["boxA"]}, _cfg(seed=3), eef_site="grip").keypoints
    b = propose_keypoints(obs, model, data, {"red": ids["boxA"]}, _cfg(seed=3), eef_site="grip").keypoints
    assert a.to_dict() == b.to_dict()


def test_workspace_filter_drops_outside_candidates(scene):
    model, data, obs, ids = scene
    objects = {"red": ids["boxA"], "blue": ids["boxB"]}
    # a box covering only x > 0 keeps boxA (x = 0.2) and drops boxB (x = -0.2)
    cfg = ProposalConfig(workspace=((0.0, -1.0, -1.0), (1.0, 1.0, 1.0)), bandwidth=0.02)
    kps = propose_keypoints(obs, model, data, objects, cfg, eef_site="grip").keypoints
    assert {k.mujoco_body for k in kps.detections[1:]} == {"boxA"}
    with pytest.raises(KeypointError, match="outside the workspace"):
        propose_keypoints(obs, model, data, objects, ProposalConfig(workspace=((5, 5, 5), (6, 6, 6))), eef_site="grip")
    with pytest.raises(ConfigError):
        ProposalConfig(workspace=((0, 0, 0), (0, 1, 1)))


def test_invisible_or_missing_objects_raise(scene):
    model, data, obs, ids = scene
    with pytest.raises(KeypointError, match="is visible in camera"):
        propose_keypoints(obs, model, data, {"hand": ids["hand"] + 100}, _cfg(), eef_site="grip")
    with pytest.raises(KeypointError, match="needs the task objects"):
        propose_keypoints(obs, model, data, {}, _cfg(), eef_site="grip")
    with pytest.raises(KeypointError, match="end-effector site"):
        propose_keypoints(obs, model, data, {"red": ids["boxA"]}, _cfg(), eef_site="nope")


class PixelPlantedEncoder:
    """An 8x8 patch grid whose patches over the ``target`` pixels point along the text embedding."""

    def __init__(self, target_mask: np.ndarray, dim: int = 8):
        self.mask = target_mask
        self.text = np.eye(dim)[0]
        self.dim = dim

    def encode_text(self, text: str) -> np.ndarray:
        return self.text

    def encode_image(self, rgb: np.ndarray) -> np.ndarray:
        h, w = self.mask.shape
        g = 8
        cover = self.mask.reshape(g, h // g, g, w // g).mean(axis=(1, 3))  # share of target pixels per patch
        feats = np.zeros((g, g, self.dim))
        feats[..., 0] = cover
        feats[..., 1] = 1.0 - cover
        return feats


def test_clip_source_follows_planted_relevance(scene):
    model, data, obs, ids = scene
    objects = {"red": ids["boxA"], "blue": ids["boxB"]}
    enc = PixelPlantedEncoder(obs.seg == ids["boxB"])
    res = propose_keypoints(obs, model, data, objects, _cfg(), encoder=enc, text="the blue box", eef_site="grip")
    kps = res.keypoints
    assert kps.source == "clip" and res.heatmap.shape == obs.seg.shape
    # the heatmap is high on the blue box and ~0 on the red one; the top-ranked keypoint (1) lies on it
    on_b, on_a = res.heatmap[obs.seg == ids["boxB"]], res.heatmap[obs.seg == ids["boxA"]]
    assert on_b.mean() > 0.2 and np.abs(on_a).max() < 0.05
    assert kps.detections[1].mujoco_body == "boxB"
    scores = [k.score for k in kps.detections[1:]]
    assert scores == sorted(scores, reverse=True)
    assert kps.detections[1].score > 0.3
    assert all(k.score < 0.05 for k in kps.detections[1:] if k.mujoco_body == "boxA")
    for k in kps.detections[1:]:
        assert body_surface_distance(model, data, k.body_id, k.world) < 0.01
    # without task objects the CLIP source may use any non-robot body pixel, still ranked by relevance
    free = propose_keypoints(obs, model, data, {}, _cfg(clip_clusters=6), encoder=enc, text="x", eef_site="grip").keypoints
    assert free.detections[1].mujoco_body == "boxB"
    assert propose_keypoints(obs, model, data, objects, _cfg(max_keypoints=1), encoder=enc,
                             text="x", eef_site="grip").keypoints.bodies == ["hand", "boxB"]
    with pytest.raises(KeypointError, match="task description"):
        propose_keypoints(obs, model, data, objects, _cfg(), encoder=enc, text="", eef_site="grip")


def test_keypoints_follow_their_body(scene):
    model, _, obs, ids = scene
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    objects = {"red": ids["boxA"], "blue": ids["boxB"]}
    kps = propose_keypoints(obs, model, data, objects, _cfg(bandwidth=0.02), eef_site="grip").keypoints
    before = world_positions(kps, model, data)
    assert np.allclose(before, kps.world)
    # move boxA: translate and turn 90 degrees about z via its free joint
    adr = model.jnt_qposadr[model.body_jntadr[ids["boxA"]]]
    data.qpos[adr:adr + 3] = [0.1, 0.3, 0.05]
    data.qpos[adr + 3:adr + 7] = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    mujoco.mj_forward(model, data)
    after = world_positions(kps, model, data)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for k, p0, p1 in zip(kps.detections, before, after):
        if k.mujoco_body == "boxA":
            assert np.allclose(p1, rot @ (p0 - [0.2, 0.0, 0.05]) + [0.1, 0.3, 0.05], atol=1e-9)
            assert body_surface_distance(model, data, k.body_id, p1) < 0.01
        else:
            assert np.allclose(p1, p0)
    # the same from hypothetical poses (what the planner does with a grasped object)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, [0.1, 0.3, 0.05]
    assert np.allclose(positions_from_poses(kps, {"boxA": pose}), after, atol=1e-9)


def test_annotated_png_has_white_numbered_boxes(scene, tmp_path):
    from PIL import Image

    model, data, obs, ids = scene
    kps = propose_keypoints(obs, model, data, {"red": ids["boxA"], "blue": ids["boxB"]}, _cfg(),
                            eef_site="grip").keypoints
    img = annotate(obs.rgb, kps)
    assert img.shape == obs.rgb.shape and img.dtype == np.uint8
    for k in kps.detections:
        u, v = k.pixel
        patch = img[max(v - 6, 0):v + 7, max(u - 6, 0):u + 7].reshape(-1, 3)
        assert (patch == 255).all(axis=1).any()  # white box
        assert ((patch[:, 0] > 150) & (patch[:, 1] < 100) & (patch[:, 2] < 100)).any()  # red digit
    assert not np.array_equal(img, obs.rgb) and np.array_equal(obs.rgb, obs.rgb.copy())
    path = save_png(img, tmp_path / "sub" / "kp.png")
    assert np.array_equal(np.asarray(Image.open(path).convert("RGB")), img)
