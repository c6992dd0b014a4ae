"""Procedural MJCF objects: a robosuite ``MujocoXMLObject`` built from an XML string.

robosuite 1.5.2 ships none of the paper's objects but a hammer, so the rest are written
here from primitives (boxes, cylinders, capsules) with joints where they articulate.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
from robosuite.models.objects import MujocoXMLObject


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.atleast_1d(v))


def geom(kind: str, name: str, pos=(0, 0, 0), size=(0.01,), rgba=(0.6, 0.6, 0.6, 1), quat=None, **attrs) -> str:
    """One collision geom (group 0, rendered too) as an XML element string."""
    extra = "".join(f' {k}="{v}"' for k, v in attrs.items())
    q = f' quat="{_fmt(quat)}"' if quat is not None else ""
    return f'<geom type="{kind}" name="{name}" pos="{_fmt(pos)}" size="{_fmt(size)}"{q} rgba="{_fmt(rgba)}" group="0"{extra}/>'


def capsule(name: str, a, b, radius: float, rgba=(0.6, 0.6, 0.6, 1), **attrs) -> str:
    extra = "".join(f' {k}="{v}"' for k, v in attrs.items())
    return f'<geom type="capsule" name="{name}" fromto="{_fmt(list(a) + list(b))}" size="{radius:.6g}" rgba="{_fmt(rgba)}" group="0"{extra}/>'


def site(name: str, pos=(0, 0, 0), quat=None) -> str:
    q = f' quat="{_fmt(quat)}"' if quat is not None else ""
    return f'<site name="{name}" pos="{_fmt(pos)}"{q} size="0.003" rgba="1 0 0 0" group="4"/>'


def quat_axis(axis, angle: float) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion of a rotation by ``angle`` about ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


@dataclass
class ObjectInfo:
    """What the scene builder needs beyond the MJCF: resting height and joint start values."""

    rest_z: float  # body origin above the table top when resting upright at identity yaw
    init_qpos: dict[str, float] = field(default_factory=dict)  # internal joint (unprefixed) -> value


class ProceduralObject(MujocoXMLObject):
    """An object whose MJCF is generated in Python (no files shipped, no meshes)."""

    def __init__(self, name: str, body_xml: str, info: ObjectInfo, free: bool, top: float = 0.1, radius: float = 0.05):
        xml = (
            f'<mujoco model="{name}"><worldbody><body><body name="object">{body_xml}</body>'
            f'<site rgba="0 0 0 0" size="0.005" pos="0 0 {-info.rest_z:.6g}" name="bottom_site"/>'
            f'<site rgba="0 0 0 0" size="0.005" pos="0 0 {top:.6g}" name="top_site"/>'
            f'<site rgba="0 0 0 0" size="0.005" pos="{radius:.6g} {radius:.6g} 0" name="horizontal_radius_site"/>'
            "</body></worldbody></mujoco>"
        )
        fd, path = tempfile.mkstemp(suffix=".xml", prefix=f"hybridgen_{name}_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(xml)
            super().__init__(path, name=name, joints="default" if free else None, obj_type="all", duplicate_collision_geoms=False)
        finally:
            os.unlink(path)
        self.info = info

    def joint_name(self, joint: str) -> str:
        """Full (prefixed) MuJoCo name of one of this object's internal joints."""
        return self.naming_prefix + joint
