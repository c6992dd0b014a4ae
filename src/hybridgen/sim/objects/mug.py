"""A mug with a handle (CoffeePreparation, MugCleanup): wall boxes around a ring, a bottom disc, a C handle."""

from __future__ import annotations

import numpy as np

from .base import ObjectInfo, ProceduralObject, capsule, geom, quat_axis, site
from .dims import MUG

_CERAMIC = (0.9, 0.9, 0.85, 1)
_GRIP = {"density": "600", "friction": "1.2 0.005 0.0001"}


def mug(name: str = "mug") -> ProceduralObject:
    """Origin at the bottom centre; sites ``rim`` (top centre) and ``handle`` (outer bar middle)."""
    d = MUG
    rc = d.inner + d.wall / 2
    half_t = rc * np.tan(np.pi / d.segments) * 1.08
    zc = d.bottom + (d.height - d.bottom) / 2
    parts = [geom("cylinder", "bottom", pos=(0, 0, d.bottom / 2), size=(d.outer, d.bottom / 2), rgba=_CERAMIC, **_GRIP)]
    for k in range(d.segments):
        phi = 2 * np.pi * k / d.segments
        parts.append(geom("box", f"wall{k}", pos=(rc * np.cos(phi), rc * np.sin(phi), zc),
                          size=(d.wall / 2, half_t, (d.height - d.bottom) / 2), quat=quat_axis((0, 0, 1), phi), rgba=_CERAMIC, **_GRIP))
    x0, x1, r = d.outer - 0.002, d.outer + d.handle_reach, d.handle_radius
    parts += [
        capsule("handle_top", (x0, 0, d.handle_high), (x1, 0, d.handle_high), r, rgba=_CERAMIC, **_GRIP),
        capsule("handle_bar", (x1, 0, d.handle_high), (x1, 0, d.handle_low), r, rgba=_CERAMIC, **_GRIP),
        capsule("handle_low", (x1, 0, d.handle_low), (x0, 0, d.handle_low), r, rgba=_CERAMIC, **_GRIP),
        site("rim", (0, 0, d.height)),
        site("handle", (x1, 0, (d.handle_low + d.handle_high) / 2)),
    ]
    return ProceduralObject(name, "".join(parts), ObjectInfo(rest_z=0.0), free=True, top=d.height, radius=d.outer + d.handle_reach)
