"""Camera maths: exact inverse pair, and agreement with what MuJoCo renders."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import KeypointError
from hybridgen.keypoints.camera import (
    CameraParams,
    backproject,
    backproject_pixels,
    camera_from_mujoco,
    depth_at,
    intrinsics_from_fovy,
    project,
)
from hybridgen.keypoints.scene import MujocoViewer


def _look_at_camera() -> CameraParams:
    # camera at (0, -1, 1) looking at the origin, OpenCV axes
    z = np.array([0.0, 1.0, -1.0]) / np.sqrt(2)
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = [0.0, -1.0, 1.0]
    return CameraParams(intrinsics_from_fovy(45.0, 120, 160), pose, 120, 160)


def test_intrinsics_follow_fovy_and_pixel_centres():
    K = intrinsics_from_fovy(90.0, 100, 200)
    assert K[0, 0] == pytest.approx(50.0) and K[1, 1] == pytest.approx(50.0)
    assert K[0, 2] == pytest.approx(99.5) and K[1, 2] == pytest.approx(49.5)
    with pytest.raises(KeypointError):
        intrinsics_from_fovy(0.0, 10, 10)


def test_project_backproject_are_inverse():
    cam = _look_at_camera()
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.3, 0.3, size=(50, 3))
    uv, z = project(cam, pts)
    assert np.all(z > 0)
    back = backproject(cam, uv, z)
    assert np.abs(back - pts).max() < 1e-9
    # the origin is straight ahead: principal point, depth sqrt(2)
    uv0, z0 = project(cam, np.zeros((1, 3)))
    assert uv0[0] == pytest.approx([79.5, 59.5]) and z0[0] == pytest.approx(np.sqrt(2))


def test_rendered_depth_round_trip_within_2mm(tiny):
    model, data = tiny
    viewer = MujocoViewer(model, 96, 128)
    try:
        obs = viewer.observe(data, "cam")
    finally:
        viewer.close()
    # top-face centres of both boxes and floor points: world -> pixel -> rendered depth -> world
    targets = np.array([[0.2, 0.0, 0.10], [-0.2, 0.1, 0.08], [0.0, -0.2, 0.0], [0.1, 0.3, 0.0], [-0.3, -0.1, 0.0]])
    uv, z = project(obs.camera, targets)
    back = backproject(obs.camera, uv, depth_at(obs.depth, uv))
    err = np.linalg.norm(back - targets, axis=1)
    assert err.max() < 0.002, err
    # the renderer agrees with the projection: rendered depth equals the projected z
    assert np.abs(depth_at(obs.depth, uv) - z).max() < 1e-4
    # integer pixels read straight from the depth image land within a pixel footprint (~1 cm here)
    cols, rows = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
    on_grid = backproject_pixels(obs.camera, obs.depth, rows, cols)
    assert np.linalg.norm(on_grid - targets, axis=1).max() < 0.012


def test_camera_from_mujoco_matches_model(tiny):
    model, data = tiny
    cam = camera_from_mujoco(model, data, "cam", 64, 64)
    assert np.allclose(cam.cam_to_world[:3, 3], [0.0, -1.0, 1.0])
    # OpenCV z (optical axis) points from the camera down towards the origin
    assert np.allclose(cam.cam_to_world[:3, 2], np.array([0.0, 1.0, -1.0]) / np.sqrt(2), atol=1e-6)
    with pytest.raises(KeypointError, match="not in the model"):
        camera_from_mujoco(model, data, "nope", 64, 64)
