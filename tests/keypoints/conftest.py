"""Shared fixtures: a tiny two-box MuJoCo scene (fast to render) and surface distances."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

# Importing torchvision (open_clip imports it) after an EGL context exists segfaults with
# the CUDA torch 2.14.1 / torchvision 0.29.1 build; importing it first is fine.
try:  # pragma: no cover - depends on the optional [clip] extra
    import open_clip  # noqa: F401
except ImportError:
    pass

import numpy as np
import pytest

TINY_XML = """
<mujoco>
  <visual><global offwidth="256" offheight="256"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <camera name="cam" pos="0 -1.0 1.0" xyaxes="1 0 0 0 0.7071 0.7071" fovy="45"/>
    <body name="boxA" pos="0.2 0 0.05">
      <freejoint/>
      <geom name="boxA_g" type="box" size="0.05 0.05 0.05" rgba="1 0 0 1"/>
    </body>
    <body name="boxB" pos="-0.2 0.1 0.04">
      <freejoint/>
      <geom name="boxB_g" type="box" size="0.08 0.03 0.04" rgba="0 0 1 1"/>
    </body>
    <body name="hand" pos="0 0.1 0.4">
      <geom type="sphere" size="0.02" rgba="0 1 0 1" contype="0" conaffinity="0"/>
      <site name="grip" pos="0 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""

WORKSPACE = ((-0.6, -0.6, -0.01), (0.6, 0.6, 0.6))


@pytest.fixture(scope="module")
def tiny():
    """(model, data) of the two-box scene, forwarded."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(TINY_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def box_surface_distance(point: np.ndarray, centre: np.ndarray, rot: np.ndarray, half: np.ndarray) -> float:
    """Unsigned distance from a point to the surface of an oriented box."""
    local = rot.T @ (np.asarray(point) - centre)
    q = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(q, 0.0))
    inside = min(q.max(), 0.0)
    return float(abs(outside + inside))


def body_surface_distance(model, data, body_id: int, point: np.ndarray, group: int | None = None) -> float:
    """Distance from a point to the nearest box-geom surface of a body (all its geoms are boxes here)."""
    import mujoco

    best = np.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body_id or (group is not None and model.geom_group[g] != group):
            continue
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX, "test helper only handles boxes"
        rot = np.asarray(data.geom_xmat[g]).reshape(3, 3)
        best = min(best, box_surface_distance(point, data.geom_xpos[g], rot, model.geom_size[g]))
    return best
