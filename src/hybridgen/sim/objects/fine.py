"""Fine-manipulation objects: needle and ring tripod (Threading), coffee machine and pod (Coffee)."""

from __future__ import annotations

import numpy as np

from .base import ObjectInfo, ProceduralObject, capsule, geom, quat_axis, site
from .dims import COFFEE, NEEDLE, POD, TRIPOD

_STEEL = (0.75, 0.75, 0.8, 1)
_WOOD = (0.55, 0.35, 0.2, 1)
_DARK = (0.15, 0.15, 0.17, 1)
_FRICTION = 'friction="1.0 0.005 0.0001"'


def needle(name: str = "needle") -> ProceduralObject:
    """Box handle at the body origin, thin rod along +x; sites ``tip`` and ``rod_base``."""
    d = NEEDLE
    xml = "".join(
        [
            geom("box", "handle", size=d.handle_half, rgba=_WOOD, density="400", friction="1.2 0.005 0.0001"),
            capsule("rod", (d.rod_start, 0, 0), (d.rod_end - d.rod_radius, 0, 0), d.rod_radius, rgba=_STEEL, density="1000"),
            site("tip", (d.rod_end, 0, 0)),
            site("rod_base", (d.rod_start, 0, 0)),
        ]
    )
    return ProceduralObject(name, xml, ObjectInfo(rest_z=d.handle_half[2]), free=True, top=d.handle_half[2], radius=d.rod_end)


def _ring_segments(prefix: str, centre, r_in: float, tube: float, half_w: float, n: int, rgba) -> list[str]:
    """A ring in the body's y-z plane (axis x) from ``n`` boxes: collision fit for insertion."""
    rc = r_in + tube / 2
    half_t = rc * np.tan(np.pi / n) * 1.08
    out = []
    for k in range(n):
        phi = 2 * np.pi * k / n
        pos = np.asarray(centre) + [0.0, rc * np.cos(phi), rc * np.sin(phi)]
        out.append(geom("box", f"{prefix}{k}", pos=pos, size=(half_w, half_t, tube / 2), quat=quat_axis((1, 0, 0), phi - np.pi / 2), rgba=rgba))
    return out


def tripod(name: str = "tripod") -> ProceduralObject:
    """Vertical ring (axis = body x) on three legs; site ``ring`` at its centre."""
    d = TRIPOD
    h = d.ring_height
    ring = _ring_segments("ring", (0, 0, h), d.ring_inner, d.ring_tube, d.ring_half_width, d.segments, (0.2, 0.4, 0.8, 1))
    top = (0.0, 0.0, h - d.ring_inner - d.ring_tube)
    legs = []
    for k, ang in enumerate((0.0, 2 * np.pi / 3, 4 * np.pi / 3)):
        foot = (d.foot_radius * np.cos(ang), d.foot_radius * np.sin(ang), d.leg_radius)
        legs.append(capsule(f"leg{k}", top, foot, d.leg_radius, rgba=_DARK))
    xml = "".join(ring + legs + [site("ring", (0, 0, h))])
    return ProceduralObject(name, xml, ObjectInfo(rest_z=0.0), free=False, top=h + d.ring_inner + d.ring_tube, radius=d.foot_radius)


def coffee_machine(name: str = "coffee_machine", mug_area: bool = False) -> ProceduralObject:
    """Pedestal, cup-shaped pod holder (16 wall boxes) and a lid on a hinge (``lid_hinge``).

    The hinge has friction so the lid stays where it is pushed, as a real stiff lid does.
    ``mug_area`` adds a drip plate in front (+y) with site ``mug_area`` and a visual spout.
    """
    d = COFFEE
    ph, y0 = d.pedestal_half, d.holder_y
    parts = [
        geom("box", "pedestal", pos=(0, y0, ph[2]), size=ph, rgba=_DARK),
        geom("cylinder", "floor", pos=(0, y0, 2 * ph[2] + d.floor_thick / 2), size=(d.holder_inner + d.holder_wall, d.floor_thick / 2), rgba=_STEEL),
    ]
    n = 16
    rc = d.holder_inner + d.holder_wall / 2
    half_t = rc * np.tan(np.pi / n) * 1.08
    zc = d.floor_z + d.holder_depth / 2
    for k in range(n):
        phi = 2 * np.pi * k / n
        parts.append(
            geom("box", f"wall{k}", pos=(rc * np.cos(phi), y0 + rc * np.sin(phi), zc), size=(d.holder_wall / 2, half_t, d.holder_depth / 2),
                 quat=quat_axis((0, 0, 1), phi), rgba=_STEEL)
        )
    hs = d.housing_half
    hinge = d.hinge
    parts.append(geom("box", "housing", pos=(0, hinge[1] - d.housing_gap - hs[1], hs[2]), size=hs, rgba=(0.5, 0.1, 0.1, 1)))
    parts.append(site("holder", (0, y0, d.floor_z)))
    if mug_area:
        parts += _mug_area()
    lh = d.lid_half
    lid = (
        f'<body name="lid" pos="{hinge[0]} {hinge[1]} {hinge[2]}">'
        f'<joint name="lid_hinge" type="hinge" axis="1 0 0" range="-0.05 {d.lid_limit}" limited="true" damping="0.02" frictionloss="0.03" armature="0.001"/>'
        + geom("box", "lid_plate", pos=(0, lh[1] + 0.001, lh[2]), size=lh, rgba=(0.6, 0.15, 0.15, 1), density="400")
        + site("lid_edge", (0, 2 * lh[1], 2 * lh[2]))
        + "</body>"
    )
    xml = "".join(parts) + lid
    info = ObjectInfo(rest_z=0.0, init_qpos={"lid_hinge": d.lid_open})
    return ProceduralObject(name, xml, info, free=False, top=2 * hs[2], radius=0.08)


def _mug_area() -> list[str]:
    """Drip plate on the table in front of the pedestal, and a spout above it (visual only)."""
    d = COFFEE
    mp = d.mug_plate_half
    spout = (0, d.holder_y + d.pedestal_half[1] + 0.008, 2 * d.pedestal_half[2] - 0.008)
    return [
        geom("box", "mug_plate", pos=(0, d.holder_y + d.mug_area_y, mp[2]), size=mp, rgba=_STEEL),
        geom("box", "spout", pos=spout, size=(0.008, 0.008, 0.008), rgba=_DARK, contype="0", conaffinity="0"),
        site("mug_area", (0, d.holder_y + d.mug_area_y, d.mug_area_z)),
    ]


def coffee_machine_mug_area(name: str = "coffee_machine") -> ProceduralObject:
    """The coffee machine with a mug area in front (CoffeePreparation)."""
    return coffee_machine(name, mug_area=True)


def coffee_pod(name: str = "coffee_pod") -> ProceduralObject:
    d = POD
    xml = geom("cylinder", "pod", size=(d.radius, d.half_height), rgba=(0.85, 0.6, 0.1, 1), density="300", friction="1.2 0.005 0.0001")
    return ProceduralObject(name, xml, ObjectInfo(rest_z=d.half_height), free=True, top=d.half_height, radius=d.radius)
