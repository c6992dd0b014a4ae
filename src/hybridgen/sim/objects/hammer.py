"""robosuite's hammer at a fixed size, re-expressed so that identity orientation lies flat.

Placement sets a pure yaw quaternion, so an object's identity pose must be its resting
pose; robosuite's hammer stands on its handle end at identity (its handle is body z).
"""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import HammerObject

from .base import ObjectInfo
from .dims import HAMMER

# rotation taking robosuite's hammer axes (x across the head, y thin, z handle) to ours
# (x handle, y across the head, z thin): 120 degrees about (1, 1, 1)
_Q_FLAT = np.array([0.5, 0.5, 0.5, 0.5])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


class FlatHammer(HammerObject):
    """HammerObject with fixed dimensions (``dims.HAMMER``) and its geoms rotated to lie flat."""

    def __init__(self, name: str = "hammer"):
        d = HAMMER
        super().__init__(
            name, handle_shape="box", handle_radius=d.handle_half, handle_length=d.handle_length,
            handle_density=d.handle_density, handle_friction=d.handle_friction, rng=np.random.default_rng(0),
        )
        self.info = ObjectInfo(rest_z=d.head_half)

    def _get_geom_attrs(self) -> dict:
        self.head_halfsize = HAMMER.head_half  # robosuite draws it at random; fix it
        attrs = super()._get_geom_attrs()
        attrs["geom_locations"] = [(float(c), float(a), float(b)) for a, b, c in attrs["geom_locations"]]
        attrs["geom_quats"] = [tuple(_qmul(_Q_FLAT, np.asarray(q, dtype=float))) for q in attrs["geom_quats"]]
        tx, ty, tz = attrs["total_size"]
        attrs["total_size"] = np.array([tz, tx, ty])
        return attrs

    @property
    def bottom_offset(self) -> np.ndarray:
        return np.array([0.0, 0.0, -HAMMER.head_half])

    @property
    def top_offset(self) -> np.ndarray:
        return np.array([0.0, 0.0, HAMMER.head_half])

    def joint_name(self, joint: str) -> str:
        return self.naming_prefix + joint


def hammer(name: str = "hammer") -> FlatHammer:
    return FlatHammer(name)
