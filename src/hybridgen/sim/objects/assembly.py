"""Three-piece assembly: base with a square socket, piece_1 (block + peg), piece_2 (holed plate)."""

from __future__ import annotations

from .base import ObjectInfo, ProceduralObject, geom, site
from .dims import ASSEMBLY

_GREY = (0.35, 0.35, 0.4, 1)


def _square_ring(prefix: str, z: float, inner: float, wall: float, half_h: float, rgba, **attrs) -> list[str]:
    """Four boxes around a square hole of half width ``inner``, centred at height ``z``."""
    c = inner + wall / 2
    long = inner + wall
    return [
        geom("box", f"{prefix}0", pos=(c, 0, z), size=(wall / 2, long, half_h), rgba=rgba, **attrs),
        geom("box", f"{prefix}1", pos=(-c, 0, z), size=(wall / 2, long, half_h), rgba=rgba, **attrs),
        geom("box", f"{prefix}2", pos=(0, c, z), size=(inner, wall / 2, half_h), rgba=rgba, **attrs),
        geom("box", f"{prefix}3", pos=(0, -c, z), size=(inner, wall / 2, half_h), rgba=rgba, **attrs),
    ]


def assembly_base(name: str = "base") -> ProceduralObject:
    d = ASSEMBLY
    parts = [geom("box", "plate", pos=(0, 0, d.base_half[2]), size=d.base_half, rgba=_GREY)]
    parts += _square_ring("socket", d.socket_floor + d.socket_height / 2, d.socket_inner, d.socket_wall, d.socket_height / 2, _GREY)
    parts.append(site("socket", (0, 0, d.socket_floor)))
    return ProceduralObject(name, "".join(parts), ObjectInfo(rest_z=0.0), free=False, top=d.socket_floor + d.socket_height, radius=d.base_half[0])


def piece_1(name: str = "piece_1") -> ProceduralObject:
    d = ASSEMBLY
    h = d.p1_half[2]
    xml = geom("box", "block", size=d.p1_half, rgba=(0.8, 0.3, 0.2, 1), density="300", friction="1.2 0.005 0.0001") + geom(
        "cylinder", "peg", pos=(0, 0, h + d.peg_half), size=(d.peg_radius, d.peg_half), rgba=(0.8, 0.5, 0.2, 1), density="300"
    ) + site("peg_base", (0, 0, h))
    return ProceduralObject(name, xml, ObjectInfo(rest_z=h), free=True, top=h + 2 * d.peg_half, radius=d.p1_half[0])


def piece_2(name: str = "piece_2") -> ProceduralObject:
    d = ASSEMBLY
    parts = _square_ring("ring", 0.0, d.p2_hole, d.p2_outer - d.p2_hole, d.p2_half_h, (0.2, 0.6, 0.3, 1), density="300",
                         friction="1.2 0.005 0.0001")
    return ProceduralObject(name, "".join(parts), ObjectInfo(rest_z=d.p2_half_h), free=True, top=d.p2_half_h, radius=d.p2_outer)
