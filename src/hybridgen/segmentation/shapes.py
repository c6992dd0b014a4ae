"""Object extents as body-frame boxes, and the distances the physics labeller needs.

The per-step record stores only object poses, so "in or near contact" is measured between
boxes that bound each object's collision geometry. Boxes come from a per-family table
(measured from robosuite's MJCF) or, when a simulator is at hand, from the model itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SegmentationError


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in an object's body frame: centre offset and half sizes (metres)."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]

    def surface_points(self, spacing: float = 0.01) -> np.ndarray:
        """Body-frame points covering the box surface at most ``spacing`` apart."""
        c, h = np.asarray(self.center), np.asarray(self.half)
        axes = [np.linspace(-hk, hk, max(2, int(np.ceil(2 * hk / spacing)) + 1)) for hk in h]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on_face = np.isclose(np.abs(grid), h, atol=1e-12).any(axis=1)
        return grid[on_face] + c


# Collision-geometry bounds: square / nut_assembly from robosuite 1.5's nut and peg MJCF, the
# others from hybridgen's procedural objects, all measured with ``extents_from_model`` at reset
# (articulated fixtures closed: the drawer in, the coffee machine's lid open).
_SQUARE_NUT = Box((0.01775, 0.0, 0.0), (0.0615, 0.04375, 0.01))  # ring x in [-0.04375, 0.07925] + handle
_SQUARE_PEG = Box((0.0, 0.0, 0.0), (0.016, 0.016, 0.1))
_CABINET = Box((0.0, -0.0345, 0.06), (0.12, 0.1345, 0.06))  # shell + closed drawer with its handle
_MUG = Box((0.01425, 0.0, 0.035), (0.04225, 0.028, 0.035))
_POD = Box((0.0, 0.0, 0.0), (0.017, 0.017, 0.02))
FAMILY_EXTENTS: dict[str, dict[str, Box]] = {
    "square": {"square_nut": _SQUARE_NUT, "square_peg": _SQUARE_PEG},
    "threading": {
        "needle": Box((0.05, 0.0, 0.0), (0.085, 0.011, 0.011)),
        "tripod": Box((0.01638, 0.0, 0.06541), (0.05565, 0.06365, 0.06859)),
    },
    "coffee": {"coffee_pod": _POD, "coffee_machine": Box((0.0, 0.0465, 0.105), (0.06, 0.1045, 0.105))},
    "nut_assembly": {
        "square_nut": _SQUARE_NUT,
        "round_nut": Box((0.01569, 0.0, 0.0), (0.06956, 0.05386, 0.01)),
        "square_peg": _SQUARE_PEG,
        "round_peg": Box((0.0, 0.0, 0.0), (0.02, 0.02, 0.1)),
    },
    "three_piece_assembly": {
        "base": Box((0.0, 0.0, 0.025), (0.06, 0.06, 0.025)),
        "piece_1": Box((0.0, 0.0, 0.012), (0.02, 0.02, 0.037)),
        "piece_2": Box((0.0, 0.0, 0.0), (0.025, 0.025, 0.01)),
    },
    "hammer_cleanup": {"hammer": Box((0.013, 0.0013, 0.0), (0.0455, 0.0403, 0.013)), "drawer": _CABINET},
    "mug_cleanup": {"mug": _MUG, "drawer": _CABINET},
    "coffee_preparation": {
        "mug": _MUG,
        "coffee_machine": Box((0.0, 0.109, 0.105), (0.06, 0.167, 0.105)),  # with the drip plate in front
        "drawer": _CABINET,
        "coffee_pod": _POD,
    },
}


def family_extents(family: str) -> dict[str, Box]:
    try:
        return dict(FAMILY_EXTENTS[family])
    except KeyError:
        raise SegmentationError(f"no object extents for task family {family!r}; pass a simulator env "
                                f"(extents are then read from the model) or add them to FAMILY_EXTENTS") from None


def _to_local(points_world: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T, P, 3) world points into each step's body frame given (T, 4, 4) poses."""
    rot, pos = poses[:, :3, :3], poses[:, :3, 3]
    return np.einsum("tji,tpj->tpi", rot, points_world - pos[:, None, :])


def point_box_distance(points_world: np.ndarray, poses: np.ndarray, box: Box) -> np.ndarray:
    """(T, P) distance from world points to the posed box (0 inside)."""
    local = _to_local(points_world, poses) - np.asarray(box.center)
    excess = np.maximum(np.abs(local) - np.asarray(box.half), 0.0)
    return np.linalg.norm(excess, axis=-1)


def _posed(points_local: np.ndarray, poses: np.ndarray) -> np.ndarray:
    return np.einsum("tij,pj->tpi", poses[:, :3, :3], points_local) + poses[:, None, :3, 3]


def box_box_distance(poses_a: np.ndarray, box_a: Box, poses_b: np.ndarray, box_b: Box,
                     spacing: float = 0.01) -> np.ndarray:
    """(T,) approximate gap between two posed boxes (0 when they overlap).

    Surface samples of each box are measured against the other box exactly, so the gap is
    exact for face-to-face approaches and overestimates by under ``spacing`` otherwise;
    overlap is caught because some surface point of one box then lies inside the other.
    """
    pa = _posed(box_a.surface_points(spacing), poses_a)
    pb = _posed(box_b.surface_points(spacing), poses_b)
    d_ab = point_box_distance(pa, poses_b, box_b).min(axis=1)
    d_ba = point_box_distance(pb, poses_a, box_a).min(axis=1)
    return np.minimum(d_ab, d_ba)


def extents_from_model(model, data, body_id: int) -> Box:  # noqa: ANN001 - mujoco MjModel / MjData
    """Body-frame bounding box of the collision geoms of a body and its descendants."""
    bodies = {body_id}
    for b in range(model.nbody):  # parents precede children in MuJoCo's body order
        if model.body_parentid[b] in bodies and b != 0:
            bodies.add(b)
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies
             and (model.geom_contype[g] or model.geom_conaffinity[g])]
    if not geoms:
        raise SegmentationError(f"body {body_id} has no collision geoms to bound")
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    rb, xb = np.asarray(data.xmat[body_id]).reshape(3, 3), np.asarray(data.xpos[body_id])
    pts = []
    for g in geoms:
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        rg, xg = np.asarray(data.geom_xmat[g]).reshape(3, 3), np.asarray(data.geom_xpos[g])
        world = (rg @ (c + signs * h).T).T + xg
        pts.append((rb.T @ (world - xb).T).T)
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return Box(tuple((lo + hi) / 2), tuple((hi - lo) / 2))
