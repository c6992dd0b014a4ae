"""Pinhole camera maths for MuJoCo cameras in the OpenCV convention.

Keypoints are found in pixels and used in metres, so projection and back-projection
must agree exactly with what the renderer drew. MuJoCo cameras look along -z with +y
up; OpenCV cameras look along +z with +y down. We convert once here (``cam_to_world``
is always OpenCV) so every other module speaks a single convention.

Pixel convention: pixel ``(u, v)`` = (column, row) has its centre at integer
coordinates, so the principal point of a W x H image is ``((W-1)/2, (H-1)/2)``.
MuJoCo renders a symmetric frustum with vertical field of view ``fovy`` and square
pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KeypointError

# MuJoCo camera axes (x right, y up, z backwards) -> OpenCV (x right, y down, z forward).
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraParams:
    """Intrinsics ``K`` (3x3) and OpenCV-convention ``cam_to_world`` (4x4) of one image."""

    K: np.ndarray
    cam_to_world: np.ndarray
    height: int
    width: int

    @property
    def world_to_cam(self) -> np.ndarray:
        """Inverse extrinsics, exact for rigid transforms."""
        r = self.cam_to_world[:3, :3]
        t = self.cam_to_world[:3, 3]
        out = np.eye(4)
        out[:3, :3] = r.T
        out[:3, 3] = -r.T @ t
        return out


def intrinsics_from_fovy(fovy_deg: float, height: int, width: int) -> np.ndarray:
    """K of MuJoCo's symmetric frustum: focal length from the vertical field of view."""
    if not (0.0 < fovy_deg < 180.0):
        raise KeypointError(f"fovy={fovy_deg}: expected a field of view in (0, 180) degrees")
    if height <= 0 or width <= 0:
        raise KeypointError(f"image size {height}x{width}: expected positive sizes")
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def camera_from_mujoco(model, data, name: str, height: int, width: int) -> CameraParams:
    """CameraParams of a named MuJoCo camera at the current (forwarded) ``data``."""
    import mujoco

    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam_id < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise KeypointError(f"camera {name!r} not in the model; cameras: {names}")
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(data.cam_xmat[cam_id]).reshape(3, 3) @ _MJ_TO_CV
    pose[:3, 3] = data.cam_xpos[cam_id]
    K = intrinsics_from_fovy(float(model.cam_fovy[cam_id]), height, width)
    return CameraParams(K=K, cam_to_world=pose, height=height, width=width)


def project(cam: CameraParams, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> continuous pixels (N, 2) as (u, v) and camera depths (N,).

    Depth is the z distance along the optical axis (what MuJoCo's depth buffer holds),
    not the Euclidean range.
    """
    pts = np.atleast_2d(np.asarray(points_world, dtype=float))
    w2c = cam.world_to_cam
    pc = pts @ w2c[:3, :3].T + w2c[:3, 3]
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (pc[:, :2] / z[:, None]) * np.diag(cam.K)[:2] + cam.K[:2, 2]
    return uv, z


def backproject(cam: CameraParams, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) as (u, v) with z-depths (N,) -> world points (N, 3)."""
    uv = np.atleast_2d(np.asarray(uv, dtype=float))
    z = np.asarray(depth, dtype=float).reshape(-1)
    if uv.shape[0] != z.shape[0]:
        raise KeypointError(f"{uv.shape[0]} pixels but {z.shape[0]} depths")
    fx, fy = cam.K[0, 0], cam.K[1, 1]
    cx, cy = cam.K[0, 2], cam.K[1, 2]
    pc = np.stack([(uv[:, 0] - cx) / fx * z, (uv[:, 1] - cy) / fy * z, z], axis=1)
    return pc @ cam.cam_to_world[:3, :3].T + cam.cam_to_world[:3, 3]


def backproject_pixels(cam: CameraParams, depth_image: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """World points of integer pixels (rows, cols) read from a metric depth image."""
    if depth_image.shape != (cam.height, cam.width):
        raise KeypointError(f"depth image {depth_image.shape} does not match camera {cam.height}x{cam.width}")
    rows = np.asarray(rows, dtype=int)
    cols = np.asarray(cols, dtype=int)
    uv = np.stack([cols, rows], axis=1).astype(float)
    return backproject(cam, uv, depth_image[rows, cols])


def depth_at(depth_image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Depth at continuous pixels (N, 2): bilinear in inverse depth, which is exact on planes.

    Reading the nearest pixel instead is off by the surface slope times half a pixel
    (several mm at 1 m in a 128-pixel image).
    """
    uv = np.atleast_2d(np.asarray(uv, dtype=float))
    h, w = depth_image.shape
    u = np.clip(uv[:, 0], 0, w - 1)
    v = np.clip(uv[:, 1], 0, h - 1)
    u0 = np.minimum(np.floor(u).astype(int), w - 2)
    v0 = np.minimum(np.floor(v).astype(int), h - 2)
    fu, fv = u - u0, v - v0
    inv = 1.0 / np.asarray(depth_image, dtype=float)
    val = (inv[v0, u0] * (1 - fu) * (1 - fv) + inv[v0, u0 + 1] * fu * (1 - fv)
           + inv[v0 + 1, u0] * (1 - fu) * fv + inv[v0 + 1, u0 + 1] * fu * fv)
    return 1.0 / val
