"""The typed seam between the simulator and everything above it.

Generation, the scripted experts, source preparation, segmentation replay, planning and
the recorder see a simulator only through :class:`Simulator`; :class:`~hybridgen.sim.env.SimEnv`
implements it on robosuite, and test fakes implement the few members they need. Nothing
outside ``hybridgen.sim`` reaches into robosuite (``tests/test_layering.py`` enforces it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from ..tasks import TaskSpec
    from .env import Frame
    from .state import SimState


@runtime_checkable
class Simulator(Protocol):
    """One scene of a task variant: poses in, 7-D delta actions out, states that restore exactly."""

    task: TaskSpec  # object names, subtasks and signals the callers plan and record over

    # --------------------------------------------------------------- episode and state
    def reset(self, seed: int) -> None:
        """New scene from the task's placement ranges: one per attempt or collected demo."""

    def step(self, action: np.ndarray) -> dict:
        """Apply one action at the control rate: the executors' only way to move the robot."""

    def flat_state(self) -> np.ndarray:
        """robomimic's flattened (time, qpos, qvel): the ``states`` row the recorder stores."""

    def get_state(self) -> SimState:
        """Snapshot that restores bit for bit (keypoint binding restores the scene after)."""

    def set_state(self, state: SimState, xml: bool = True) -> None:
        """Restore a stored state: replay of demos, source preparation, keypoint binding."""

    def model_xml(self) -> str:
        """The live model as MJCF: stored with each episode (fixture poses vary per scene)."""

    def env_args(self) -> dict:
        """robomimic ``env_args``: the dataset header that lets a file rebuild this scene."""

    # --------------------------------------------------------------- what the recorder logs
    def eef_pose(self) -> np.ndarray:
        """World pose (4x4) of the grip site, the frame the controller moves."""

    def robot_base_pose(self) -> np.ndarray:
        """World pose of the robot base: experts reason about reach from it."""

    def object_pose(self, name: str) -> np.ndarray:
        """World pose of a task object (logical name): the frame source segments are carried in."""

    def object_poses(self) -> dict[str, np.ndarray]:
        """Every task object's pose: MimicGen's per-step datagen info."""

    def term_signals(self) -> dict[str, int]:
        """Subtask termination signals now: segment boundaries of a source demo."""

    def is_success(self) -> bool:
        """Whether the task is solved now: the per-step reward."""

    def low_dim_obs(self) -> dict[str, np.ndarray]:
        """The low-dim observation keys robomimic trains on."""

    def render(self, camera: str = "agentview", height: int = 84, width: int = 84, depth: bool = False,
               segmentation: bool = False) -> Frame:
        """A camera image (image observations, demo videos for the VLM, keypoint proposals)."""

    # --------------------------------------------------------------- pose <-> action
    def target_to_action(self, target: np.ndarray, gripper: float, current: np.ndarray | None = None) -> np.ndarray:
        """Delta action toward a target pose: how executors turn poses into actions."""

    def action_to_target(self, action: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
        """The pose a delta action commands: the target a demo without one implies."""

    # --------------------------------------------------------------- scene queries for experts
    def joint_positions(self) -> np.ndarray:
        """Arm joint angles, base to wrist: experts keep the wrist inside its range."""

    def site_pos(self, obj: str, site: str) -> np.ndarray:
        """World position of a named site of a task object (handle, socket, ring): expert goals."""

    def joint_qpos(self, obj: str, joint: str) -> float:
        """Position of a named joint of a task object (drawer slide, lid hinge): expert progress."""

    def table_height(self) -> float:
        """Height of the table top: experts lift and carry relative to it."""

    # --------------------------------------------------------------- raw MuJoCo (not robosuite)
    @property
    def mj_model(self) -> mujoco.MjModel:
        """The live MuJoCo model: planning scenes, IK, contacts and extents read it."""

    @property
    def mj_data(self) -> mujoco.MjData:
        """The live MuJoCo data, read-only by convention: poses and contacts for planning."""

    def body_id(self, name: str) -> int:
        """MuJoCo body id of a task object: contact and extent queries on the raw model."""
