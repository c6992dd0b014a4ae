"""One robosuite environment for every procedural task: a table, a Panda and the task's objects.

``HybridTable(task_name=...)`` reads the variant's TaskSpec and builds each object by its
logical name (``hybridgen.sim.objects``): movable objects get a free joint and are
placed at reset; fixtures are welded bodies whose pose lives in the model (SimEnv moves
them before reset). robosuite's metaclass registers the class on import, so
``robosuite.make("HybridTable", task_name=...)`` and robomimic replays work once
``hybridgen.sim`` is imported.
"""

from __future__ import annotations

import mujoco
import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.transform_utils import convert_quat

from ..errors import TaskError
from ..tasks import get_task
from .checks import get_check
from .objects import build_object

ENV_NAME = "HybridTable"


def _quat_z(theta: float) -> np.ndarray:
    return np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])


def _rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class HybridTable(ManipulationEnv):
    """Generic single-arm table task; the scene and success test come from ``task_name``."""

    def __init__(
        self,
        robots,
        task_name: str = "threading_d0",
        table_full_size=(0.8, 0.8, 0.05),
        table_friction=(1.0, 5e-3, 1e-4),
        use_object_obs: bool = True,
        reward_scale: float = 1.0,
        reward_shaping: bool = False,
        **kwargs,
    ):
        self.task = get_task(task_name)
        if self.task.env_name != ENV_NAME:
            raise TaskError(f"task {task_name!r} runs in {self.task.env_name}, not {ENV_NAME}")
        self.task_name = task_name
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array((0.0, 0.0, 0.8))
        self.use_object_obs = use_object_obs
        self.reward_scale = reward_scale
        self.reward_shaping = reward_shaping
        self._success_fn = get_check(self.task.success)
        kwargs.setdefault("base_types", "default")
        super().__init__(robots=robots, **kwargs)

    # ----------------------------------------------------------------- model
    def _load_model(self):
        super()._load_model()
        robot = self.robots[0]
        robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(table_full_size=self.table_full_size, table_friction=self.table_friction, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.objects = {}
        for name in self.task.objects:
            obj = build_object(self.task.models.get(name, name), name)
            if name in self.task.fixtures:
                x, y, rot = _start_pose(self.task.fixtures[name])
                obj.get_obj().set("pos", f"{x + self.table_offset[0]:.4f} {y + self.table_offset[1]:.4f} {self.table_offset[2] + obj.info.rest_z:.6g}")
                q = _quat_z(rot)
                obj.get_obj().set("quat", " ".join(f"{v:.8g}" for v in q))
            self.objects[name] = obj
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[r.robot_model for r in self.robots],
            mujoco_objects=list(self.objects.values()),
        )

    def _setup_references(self):
        super()._setup_references()
        self.obj_body_id = {n: self.sim.model.body_name2id(b) for n, b in self.task.objects.items()}

    def _reset_internal(self):
        """Joints at start, movable objects at a draw from their ranges (SimEnv re-places them)."""
        super()._reset_internal()
        for obj in self.objects.values():
            for joint, value in obj.info.init_qpos.items():
                self.sim.data.set_joint_qpos(obj.joint_name(joint), value)
                self.sim.data.set_joint_qvel(obj.joint_name(joint), 0.0)
        self.sim.forward()  # sites of relative placements (a drawer's floor) at their start pose
        for name, place in self.task.movable.items():
            self.sim.data.set_joint_qpos(self.objects[name].joints[0], self.placed_qpos(name, *place.sample(self.rng)))

    def placed_qpos(self, name: str, x: float, y: float, rot: float) -> np.ndarray:
        """Free-joint qpos of movable ``name`` resting at (x, y, yaw) of its placement's frame."""
        place, rest = self.task.movable[name], self.objects[name].info.rest_z
        if place.relative_to is None:
            return np.concatenate([self.table_offset + [x, y, rest], _quat_z(rot)])
        ref, site = place.relative_to.split(":")
        sid = self.sim.model.site_name2id(self.objects[ref].naming_prefix + site)
        frame = np.array(self.sim.data.site_xmat[sid]).reshape(3, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (frame @ _rot_z(rot)).flatten())
        return np.concatenate([self.sim.data.site_xpos[sid] + frame @ [x, y, rest], quat])

    # ----------------------------------------------------------------- observations
    def _setup_observables(self):
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables
        for name in self.task.objects:
            for s in self._object_sensors(name):
                observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    def _object_sensors(self, name: str) -> list:
        bid = self.obj_body_id[name]

        @sensor(modality="object")
        def pos(obs_cache):
            return np.array(self.sim.data.body_xpos[bid])

        @sensor(modality="object")
        def quat(obs_cache):
            return convert_quat(np.array(self.sim.data.body_xquat[bid]), to="xyzw")

        pos.__name__, quat.__name__ = f"{name}_pos", f"{name}_quat"
        out = [pos, quat]
        obj = self.objects[name]
        for joint in obj.info.init_qpos:
            full = obj.joint_name(joint)

            @sensor(modality="object")
            def jq(obs_cache, full=full):
                return np.array([self.sim.data.get_joint_qpos(full)])

            jq.__name__ = f"{name}_{joint}"
            out.append(jq)
        return out

    # ----------------------------------------------------------------- task
    def reward(self, action=None) -> float:
        return float(self._check_success()) * self.reward_scale

    def _check_success(self) -> bool:
        return bool(self._success_fn(self))

    def grasping(self, name: str) -> bool:
        """Both finger pads touch object ``name`` (robosuite's grasp test)."""
        return bool(self._check_grasp(gripper=self.robots[0].gripper["right"], object_geoms=self.objects[name]))

    def touching(self, name: str) -> bool:
        """Any gripper geom touches object ``name``."""
        return bool(self.check_contact(self.robots[0].gripper["right"], self.objects[name]))

    def geom_touches(self, name: str, geom: str, other: str) -> bool:
        """Geom ``geom`` of object ``name`` is in contact with object ``other``."""
        return bool(self.check_contact(self.objects[name].naming_prefix + geom, self.objects[other]))

    def site_pos(self, name: str, site: str) -> np.ndarray:
        sid = self.sim.model.site_name2id(self.objects[name].naming_prefix + site)
        return np.array(self.sim.data.site_xpos[sid])

    def joint_qpos(self, name: str, joint: str) -> float:
        return float(self.sim.data.get_joint_qpos(self.objects[name].joint_name(joint)))


def _start_pose(place) -> tuple[float, float, float]:
    """A fixture's model-default pose: the centre of its range (SimEnv moves it at reset)."""
    return tuple(float(np.mean(r)) for r in (place.x, place.y, place.rot))
