"""Signed distances for J_c: gripper / held-object proxy points against the scene's geoms.

Three interchangeable backends, all from the MuJoCo model at the current state:
``AnalyticSDF`` (closed-form SDF of each primitive, convex hull for meshes), ``VoxelSDF``
(the analytic field sampled once per scene on a grid, read by trilinear interpolation) and
``MujocoDistance`` (``mj_geomDistance`` between the real gripper geoms and every obstacle).
Measured in MuJoCo 3.9.0: ``mj_geomDistance`` is unreliable for box and mesh pairs (0.0 for
separated boxes with native CCD; -0.19 m for a finger mesh 9 cm above the table with
libccd), so it is kept only as a measured alternative, never as the judge of clearance.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from .. import geometry as G

_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = (
    int(mujoco.mjtGeom.mjGEOM_PLANE), int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID), int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_MESH),
)
_FAR = 1.0  # m: distance reported when there is nothing nearby


def geom_pose(data: mujoco.MjData, g: int) -> np.ndarray:
    return G.make_pose(data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3))


def mesh_vertices(model: mujoco.MjModel, g: int) -> np.ndarray:
    """Vertices of a mesh geom in the geom frame (MuJoCo stores meshes re-centred on the geom)."""
    mid = model.geom_dataid[g]
    adr, num = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
    return np.asarray(model.mesh_vert[adr : adr + num], dtype=float)


def _box_surface(half: np.ndarray, spacing: float) -> np.ndarray:
    """Grid points on the six faces of a box with half-sizes ``half``."""
    axes = [np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing)) + 1)) for h in half]
    pts = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        u, v = np.meshgrid(axes[i], axes[j], indexing="ij")
        for s in (-half[k], half[k]):
            p = np.zeros((u.size, 3))
            p[:, i], p[:, j], p[:, k] = u.ravel(), v.ravel(), s
            pts.append(p)
    return np.concatenate(pts)


def _voxel_downsample(points: np.ndarray, spacing: float) -> np.ndarray:
    """One point (the first) per ``spacing`` cell: even coverage with few points."""
    keys = np.floor(points / spacing).astype(np.int64)
    _, idx = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(idx)]


def surface_points_local(model: mujoco.MjModel, g: int, spacing: float) -> np.ndarray:
    """Points on a geom's surface in its own frame (mesh: its vertices), about ``spacing`` apart."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == _BOX:
        pts = _box_surface(size[:3], spacing)
    elif t == _MESH:
        pts = mesh_vertices(model, g)
    elif t in (_SPHERE, _ELLIPSOID, _CAPSULE, _CYLINDER):
        r = size[0]
        half_len = 0.0 if t in (_SPHERE, _ELLIPSOID) else size[1]
        n = max(8, int(np.ceil(2 * np.pi * r / spacing)))
        phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
        zs = np.linspace(-half_len, half_len, max(1, int(np.ceil(2 * half_len / spacing)) + 1))
        ring = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        pts = np.concatenate([np.column_stack([ring, np.full(n, z)]) for z in zs])
        caps = np.array([[0, 0, half_len + (r if t != _CYLINDER else 0)], [0, 0, -half_len - (r if t != _CYLINDER else 0)]])
        pts = np.concatenate([pts, caps])
        if t == _ELLIPSOID:
            pts = pts * (size[:3] / r)
    else:  # planes, hfields: not meaningful as moving proxies
        pts = np.zeros((1, 3))
    return _voxel_downsample(pts, spacing)


@dataclass(frozen=True)
class _Obstacle:
    gtype: int
    size: np.ndarray
    pose_inv: np.ndarray  # world -> geom
    hull: np.ndarray | None  # (F, 4) plane equations (n, d) for meshes: n·x + d <= 0 inside
    center: np.ndarray
    rbound: float


class AnalyticSDF:
    """Closed-form signed distance to a set of MuJoCo geoms (negative inside), vectorised over points.

    Meshes use the max of their convex hull's face planes: exact inside, a lower bound
    outside (conservative). Planes are MuJoCo's infinite half-spaces.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray):
        self.geoms = np.asarray(geoms, dtype=int)
        self.obstacles = [self._make(model, data, int(g)) for g in self.geoms]

    @staticmethod
    def _make(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> _Obstacle:
        hull = None
        if int(model.geom_type[g]) == _MESH:
            hull = ConvexHull(mesh_vertices(model, g)).equations
        return _Obstacle(
            int(model.geom_type[g]), model.geom_size[g].copy(), G.pose_inv(geom_pose(data, g)), hull,
            data.geom_xpos[g].copy(), float(model.geom_rbound[g]),
        )

    def __call__(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=float)
        out = np.full(points.shape[:-1], _FAR)
        for ob in self.obstacles:
            out = np.minimum(out, self._one(ob, points))
        return out

    @staticmethod
    def _one(ob: _Obstacle, points: np.ndarray) -> np.ndarray:
        p = points @ ob.pose_inv[:3, :3].T + ob.pose_inv[:3, 3]
        s = ob.size
        if ob.gtype == _PLANE:
            return p[..., 2]
        if ob.gtype == _SPHERE:
            return np.linalg.norm(p, axis=-1) - s[0]
        if ob.gtype == _CAPSULE:
            z = np.clip(p[..., 2], -s[1], s[1])
            return np.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2 + (p[..., 2] - z) ** 2) - s[0]
        if ob.gtype == _ELLIPSOID:
            k = np.linalg.norm(p / s[:3], axis=-1)
            return (k - 1.0) * s[:3].min()
        if ob.gtype == _CYLINDER:
            q = np.stack([np.hypot(p[..., 0], p[..., 1]) - s[0], np.abs(p[..., 2]) - s[1]], axis=-1)
            return _box_like(q)
        if ob.gtype == _BOX:
            return _box_like(np.abs(p) - s[:3])
        if ob.gtype == _MESH:
            return (p @ ob.hull[:, :3].T + ob.hull[:, 3]).max(axis=-1)
        return np.linalg.norm(points - ob.center, axis=-1) - ob.rbound  # hfield etc.: bounding sphere


def _box_like(q: np.ndarray) -> np.ndarray:
    """Exact SDF of an axis-aligned box given q = |p| - half (works for the cylinder's 2-D case too)."""
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return outside + inside


class VoxelSDF:
    """The analytic field sampled once on a regular grid, read by trilinear interpolation.

    Points outside the grid fall back to the analytic field, so the grid only has to
    cover where the path is likely to go.
    """

    def __init__(self, analytic: AnalyticSDF, lo: np.ndarray, hi: np.ndarray, voxel: float):
        self.analytic = analytic
        self.lo = np.asarray(lo, dtype=float)
        self.voxel = float(voxel)
        self.shape = np.maximum(np.ceil((np.asarray(hi) - self.lo) / voxel).astype(int) + 1, 2)
        self.hi = self.lo + (self.shape - 1) * voxel
        axes = [self.lo[i] + voxel * np.arange(self.shape[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        self.values = analytic(grid.reshape(-1, 3)).reshape(tuple(self.shape))
        self._flat = self.values.ravel()
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.intp)
        self._corners = np.array(
            [dx * self._strides[0] + dy * self._strides[1] + dz for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)],
            dtype=np.intp,
        )

    def __call__(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        f = (pts - self.lo) * (1.0 / self.voxel)
        i0 = np.floor(f).astype(np.intp)
        inside = np.all((i0 >= 0) & (i0 <= self.shape - 2), axis=1)
        if not inside.all():
            out = np.empty(len(pts))
            out[~inside] = self.analytic(pts[~inside])
            out[inside] = self._interp(f[inside], i0[inside])
        else:
            out = self._interp(f, i0)
        return out.reshape(np.shape(points)[:-1])

    def _interp(self, f: np.ndarray, i0: np.ndarray) -> np.ndarray:
        """Trilinear interpolation on the flattened grid: 8 gathers with precomputed corner offsets."""
        w = f - i0
        base = i0 @ self._strides
        c = self._flat[base[:, None] + self._corners]  # (M, 8), corners ordered (dx, dy, dz) in binary
        wx, wy, wz = w[:, 0:1], w[:, 1:2], w[:, 2:3]
        c = c[:, :4] * (1 - wx) + c[:, 4:] * wx  # -> (dy, dz)
        c = c[:, :2] * (1 - wy) + c[:, 2:] * wy  # -> (dz)
        return c[:, 0] * (1 - wz[:, 0]) + c[:, 1] * wz[:, 0]


class MujocoDistance:
    """Exact clearance with ``mj_geomDistance``: the moving geoms are placed at each pose in a scratch MjData."""

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, moving: np.ndarray, obstacles: np.ndarray,
        ee_pose: np.ndarray,
    ):
        self.model = model
        self.data = mujoco.MjData(model)
        self.data.qpos[:] = data.qpos
        mujoco.mj_kinematics(model, self.data)
        self.moving = np.asarray(moving, dtype=int)
        self.obstacles = np.asarray(obstacles, dtype=int)
        inv = G.pose_inv(ee_pose)
        self.rel = np.stack([inv @ geom_pose(data, g) for g in self.moving]) if len(self.moving) else np.zeros((0, 4, 4))
        self.rbound = model.geom_rbound
        self.planes = model.geom_type[self.obstacles] == _PLANE

    def clearance(self, poses: np.ndarray, distmax: float = 0.2) -> np.ndarray:
        """Minimum signed distance (m, capped at distmax) of the moving geoms per pose, (N,).

        MuJoCo 3.9's native CCD returns 0.0 for some separated box pairs in distance mode
        (measured: 0.0 where libccd and the analytic SDF give 0.11 m), so it is switched off
        for these queries and the model's flag restored afterwards.
        """
        m = self.model
        old = m.opt.disableflags
        m.opt.disableflags = old | int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)
        try:
            return self._clearance(poses, distmax)
        finally:
            m.opt.disableflags = old

    def _clearance(self, poses: np.ndarray, distmax: float) -> np.ndarray:
        out = np.full(len(poses), distmax)
        m, d = self.model, self.data
        for k, pose in enumerate(poses):
            world = pose @ self.rel
            for j, g in enumerate(self.moving):
                d.geom_xpos[g] = world[j, :3, 3]
                d.geom_xmat[g] = world[j, :3, :3].ravel()
            for j, g in enumerate(self.moving):
                gap = np.linalg.norm(d.geom_xpos[self.obstacles] - d.geom_xpos[g], axis=1)
                near = self.planes | (gap - self.rbound[self.obstacles] - self.rbound[g] < distmax)
                for o in self.obstacles[near]:
                    out[k] = min(out[k], mujoco.mj_geomDistance(m, d, int(g), int(o), distmax, None))
        return out
