"""One camera's view of the scene: RGB, metric depth, body-id segmentation and camera.

Keypoint proposal needs all four from the same instant. They come either from the
project's simulator wrapper (``env.render`` / ``env.camera``) or, for raw MuJoCo
models (tests, other tools), from ``mujoco.Renderer`` directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KeypointError
from .camera import CameraParams, camera_from_mujoco


@dataclass(frozen=True)
class Observation:
    """A rendered view; ``seg`` holds MuJoCo body ids, -1 where no geom was hit."""

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    camera: CameraParams
    camera_name: str


class MujocoViewer:
    """Renders RGB, depth and body-id segmentation of a raw ``MjModel``/``MjData`` pair.

    Keeps one ``mujoco.Renderer`` per size because creating a GL context costs far more
    than a frame.
    """

    def __init__(self, model, height: int, width: int):
        import mujoco

        self._mujoco = mujoco
        self.model = model
        self.height, self.width = height, width
        self._renderer = mujoco.Renderer(model, height, width)

    def observe(self, data, camera: str) -> Observation:
        """Render all three buffers of ``camera`` at the current ``data``."""
        mj = self._mujoco
        r = self._renderer
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        r.update_scene(data, camera=camera)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, camera=camera)
        depth = r.render().astype(np.float64)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=camera)
        raw = r.render()
        r.disable_segmentation_rendering()
        seg = geom_seg_to_bodies(self.model, raw[..., 0], raw[..., 1], int(mj.mjtObj.mjOBJ_GEOM))
        cam = camera_from_mujoco(self.model, data, camera, self.height, self.width)
        return Observation(rgb=rgb, depth=depth, seg=seg, camera=cam, camera_name=camera)

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()


def geom_seg_to_bodies(model, obj_ids: np.ndarray, obj_types: np.ndarray, geom_type: int) -> np.ndarray:
    """MuJoCo's (object id, object type) segmentation -> body id per pixel, -1 elsewhere."""
    seg = np.full(obj_ids.shape, -1, dtype=np.int32)
    hit = (obj_types == geom_type) & (obj_ids >= 0)
    seg[hit] = np.asarray(model.geom_bodyid)[obj_ids[hit]]
    return seg


def observe_env(env, camera: str, height: int, width: int) -> Observation:
    """Observation from the project's simulator wrapper (``hybridgen.sim``).

    Intrinsics come from :func:`camera_from_mujoco` rather than ``env.camera`` so that
    back-projection uses this package's pixel convention (integer pixel centres,
    principal point ``(W-1)/2``); a half-pixel mismatch is ~1.5 mm at 1 m.
    """
    frame = env.render(camera=camera, height=height, width=width, depth=True, segmentation=True)
    if frame.depth is None or frame.seg is None:
        raise KeypointError(f"camera {camera!r}: the simulator returned no depth or segmentation")
    cam = camera_from_mujoco(env.mj_model, env.mj_data, camera, height, width)
    return Observation(rgb=np.asarray(frame.rgb), depth=np.asarray(frame.depth, float),
                       seg=np.asarray(frame.seg, np.int32), camera=cam, camera_name=camera)
