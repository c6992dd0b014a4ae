"""The env interface between generator and simulator (robosuite 1.5.2, Panda, OSC_POSE delta).

Everything above this layer speaks poses (4x4), object names from the task spec, and
7-D actions; nothing above it imports robosuite.
"""

from __future__ import annotations

import json
import logging
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .. import geometry as G  # noqa: E402
from ..errors import SimError  # noqa: E402
from ..tasks import TaskSpec, get_task  # noqa: E402
from . import legacy  # noqa: E402
from .checks import get_check  # noqa: E402
from .renderers import close_renderer, open_renderer  # noqa: E402
from .state import SimState  # noqa: E402

CONTROL_FREQ = 20
ROBOMIMIC_ROBOSUITE_TYPE = 1  # robomimic EnvType.ROBOSUITE_TYPE
LOW_DIM_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object")
_log = logging.getLogger("hybridgen.sim")


class _ImportNotices(logging.Filter):
    """Drops what robosuite logs while it is imported (no private macro file, no robosuite_models,
    no mink IK): advice about setups hybridgen never uses, printed over our progress bars."""

    FILES = (os.path.join("robosuite", "macros.py"), os.path.join("robosuite", "__init__.py"))

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.levelno <= logging.WARNING and record.pathname.endswith(self.FILES))


def _quiet_robosuite_import() -> None:
    """Filter robosuite's import-time notices; its logger keeps the filter when robosuite configures it."""
    logger = logging.getLogger("robosuite_logs")
    if not any(isinstance(f, _ImportNotices) for f in logger.filters):
        logger.addFilter(_ImportNotices())


# sim/__init__ imports this module first, so this runs before any module of sim/ imports robosuite
_quiet_robosuite_import()


def _import_robosuite():
    """Import robosuite quietly (its macro/robot-model warnings are noise for users)."""
    _quiet_robosuite_import()
    import robosuite

    for name in ("robosuite_logs", "robosuite"):
        logging.getLogger(name).setLevel(logging.ERROR)
    from . import table_env  # noqa: F401  registers HybridTable with robosuite

    return robosuite


def controller_config() -> dict:
    """BASIC composite controller with OSC_POSE delta input for the Panda."""
    robosuite = _import_robosuite()
    return robosuite.load_composite_controller_config(controller="BASIC", robot="Panda")


_LEGACY_CONTROLLERS = ("OSC_POSE", "OSC_POSITION", "IK_POSE")


def upgrade_controller_config(cfg):  # noqa: ANN001, ANN201 - any stored controller_configs value
    """A robosuite-1.4 controller config (a bare ``OSC_POSE`` dict) as a 1.5 composite one.

    Outside datasets (robomimic Square PH) were written by robosuite 1.4; anything else
    comes back unchanged.
    """
    if not (isinstance(cfg, dict) and "body_parts" not in cfg and cfg.get("type") in _LEGACY_CONTROLLERS):
        return cfg
    _import_robosuite()
    from robosuite.controllers.composite.composite_controller_factory import refactor_composite_controller_config

    return refactor_composite_controller_config(cfg, "Panda", ["right"])


@dataclass(frozen=True)
class Frame:
    """One rendered camera image, the right way up."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray | None = None  # (H, W) float32, metres along the optical axis
    seg: np.ndarray | None = None  # (H, W) int32 MuJoCo body id, -1 for background


@dataclass(frozen=True)
class CameraParams:
    """Pinhole intrinsics and camera-to-world pose (OpenCV axes: x right, y down, z forward).

    Pixel coordinates put integer values at pixel centres, so the principal point is
    ((W - 1) / 2, (H - 1) / 2).
    """

    K: np.ndarray
    cam_to_world: np.ndarray
    height: int
    width: int


class SimEnv:
    """One robosuite scene of a task variant, with the operations data generation needs.

    ``fast_osc`` (default on) steps with :class:`~hybridgen.sim.fast_osc.FastOSC`: robosuite's
    step and control law, bit for bit, at about twice the speed; off (or where it does not apply)
    each step is robosuite's own ``env.step``.
    """

    def __init__(self, task: TaskSpec, env_kwargs: dict | None = None, fast_osc: bool = True):
        robosuite = _import_robosuite()
        self.task = task
        kwargs = dict(
            robots="Panda",
            controller_configs=controller_config(),
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            use_object_obs=True,
            reward_shaping=False,
            control_freq=CONTROL_FREQ,
            hard_reset=False,
            ignore_done=True,
            horizon=task.horizon,
        )
        kwargs.update(task.env_kwargs)
        kwargs.update(env_kwargs or {})
        self._env_kwargs = kwargs
        self.env = robosuite.make(task.env_name, **kwargs)
        self._remove_bodies(task.removed)
        self._obs: dict = self.env.reset()
        from .fast_osc import FastOSC, unsupported  # imports robosuite: after _import_robosuite's quieting

        self._fast = FastOSC(self.env) if fast_osc and unsupported(self.env) is None else None
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._xml: str | None = None
        self._base_xml: str | None = None  # captured before the first stored model replaces ours
        self._resolved: dict[str, str] = {}  # stored XML that did not load -> what was loaded instead
        self._foreign_models: dict[str, bool] = {}  # stored XML -> its mapped 1.4 model was loaded
        self._foreign = False  # the live model is a mapped 1.4 one: reset() returns to ours
        self._fixture_defaults = {
            name: (self.env.sim.model.body_pos[self._body(name)].copy(), self.env.sim.model.body_quat[self._body(name)].copy())
            for name in task.fixtures
        }
        self._success_fn = get_check(task.success)
        self._signal_fns = {sig: get_check(fn) for sig, fn in task.signals.items()}
        arm = self.env.robots[0].part_controllers["right"]
        self.max_dpos = float(np.asarray(arm.output_max)[0])
        self.max_drot = float(np.asarray(arm.output_max)[3])

    REMOVED_XY = (-10.0, 0.0)  # where removed bodies go (MimicGen sends the round peg to x = -10)

    def _remove_bodies(self, bodies: tuple[str, ...]) -> None:
        """Move static bodies of the base env off the table; their new pose lives in the model XML."""
        for body in bodies:
            bid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, body)
            if bid < 0:
                raise SimError(f"task {self.task.name}: removed body {body!r} is not in {self.task.env_name}'s model")
            self.mj_model.body_pos[bid, :2] = self.REMOVED_XY

    # ----------------------------------------------------------------- raw access
    @property
    def sim(self):
        """robosuite's MjSim; re-read every time (resets from XML replace it)."""
        return self.env.sim

    @property
    def mj_model(self) -> mujoco.MjModel:
        return self.env.sim.model._model

    @property
    def mj_data(self) -> mujoco.MjData:
        return self.env.sim.data._data

    def _body(self, name: str) -> int:
        body = self.task.objects.get(name, name)
        bid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise SimError(f"task {self.task.name}: body {body!r} (object {name!r}) is not in the model")
        return bid

    def body_id(self, name: str) -> int:
        """MuJoCo body id of a task object (logical name) or of a raw body name."""
        return self._body(name)

    def env_args(self) -> dict:
        """robomimic ``env_args``: enough to rebuild this env in robomimic or here."""
        kwargs = {k: v for k, v in self._env_kwargs.items() if k != "robots"}
        kwargs["robots"] = ["Panda"]
        return {
            "env_name": self.task.env_name,
            "env_version": _robosuite_version(),
            "type": ROBOMIMIC_ROBOSUITE_TYPE,
            "env_kwargs": kwargs,
            "hybridgen_task": self.task.name,
        }

    # ----------------------------------------------------------------- reset / state
    def reset(self, seed: int) -> None:
        """New scene drawn from the task's placement ranges; same seed, same scene."""
        rng = np.random.default_rng(seed)
        np.random.seed(seed % (2**32))  # robosuite's robot init noise uses the global RNG
        self.env.rng = np.random.default_rng(seed)
        placements, fixtures = self._draw_scene(rng)
        if self._foreign:  # new scenes are this environment's, not a file's older robot model
            self.env.reset_from_xml_string(self._base_xml)
            self._foreign = False
            self._close_renderers()
        self._place_fixtures(fixtures)
        self._xml = None
        self._obs = self.env.reset()
        self._place_movable(placements)
        self.env.sim.forward()
        # start every episode exactly as a replay from its stored flat state will: fresh MuJoCo data
        # and controllers, so `states[0]` + `actions` reproduce the episode (robosuite's reset leaves
        # solver warm-starts and controller memory that a file cannot carry)
        self.set_state(SimState(flat=self.flat_state(), model_xml=None), xml=False)

    def _draw_scene(self, rng: np.random.Generator) -> tuple[dict, dict]:
        """Placements of the movable objects and fixtures, ``min_separation`` apart on the table.

        As in MimicGen's variants (e.g. its Square_D1 draws the peg once and re-draws only the nut),
        fixtures are drawn once and only the movable objects are re-drawn, so a fixture's position
        stays uniform over its range; re-drawing both skewed Square D1's peg away from the nut's range
        (a third of the pegs in x 0.2-0.3 m instead of a quarter). Fixtures are re-drawn only when they
        clash with each other. The first draw is the same as before, so scenes that needed no re-draw
        are unchanged.
        """
        placements = {n: p.sample(rng) for n, p in self.task.movable.items()}
        fixtures = {n: p.sample(rng) for n, p in self.task.fixtures.items()}
        for _ in range(100):
            if self._separated(placements, fixtures):
                return placements, fixtures
            if not self._separated({}, fixtures):
                fixtures = {n: p.sample(rng) for n, p in self.task.fixtures.items()}
            placements = {n: p.sample(rng) for n, p in self.task.movable.items()}
        raise SimError(f"task {self.task.name}: no valid placement after 100 draws (min_separation too large?)")

    def _separated(self, movable: dict, fixtures: dict) -> bool:
        on_table = [v for n, v in movable.items() if self.task.movable[n].relative_to is None]
        pts = [np.array(v[:2]) for v in on_table + list(fixtures.values())]
        for i in range(len(pts)):
            for j in range(i + 1, len(pts)):
                if np.linalg.norm(pts[i] - pts[j]) < self.task.min_separation:
                    return False
        return True

    def _table_offset(self) -> np.ndarray:
        return np.asarray(getattr(self.env, "table_offset", (0.0, 0.0, 0.0)), dtype=float)

    def _table_xy(self) -> np.ndarray:
        return self._table_offset()[:2]

    def _place_fixtures(self, fixtures: dict) -> None:
        model = self.env.sim.model
        for name, (x, y, rot) in fixtures.items():
            bid = self._body(name)
            pos, quat = self._fixture_defaults[name]
            # 0.1 mm grid: the pose then survives the model XML's 6-digit text exactly
            xy = np.round(self._table_xy() + [x, y], 4)
            model.body_pos[bid] = np.array([*xy, pos[2]])
            model.body_quat[bid] = _quat_z(rot)

    def _place_movable(self, placements: dict) -> None:
        data = self.env.sim.data
        placed_qpos = getattr(self.env, "placed_qpos", None)  # HybridTable: also relative placements
        for name, (x, y, rot) in placements.items():
            joint = self._free_joint(name)
            if placed_qpos is not None:
                data.set_joint_qpos(joint, placed_qpos(name, x, y, rot))
                data.set_joint_qvel(joint, np.zeros(6))
                continue
            qpos = data.get_joint_qpos(joint).copy()
            qpos[:2] = self._table_xy() + [x, y]
            qpos[3:7] = _quat_z(rot)
            data.set_joint_qpos(joint, qpos)
            data.set_joint_qvel(joint, np.zeros(6))

    def _free_joint(self, name: str) -> str:
        bid = self._body(name)
        model = self.mj_model
        # the free joint may sit on the object's root body, an ancestor of the logical body
        while bid > 0:
            adr = model.body_jntadr[bid]
            if adr >= 0 and model.jnt_type[adr] == mujoco.mjtJoint.mjJNT_FREE:
                return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, adr)
            bid = model.body_parentid[bid]
        raise SimError(f"task {self.task.name}: object {name!r} has no free joint to place it with")

    def set_object_pose(self, name: str, pose: np.ndarray) -> None:
        """Put object ``name`` at world ``pose``, at rest, through its free joint (kinematic setups).

        The joint may sit on an ancestor of the logical body: it gets the rigid motion that takes
        the body to ``pose``, read from the current kinematics. Run ``mj_kinematics`` after.
        """
        model, data = self.mj_model, self.mj_data
        bid = self._body(name)
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, self._free_joint(name))
        jb = model.jnt_bodyid[jid]
        body = G.make_pose(data.xpos[bid], data.xmat[bid].reshape(3, 3))
        joint_body = G.make_pose(data.xpos[jb], data.xmat[jb].reshape(3, 3))
        new = pose @ G.pose_inv(body) @ joint_body
        q, v = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
        data.qpos[q : q + 3] = new[:3, 3]
        data.qpos[q + 3 : q + 7] = G.mat_to_quat_wxyz(new[:3, :3])
        data.qvel[v : v + 6] = 0.0

    def flat_state(self) -> np.ndarray:
        """robosuite's flattened (time, qpos, qvel): the robomimic ``states`` row."""
        return np.array(self.env.sim.get_state().flatten())

    def get_state(self) -> SimState:
        model, data = self.mj_model, self.mj_data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, physics, spec)
        return SimState(
            flat=self.flat_state(),
            model_xml=self.model_xml(),
            physics=physics,
            controller=self._controller_memory(),
        )

    def _controller_memory(self) -> np.ndarray:
        robot = self.env.robots[0]
        arm = robot.part_controllers["right"]
        return np.concatenate([np.asarray(arm.initial_joint, dtype=float), np.asarray(robot.gripper["right"].current_action, dtype=float)])

    def model_xml(self) -> str:
        """Current model as MJCF (fixture poses included: saved from the live model).

        Cached until the next reset or model reload: saving goes through a temp file.
        """
        if self._xml is None:
            self._xml = self.env.sim.model.get_xml()
        return self._xml

    def set_state(self, state: SimState, xml: bool = True) -> None:
        """Restore a snapshot; reloads the model only when its XML differs from the live one.

        A stored model that does not load here (robosuite 1.2-1.4 files) is mapped to 1.5's names,
        or else the scene is rebuilt from this environment (see :meth:`_load_foreign`).
        """
        if xml and state.model_xml and self._resolved.get(state.model_xml, state.model_xml) != self.model_xml():
            self._load_model(state.model_xml, len(state.flat))
        self._check_state_size(len(state.flat))
        self.env.sim.reset()
        self.env.sim.set_state_from_flattened(np.asarray(state.flat))
        if state.physics is not None:
            mujoco.mj_setState(self.mj_model, self.mj_data, np.asarray(state.physics), mujoco.mjtState.mjSTATE_INTEGRATION)
        self.env.sim.forward()
        self._reset_controllers(state.controller)
        self._obs = self.env._get_observations(force_update=True)

    def _load_model(self, stored: str, flat_len: int) -> None:
        """Load a stored model: as written, or (once per XML) mapped or rebuilt, then cached."""
        if self._base_xml is None:
            self._base_xml = self.model_xml()  # this environment's own model, for rebuilds
        target = self._resolved.get(stored, stored)
        try:
            self.env.reset_from_xml_string(_fix_asset_paths(target))
            self._xml = target
            self._foreign = self._foreign_models.get(stored, False)
        except Exception as exc:  # noqa: BLE001 - MuJoCo's XML errors come in many types
            if stored in self._resolved:
                raise SimError(f"cannot reload the model resolved for a stored XML into {self.task.env_name}: {exc}") from exc
            self._load_foreign(stored, flat_len, exc)
        self._close_renderers()

    def _load_foreign(self, stored: str, flat_len: int, error: Exception) -> None:
        """A stored model that does not load as written (robosuite 1.2-1.4 files).

        First robosuite 1.4's names and asset folders mapped to 1.5's (the file's own model);
        where that does not load, the scene rebuilt from this environment with the stored fixture
        poses. Either way the stored states must fit: same state size, same objects in order.
        """
        up = legacy.upgrade_model_xml(stored)
        if up.changes:
            try:
                self.env.reset_from_xml_string(_fix_asset_paths(up.xml))
                self._xml, self._foreign = up.xml, True
                self._check_foreign(up.xml, flat_len)
                self._resolved[stored], self._foreign_models[stored] = up.xml, True
                _log.info("stored model loaded with robosuite 1.4 names mapped: %s", "; ".join(up.changes))
                return
            except SimError:
                raise
            except Exception as exc:  # noqa: BLE001 - still not loadable: rebuild below
                error = exc
        self._rebuild(up.xml)
        self._check_foreign(up.xml, flat_len)
        self._resolved[stored], self._foreign_models[stored], self._foreign = self.model_xml(), False, False
        _log.info("stored model does not load into robosuite %s (%s); scene rebuilt from %s",
                  _robosuite_version(), str(error).splitlines()[0][:200], self.task.env_name)

    def _rebuild(self, stored: str) -> None:
        """This environment's own model, with the fixture (and removed-body) poses of ``stored``."""
        self.env.reset_from_xml_string(self._base_xml)
        model = self.mj_model
        for name in (*self.task.fixtures, *self.task.removed):
            body = self.task.objects.get(name, name)
            pose = legacy.body_pose(stored, body)
            if pose is None:
                raise SimError(f"the stored model has no body {body!r}; {self.task.name} places it per scene")
            model.body_pos[self._body(name)], model.body_quat[self._body(name)] = pose
        self.env.sim.forward()
        self._xml = None

    def _check_foreign(self, stored: str, flat_len: int) -> None:
        """The stored states fit: the objects of this environment, in its order, and the loaded state size."""
        problem = legacy.object_mismatch(legacy.free_bodies(stored), legacy.free_bodies(self._base_xml))
        if problem:
            raise SimError(f"{problem} ({self.task.env_name}, task {self.task.name})")
        self._check_state_size(flat_len)

    def _check_state_size(self, flat_len: int) -> None:
        model = self.mj_model
        need = 1 + model.nq + model.nv
        if flat_len != need:
            raise SimError(
                f"a stored state has {flat_len} numbers; {self.task.env_name} in robosuite {_robosuite_version()} "
                f"has {need} (time 1 + qpos {model.nq} + qvel {model.nv})"
            )

    def _reset_controllers(self, memory: np.ndarray | None = None) -> None:
        """Controller memory (the gripper's integrated command, OSC goals) as at an episode start.

        robosuite keeps it in Python, outside MuJoCo's state; without this a replay depends on
        whatever ran before it.
        """
        robot = self.env.robots[0]
        for arm in robot.arms:
            if robot.has_gripper[arm]:
                robot.gripper[arm].current_action = np.zeros(robot.gripper[arm].dof)
        # fresh controllers, as robosuite builds them at reset: goals, cached kinematics and
        # the nullspace reference (joints at episode start) all from the restored state
        robot._load_controller()
        robot.composite_controller.update_state()
        robot.composite_controller.reset()
        if memory is not None:
            arm = robot.part_controllers["right"]
            n = len(arm.initial_joint)
            arm.update_initial_joints(memory[:n])
            robot.gripper["right"].current_action = np.array(memory[n:])

    # ----------------------------------------------------------------- step / signals
    def step(self, action: np.ndarray) -> dict:
        """Apply one 7-D action (6 arm deltas in [-1, 1], gripper: +1 closes) at 20 Hz."""
        action = np.asarray(action, dtype=float)
        if action.shape != (7,):
            raise SimError(f"action has shape {action.shape}; expected (7,)")
        try:
            if self._fast is not None:
                self._obs = self._fast.step(action)
            else:
                self._obs, _, _, _ = self.env.step(action)
            # robosuite's lite physics leaves poses and contacts one substep behind qpos;
            # recompute them so every record and check matches the stored state exactly
            mujoco.mj_forward(self.mj_model, self.mj_data)
        except Exception as exc:  # MuJoCo instabilities surface as assorted errors
            raise SimError(f"simulator step failed: {exc}") from exc
        return self._obs

    def observation(self) -> dict:
        """The latest robosuite observation dict."""
        return self._obs

    def low_dim_obs(self) -> dict[str, np.ndarray]:
        """The low-dim keys robomimic expects (``object`` is robosuite's ``object-state``)."""
        o = self._obs
        return {
            "robot0_eef_pos": np.array(o["robot0_eef_pos"]),
            "robot0_eef_quat": np.array(o["robot0_eef_quat"]),
            "robot0_gripper_qpos": np.array(o["robot0_gripper_qpos"]),
            "object": np.array(o["object-state"]),
        }

    def eef_pose(self) -> np.ndarray:
        """World pose of the grip site: the frame the OSC controller moves."""
        site = self.env.robots[0].eef_site_id["right"]
        data = self.env.sim.data
        return G.make_pose(np.array(data.site_xpos[site]), np.array(data.site_xmat[site]).reshape(3, 3))

    def robot_base_pose(self) -> np.ndarray:
        bid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, "robot0_base")
        data = self.mj_data
        return G.make_pose(np.array(data.xpos[bid]), np.array(data.xmat[bid]).reshape(3, 3))

    def object_pose(self, name: str) -> np.ndarray:
        bid = self._body(name)
        data = self.mj_data
        return G.make_pose(np.array(data.xpos[bid]), np.array(data.xmat[bid]).reshape(3, 3))

    def object_poses(self) -> dict[str, np.ndarray]:
        return {name: self.object_pose(name) for name in self.task.objects}

    # ----------------------------------------------------------------- scene queries (experts)
    def joint_positions(self) -> np.ndarray:
        """The arm's joint angles, base to wrist (robosuite's reference joints of the robot)."""
        return np.array(self.mj_data.qpos[self.env.robots[0]._ref_joint_pos_indexes])

    def site_pos(self, obj: str, site: str) -> np.ndarray:
        """World position of site ``site`` of task object ``obj`` (HybridTable: any object site;
        robosuite's nut scenes: the nut's important sites, e.g. ``handle``)."""
        if isinstance(getattr(self.env, "objects", None), dict):  # HybridTable: models by logical name
            return self.env.site_pos(obj, site)
        body = self.task.objects.get(obj, obj)
        model = next((m for m in getattr(self.env, "nuts", ()) if m.root_body == body), None)
        if model is None or site not in model.important_sites:
            raise SimError(f"task {self.task.name}: object {obj!r} has no site {site!r}")
        sid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, model.important_sites[site])
        return np.array(self.mj_data.site_xpos[sid])

    def joint_qpos(self, obj: str, joint: str) -> float:
        """Position of joint ``joint`` of task object ``obj`` (HybridTable scenes: drawer slide, lid hinge)."""
        if not hasattr(self.env, "joint_qpos"):
            raise SimError(f"task {self.task.name}: {self.task.env_name} has no object joints to read")
        return self.env.joint_qpos(obj, joint)

    def table_height(self) -> float:
        """World height of the table top."""
        return float(self._table_offset()[2])

    def term_signals(self) -> dict[str, int]:
        return {sig: int(fn(self.env)) for sig, fn in self._signal_fns.items()}

    def is_success(self) -> bool:
        return bool(self._success_fn(self.env))

    def gripper_opening(self) -> float:
        """Finger separation in metres (0 = closed)."""
        q = self._obs["robot0_gripper_qpos"]
        return float(abs(q[0] - q[1]))

    # ----------------------------------------------------------------- pose <-> action
    def target_to_action(self, target: np.ndarray, gripper: float, current: np.ndarray | None = None) -> np.ndarray:
        """Delta action that moves the grip site from ``current`` (default: now) toward ``target``.

        Inverse of the controller's scaling: position / output_max, axis-angle / output_max,
        in the robot base frame (BASIC OSC's input frame), clipped to [-1, 1].
        """
        cur = self.eef_pose() if current is None else current
        rb = self.robot_base_pose()[:3, :3]
        dpos = rb.T @ (target[:3, 3] - cur[:3, 3]) / self.max_dpos
        drot = G.mat_to_axisangle(rb.T @ target[:3, :3] @ cur[:3, :3].T @ rb) / self.max_drot
        return np.concatenate([np.clip(dpos, -1, 1), np.clip(drot, -1, 1), [float(gripper)]])

    def action_to_target(self, action: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
        """The pose a delta action commands from ``current`` (default: now)."""
        cur = self.eef_pose() if current is None else current
        rb = self.robot_base_pose()[:3, :3]
        pos = cur[:3, 3] + rb @ (np.asarray(action[:3]) * self.max_dpos)
        rot = rb @ G.axisangle_to_mat(np.asarray(action[3:6]) * self.max_drot) @ rb.T @ cur[:3, :3]
        return G.make_pose(pos, rot)

    # ----------------------------------------------------------------- rendering
    def _renderer(self, height: int, width: int) -> mujoco.Renderer:
        key = (height, width)
        r = self._renderers.get(key)
        if r is None or r.model is not self.mj_model:
            if r is not None:
                close_renderer(r)
            r = open_renderer(self.mj_model, height, width)
            self._renderers[key] = r
        return r

    def _close_renderers(self) -> None:
        """Free the GL contexts now (a new model needs new renderers; dropped ones would be
        freed by the garbage collector, possibly after the EGL display is gone)."""
        for r in self._renderers.values():
            close_renderer(r)
        self._renderers.clear()

    def render(
        self, camera: str = "agentview", height: int = 84, width: int = 84, depth: bool = False, segmentation: bool = False
    ) -> Frame:
        """RGB (and optionally metric depth / body-id segmentation) from a named camera."""
        cam = self._camera_name(camera)
        r = self._renderer(height, width)
        r.update_scene(self.mj_data, camera=cam)
        rgb = r.render().copy()
        d = s = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(self.mj_data, camera=cam)
            d = r.render().astype(np.float32).copy()
            r.disable_depth_rendering()
        if segmentation:
            r.enable_segmentation_rendering()
            r.update_scene(self.mj_data, camera=cam)
            raw = r.render().copy()
            r.disable_segmentation_rendering()
            s = np.full(raw.shape[:2], -1, dtype=np.int32)
            is_geom = raw[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            s[is_geom] = self.mj_model.geom_bodyid[raw[..., 0][is_geom]]
        return Frame(rgb=rgb, depth=d, seg=s)

    def _camera_name(self, camera: str) -> str:
        aliases = {"eye_in_hand": "robot0_eye_in_hand", "agentview": "agentview"}
        name = aliases.get(camera, camera)
        if mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_CAMERA, name) < 0:
            raise SimError(f"camera {camera!r} is not in the model of task {self.task.name}")
        return name

    def camera(self, camera: str, height: int, width: int) -> CameraParams:
        """Intrinsics and extrinsics matching :meth:`render` at this size."""
        cid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_CAMERA, self._camera_name(camera))
        fovy = np.deg2rad(self.mj_model.cam_fovy[cid])
        f = 0.5 * height / np.tan(fovy / 2)
        K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
        rot = np.array(self.mj_data.cam_xmat[cid]).reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        return CameraParams(K=K, cam_to_world=G.make_pose(np.array(self.mj_data.cam_xpos[cid]), rot), height=height, width=width)

    def close(self) -> None:
        """Free the renderers' GL contexts and robosuite's sim."""
        self._close_renderers()
        self.env.close()


def _quat_z(theta: float) -> np.ndarray:
    return np.array([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])


def _robosuite_version() -> str:
    robosuite = _import_robosuite()
    return str(robosuite.__version__)


def _fix_asset_paths(xml: str) -> str:
    """Point mesh/texture paths of a saved model at this machine's robosuite install."""
    robosuite = _import_robosuite()
    root = os.path.dirname(robosuite.__file__)
    tree = ET.fromstring(xml)
    for elem in tree.iter():
        path = elem.get("file")
        if path and "robosuite" in path and not os.path.exists(path):
            parts = path.replace("\\", "/").split("/")
            idx = max(i for i, p in enumerate(parts) if p == "robosuite")
            elem.set("file", os.path.join(root, *parts[idx + 1 :]))
    return ET.tostring(tree, encoding="unicode")


def make_env(task: str | TaskSpec, fast_osc: bool = True, **env_kwargs) -> SimEnv:
    """Build the simulator for a task variant name (see ``hybridgen tasks``).

    ``env_kwargs`` go to ``robosuite.make``; ``fast_osc=False`` steps with robosuite's own
    controller loop (same results, about half the speed: see :class:`SimEnv`).
    """
    spec = get_task(task) if isinstance(task, str) else task
    return SimEnv(spec, env_kwargs or None, fast_osc=fast_osc)


def env_args_json(env: SimEnv) -> str:
    return json.dumps(env.env_args())
