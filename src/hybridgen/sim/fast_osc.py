"""robosuite's ``env.step`` for the Panda's BASIC / OSC_POSE controller, with less Python per substep.

robosuite runs its arm controller in Python at every one of the 25 physics substeps of a control
step: name lookups, four Jacobian calls, fresh arrays, the composite-controller plumbing and the
action-limit properties it re-derives for each assert cost ~70 % of a step (issue 19). The law
itself is a few small matrix products. :class:`FastOSC` runs the same step with the same law, and
the result is bit for bit robosuite's (``tests/sim/test_fast_osc.py``):

* the goal is set by robosuite's own controllers (their ``set_goal``, once per control step), so
  goal arithmetic, the gripper's integrated command and all controller memory stay theirs;
* per substep: ``mj_step1``, one Jacobian and one mass-matrix call into preallocated buffers, the
  torque law as one numba call (:mod:`hybridgen.sim.osc_kernel`, which says why it is exact),
  ``mj_step2``;
* what does not change within a control step is computed once: the base frame and so the world
  goal of a fixed-base arm, and the gripper's command (its controller's output ignores the state;
  MuJoCo never writes ``ctrl``, so writing it once per step is writing it every substep);
* observables update only on the substeps where one samples (:mod:`hybridgen.sim.obs_clock`).

Skipped: robosuite's proprioceptive history buffers (``recent_qpos``, ``recent_ee_*``), which only
robosuite's Wipe task reads. The reward's bookkeeping and the observation dict run as in robosuite.
:func:`unsupported` names the settings this does not cover; SimEnv then keeps robosuite's step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from robosuite import macros

from .obs_clock import ObservableClock
from .osc_kernel import osc_substep

ARM, GRIPPER = "right", "right_gripper"


def unsupported(env) -> str | None:  # noqa: ANN001 - robosuite's env
    """Why :class:`FastOSC` cannot stand in for ``env.step`` here, or None when it can."""
    robots = getattr(env, "robots", ())
    if len(robots) != 1 or type(robots[0]).__name__ != "FixedBaseRobot":
        return "one fixed-base robot only"
    robot = robots[0]
    if type(robot.composite_controller).__name__ != "CompositeController":
        return f"composite controller {type(robot.composite_controller).__name__} (BASIC only)"
    if set(robot.part_controllers) != {ARM, GRIPPER} or set(robot.composite_controller.grippers) != {GRIPPER}:
        return f"controller parts {sorted(robot.part_controllers)}"
    arm, grip = robot.part_controllers[ARM], robot.part_controllers[GRIPPER]
    if type(arm).__name__ != "OperationalSpaceController":
        return f"arm controller {type(arm).__name__}"
    if (arm.impedance_mode, arm.input_type, arm.input_ref_frame, arm.uncoupling, arm.use_ori) != (
        "fixed", "delta", "base", True, True):
        return "OSC_POSE with fixed impedance, delta input in the base frame, uncoupled pos/ori only"
    if arm.interpolator_pos is not None or arm.interpolator_ori is not None or not arm.lite_physics:
        return "OSC without interpolators, lite physics"
    if type(grip).__name__ != "SimpleGripController" or grip.interpolator is not None or not grip.use_action_scaling:
        return "GRIP gripper controller with action scaling, no interpolator"
    if not macros.ENABLE_NUMBA:
        return "robosuite's numba kernels are off (macros.ENABLE_NUMBA)"
    if not env.lite_physics or env.viewer is not None or env.has_renderer:
        return "lite physics without a viewer"
    if _base_dofs(env.sim.model._model, env.sim.model.site_name2id(f"{arm.naming_prefix}{arm.part_name}_center")):
        return "the arm's base moves"
    return None


def _base_dofs(model: mujoco.MjModel, site: int) -> int:
    """Degrees of freedom between the world and ``site`` (0: the site is fixed in the world)."""
    body, n = int(model.site_bodyid[site]), 0
    while body > 0:
        n += int(model.body_dofnum[body])
        body = int(model.body_parentid[body])
    return n


@dataclass
class _Binding:
    """Ids, index arrays, limits and buffers of one (MjSim, controllers) pair; rebuilt when either is replaced."""

    sim: object
    arm: object
    grip: object
    model: mujoco.MjModel
    data: mujoco.MjData
    nsub: int
    ref_sid: int
    base_sid: int
    arm_slice: slice  # the arm's / gripper's part of the action
    grip_slice: slice
    gripper_model: object  # formats the gripper action (PandaGripper: integrates its sign)
    qpos_index: np.ndarray
    qvel_index: np.ndarray
    arm_act: np.ndarray
    grip_act: np.ndarray
    arm_lo: np.ndarray
    arm_hi: np.ndarray
    grip_lo: np.ndarray
    grip_hi: np.ndarray
    jacp: np.ndarray  # (3, nv) grip-site position Jacobian
    jacr: np.ndarray  # (3, nv) rotation Jacobian
    mass_full: np.ndarray  # (nv, nv)
    # scratch in the layouts robosuite's kernels see (osc_kernel): C Jacobians, an F mass matrix
    j_full: np.ndarray  # (6, n)
    j_pos: np.ndarray  # (3, n)
    j_ori: np.ndarray  # (3, n)
    mass: np.ndarray  # (n, n) Fortran order


def _bind(env) -> _Binding:  # noqa: ANN001 - robosuite's env
    sim, robot = env.sim, env.robots[0]
    arm, grip = robot.part_controllers[ARM], robot.part_controllers[GRIPPER]
    composite = robot.composite_controller
    model, nv, n = sim.model._model, sim.model.nv, len(arm.qvel_index)
    ctrlrange = sim.model.actuator_ctrlrange
    arm_act = np.asarray(robot._ref_actuators_indexes_dict[ARM], dtype=np.intp)
    grip_act = np.asarray(robot._ref_actuators_indexes_dict[GRIPPER], dtype=np.intp)
    return _Binding(
        sim=sim, arm=arm, grip=grip, model=model, data=sim.data._data,
        nsub=int(env.control_timestep / env.model_timestep),
        ref_sid=sim.model.site_name2id(arm.ref_name),
        base_sid=sim.model.site_name2id(f"{arm.naming_prefix}{arm.part_name}_center"),
        arm_slice=slice(*composite._action_split_indexes[ARM]), grip_slice=slice(*composite._action_split_indexes[GRIPPER]),
        gripper_model=composite.grippers[GRIPPER],
        qpos_index=np.asarray(arm.qpos_index, dtype=np.intp), qvel_index=np.asarray(arm.qvel_index, dtype=np.intp),
        arm_act=arm_act, grip_act=grip_act,
        arm_lo=ctrlrange[arm_act, 0], arm_hi=ctrlrange[arm_act, 1],
        grip_lo=ctrlrange[grip_act, 0], grip_hi=ctrlrange[grip_act, 1],
        jacp=np.zeros((3, nv)), jacr=np.zeros((3, nv)), mass_full=np.zeros((nv, nv)),
        j_full=np.zeros((6, n)), j_pos=np.zeros((3, n)), j_ori=np.zeros((3, n)), mass=np.zeros((n, n), order="F"),
    )


@dataclass(frozen=True)
class _Goal:
    """What the substeps of one control step share: the world goal, the gains, the nullspace target."""

    pos: np.ndarray  # (3,) world
    ori: np.ndarray  # (3, 3) world
    kp: np.ndarray  # (6,)
    kd: np.ndarray  # (6,)
    initial_joint: np.ndarray


class FastOSC:
    """Steps one robosuite env as ``env.step`` does, with the arm's OSC law in few Python calls."""

    def __init__(self, env) -> None:  # noqa: ANN001 - robosuite's env
        reason = unsupported(env)
        if reason:
            raise ValueError(f"fast OSC does not cover this env: {reason}")
        self.env = env
        self._b: _Binding | None = None
        self._clock = ObservableClock(env)

    def _binding(self) -> _Binding | None:
        """The current binding (None: the reloaded scene is not covered); resets from XML replace the
        sim, controller resets the controllers."""
        env, b = self.env, self._b
        parts = env.robots[0].part_controllers
        if b is None or b.sim is not env.sim or b.arm is not parts.get(ARM) or b.grip is not parts.get(GRIPPER):
            b = self._b = None if unsupported(env) else _bind(env)
        return b

    def step(self, action: np.ndarray) -> dict:
        """One control step (robosuite's ``MujocoEnv.step`` with lite physics); returns the observation."""
        env, b, clock = self.env, self._binding(), self._clock
        if b is None:
            return env.step(action)[0]
        if env.done:
            raise ValueError("executing action in terminated episode")
        env.timestep += 1
        model, data = b.model, b.data
        clock.begin()
        for i in range(b.nsub):
            mujoco.mj_step1(model, data)
            if i == 0:
                goal = self._set_goal(b, action)
            self._arm_torques(b, goal)
            mujoco.mj_step2(model, data)
            clock.substep()
        clock.end()
        env.cur_time += env.control_timestep
        env._post_action(action)
        return env._get_observations()

    def _set_goal(self, b: _Binding, action: np.ndarray) -> _Goal:
        """robosuite's policy-step goal update, by robosuite's controllers; the world goal for the substeps.

        ``CompositeController.update_state`` + ``set_goal``, less what no goal reads: before its
        goal arithmetic each part controller refreshes its whole state (Jacobians, mass matrix,
        joints); the OSC goal reads only the grip site's pose, the gripper's none. The rest is
        refreshed every substep here anyway. Also writes the gripper's command, constant over the step.
        """
        arm, grip, data = b.arm, b.grip, b.data
        arm.update_origin(np.array(data.site_xpos[b.base_sid]), np.array(data.site_xmat[b.base_sid].reshape([3, 3])))
        arm.ref_pos[:] = np.array(data.site_xpos[b.ref_sid])
        arm.ref_ori_mat[:, :] = np.array(data.site_xmat[b.ref_sid].reshape([3, 3]))
        arm.new_update = grip.new_update = False  # their set_goal's update(): done above, as far as goals read it
        arm.set_goal(action[b.arm_slice])
        grip.set_goal(b.gripper_model.format_action(action[b.grip_slice]))
        arm.new_update = grip.new_update = True  # as robosuite's run_controller leaves them
        self._gripper(b)
        # the base frame of a fixed-base arm is the same at every substep: its world goal is too
        return _Goal(pos=arm.origin_pos + np.dot(arm.origin_ori, arm.goal_pos), ori=np.dot(arm.origin_ori, arm.goal_ori),
                     kp=np.array(arm.kp, dtype=float), kd=np.array(arm.kd, dtype=float),
                     initial_joint=np.array(arm.initial_joint, dtype=float))

    @staticmethod
    def _gripper(b: _Binding) -> None:
        """SimpleGripController.run_controller (state-independent) and the robot's clip into ctrl."""
        g = b.grip
        ctrl_range = np.stack([g.actuator_min, g.actuator_max], axis=-1)
        bias = 0.5 * (ctrl_range[:, 1] + ctrl_range[:, 0])
        weight = 0.5 * (ctrl_range[:, 1] - ctrl_range[:, 0])
        vels = bias + weight * np.array(g.goal_qvel)
        b.data.ctrl[b.grip_act] = np.clip(vels, b.grip_lo, b.grip_hi)

    @staticmethod
    def _arm_torques(b: _Binding, goal: _Goal) -> None:
        """OperationalSpaceController.run_controller and the robot's clip, into ``ctrl`` (osc_kernel)."""
        model, data, sid = b.model, b.data, b.ref_sid
        mujoco.mj_jacSite(model, data, b.jacp, b.jacr, sid)
        mujoco.mj_fullM(model, b.mass_full, data.qM)
        osc_substep(b.jacp, b.jacr, b.mass_full, data.qpos, data.qvel, data.qfrc_bias, data.site_xpos[sid],
                    data.site_xmat[sid].reshape(3, 3), b.qpos_index, b.qvel_index, goal.pos, goal.ori, goal.kp, goal.kd,
                    goal.initial_joint, b.arm_lo, b.arm_hi, b.arm_act, data.ctrl, b.j_full, b.j_pos, b.j_ori, b.mass)
