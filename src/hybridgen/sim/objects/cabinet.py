"""A cabinet with one sliding drawer: an articulated fixture (Hammer/Mug Cleanup, Coffee Prep).

The cabinet body is welded where the task puts it; the drawer (body ``tray``) rides a
damped slide joint ``slide`` along the cabinet's -y (value = metres open, 0 = closed).
Geometry lives in ``dims.CABINET`` so the success checks test the same box the walls bound.
"""

from __future__ import annotations

import numpy as np

from .base import ObjectInfo, ProceduralObject, capsule, geom, site
from .dims import CABINET

_BODY = (0.45, 0.3, 0.18, 1)
_TRAY = (0.62, 0.45, 0.28, 1)
_METAL = (0.7, 0.7, 0.75, 1)
SLIDE = "slide"


def _shell() -> list[str]:
    """Bottom, two sides, back and top of the cabinet; the front is open for the drawer."""
    hx, hy, hz = CABINET.half
    w = CABINET.wall / 2
    return [
        geom("box", "bottom", pos=(0, 0, w), size=(hx, hy, w), rgba=_BODY),
        geom("box", "top", pos=(0, 0, 2 * hz - w), size=(hx, hy, w), rgba=_BODY),
        geom("box", "side_l", pos=(-hx + w, 0, hz), size=(w, hy, hz), rgba=_BODY),
        geom("box", "side_r", pos=(hx - w, 0, hz), size=(w, hy, hz), rgba=_BODY),
        geom("box", "back", pos=(0, hy - w, hz), size=(hx - 2 * w, w, hz - 2 * w), rgba=_BODY),
    ]


def _tray() -> str:
    """The drawer: floor, four walls, a front panel covering the opening and a bar handle.

    Positions are in the tray body frame, whose origin is the tray centre on the table plane.
    """
    d = CABINET
    tx, ty = d.tray_half
    t = d.tray_wall / 2
    wz = d.floor_top + d.tray_wall_h / 2
    wh = d.tray_wall_h / 2
    hx, hy, hz = d.half
    panel_y = -ty - d.panel / 2
    panel_lo, panel_hi = d.tray_floor_z - 0.002, 2 * hz - 0.004
    bar_y = -ty - d.panel - d.handle_standoff
    a, b = d.handle_half_len, d.handle_radius
    parts = [
        geom("box", "floor", pos=(0, 0, d.tray_floor_z + d.tray_floor / 2), size=(tx, ty, d.tray_floor / 2), rgba=_TRAY, density="500"),
        geom("box", "wall_l", pos=(-tx + t, 0, wz), size=(t, ty, wh), rgba=_TRAY, density="500"),
        geom("box", "wall_r", pos=(tx - t, 0, wz), size=(t, ty, wh), rgba=_TRAY, density="500"),
        geom("box", "wall_b", pos=(0, ty - t, wz), size=(tx - 2 * t, t, wh), rgba=_TRAY, density="500"),
        geom("box", "wall_f", pos=(0, -ty + t, wz), size=(tx - 2 * t, t, wh), rgba=_TRAY, density="500"),
        geom("box", "panel", pos=(0, panel_y, (panel_lo + panel_hi) / 2), size=(hx - 0.002, d.panel / 2, (panel_hi - panel_lo) / 2),
             rgba=_TRAY, density="500"),
        capsule("handle_bar", (-a, bar_y, d.handle_z), (a, bar_y, d.handle_z), b, rgba=_METAL, density="500"),
        capsule("handle_post_l", (-a, bar_y, d.handle_z), (-a, -ty - d.panel, d.handle_z), b * 0.85, rgba=_METAL, density="500"),
        capsule("handle_post_r", (a, bar_y, d.handle_z), (a, -ty - d.panel, d.handle_z), b * 0.85, rgba=_METAL, density="500"),
        site("interior", (0, 0, d.floor_top)),
        site("handle", (0, bar_y, d.handle_z)),
    ]
    joint = (
        f'<joint name="{SLIDE}" type="slide" axis="0 -1 0" range="0 {d.slide_range:.6g}" limited="true" '
        f'damping="{d.slide_damping:.6g}" frictionloss="{d.slide_friction:.6g}" armature="0.01"/>'
    )
    return f'<body name="tray" pos="0 {d.tray_centre_y:.6g} 0">{joint}{"".join(parts)}</body>'


def cabinet(name: str = "cabinet") -> ProceduralObject:
    """Welded cabinet fixture with its drawer closed at reset."""
    d = CABINET
    xml = "".join(_shell()) + _tray()
    info = ObjectInfo(rest_z=0.0, init_qpos={SLIDE: 0.0})
    return ProceduralObject(name, xml, info, free=False, top=2 * d.half[2], radius=float(np.hypot(d.half[0], d.half[1])))


# ----------------------------------------------------------------------------- accessors
def drawer_opening(env, name: str = "drawer") -> float:
    """How far the drawer of cabinet object ``name`` is pulled out (m); ``env`` is a HybridTable."""
    return env.joint_qpos(name, SLIDE)


def interior_frame(env, name: str = "drawer") -> tuple[np.ndarray, np.ndarray]:
    """World pose (centre of the interior floor, 3x3 rotation) of the drawer's open box; moves with it."""
    sid = env.sim.model.site_name2id(env.objects[name].naming_prefix + "interior")
    return np.array(env.sim.data.site_xpos[sid]), np.array(env.sim.data.site_xmat[sid]).reshape(3, 3)


def in_interior(env, point: np.ndarray, name: str = "drawer", margin: float = 0.0) -> bool:
    """Whether a world point lies inside the drawer's open box (shrunk by ``margin``)."""
    centre, rot = interior_frame(env, name)
    rel = rot.T @ (np.asarray(point) - centre)
    hx, hy, hz = CABINET.interior_half
    return bool(abs(rel[0]) <= hx - margin and abs(rel[1]) <= hy - margin and -0.002 <= rel[2] <= 2 * hz - margin)
