"""The planner's view of a scene: which geoms move with the end-effector, which are obstacles.

Built from a raw ``mujoco.MjModel`` / ``MjData`` at the current state, so it works the same
for robosuite environments, ``hybridgen.sim`` environments and small test XML scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import mujoco
import numpy as np

from .. import geometry as G
from ..errors import PlanningError
from .collision import geom_pose, surface_points_local


def _collision_geoms(model: mujoco.MjModel) -> np.ndarray:
    return np.flatnonzero((model.geom_contype != 0) | (model.geom_conaffinity != 0))


def _name_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise PlanningError(f"{kind.name[6:].lower()} {name!r} is not in the MuJoCo model")
    return i


def _geom_ids(model: mujoco.MjModel, geoms: Iterable[int | str]) -> set[int]:
    return {g if isinstance(g, (int, np.integer)) else _name_id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms}


@dataclass
class PlanningScene:
    """A snapshot: model, a private copy of the data, moving geoms (rigid with the EE) and obstacles.

    ``q`` are the arm joints at the snapshot when a robot is present (seed for IK tracking).
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    ee_pose: np.ndarray
    moving_geoms: np.ndarray
    obstacle_geoms: np.ndarray
    base_pose: np.ndarray | None = None
    q: np.ndarray | None = None
    site_offset: np.ndarray | None = None  # frankik flange -> grip site, measured when a Panda is present
    _proxy_cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_mujoco(
        cls,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        ee_site: str = "gripper0_right_grip_site",
        robot_base: str | None = "robot0_base",
        gripper_prefix: str = "gripper0_",
        held_bodies: Iterable[str] = (),
        exclude_geoms: Iterable[int | str] = (),
        joint_prefix: str = "robot0_joint",
        base_pose: np.ndarray | None = None,
    ) -> "PlanningScene":
        """Moving = collision geoms of bodies named ``gripper_prefix*`` and of ``held_bodies`` (with children);
        obstacles = every other collision geom except the robot's (same root body as ``robot_base``)
        and ``exclude_geoms``."""
        data_copy = mujoco.MjData(model)
        data_copy.qpos[:] = data.qpos
        data_copy.qvel[:] = data.qvel
        if model.nmocap:
            data_copy.mocap_pos[:] = data.mocap_pos
            data_copy.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(model, data_copy)
        sid = _name_id(model, mujoco.mjtObj.mjOBJ_SITE, ee_site)
        ee = G.make_pose(data_copy.site_xpos[sid], data_copy.site_xmat[sid].reshape(3, 3))
        held_ids = {_name_id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in held_bodies}
        robot_root = -1
        q = offset = None
        if robot_base is not None:
            bid = _name_id(model, mujoco.mjtObj.mjOBJ_BODY, robot_base)
            robot_root = int(model.body_rootid[bid])
            base_pose = G.make_pose(data_copy.xpos[bid], data_copy.xmat[bid].reshape(3, 3))
            from .kinematics import PandaIK, joint_positions

            q = joint_positions(model, data_copy, joint_prefix)
            offset = PandaIK.from_mujoco(model, data_copy, robot_base, ee_site, joint_prefix).site
        excluded = _geom_ids(model, exclude_geoms)
        moving, obstacles = [], []
        for g in _collision_geoms(model):
            b = int(model.geom_bodyid[g])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
            if name.startswith(gripper_prefix) or _has_ancestor(model, b, held_ids):
                moving.append(int(g))
            elif int(model.body_rootid[b]) != robot_root and int(g) not in excluded:
                obstacles.append(int(g))
        if not moving:
            raise PlanningError(f"no collision geoms found for gripper prefix {gripper_prefix!r} or held bodies")
        return cls(model, data_copy, ee, np.array(moving), np.array(obstacles), base_pose, q, offset)

    def proxy_points(self, spacing: float) -> np.ndarray:
        """Surface points of the moving geoms in the EE frame (P, 3), cached per spacing."""
        if spacing not in self._proxy_cache:
            inv = G.pose_inv(self.ee_pose)
            pts = []
            for g in self.moving_geoms:
                local = surface_points_local(self.model, int(g), spacing)
                rel = inv @ geom_pose(self.data, int(g))
                pts.append(local @ rel[:3, :3].T + rel[:3, 3])
            self._proxy_cache[spacing] = np.concatenate(pts)
        return self._proxy_cache[spacing]


def _has_ancestor(model: mujoco.MjModel, body: int, ancestors: set[int]) -> bool:
    while body > 0:
        if body in ancestors:
            return True
        body = int(model.body_parentid[body])
    return False
