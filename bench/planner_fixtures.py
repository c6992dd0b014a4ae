"""Replannable segments for ``bench/planner.py`` and the planner tests (no library code uses them).

**Source segments** (the benchmark's default): for each source demo and each maximal ``R``
run ``[a, b)`` inside a subtask (``hybridgen.segmentation.boundaries.subtask_segments``)
whose next step ``b`` starts a ``D`` run of the same subtask, in a new scene:

* reference object: the subtask's ``object_ref`` (square: the nut for subtask 0, the peg for
  subtask 1); source frame = its pose at the subtask's first step, new frame = its pose in
  the new scene (MimicGen's object-centric transform, ``geometry.transform_relative``);
* start: where the robot is at ``a`` — the reset grip-site pose when ``a`` is the demo's
  first step, else the source grip-site pose at ``a`` transformed;
* goal: the source *target* pose at ``b`` (the first pose of the next D run) transformed;
* scene at the planning moment: the reset scene; when the object was grasped at ``a``
  (the grasp signal, debounced) the arm is put at ``start`` by IK, the fingers as in the
  source, and the held object rigidly in the hand with the source's object-in-grip-site
  relation at ``a`` (``SimEnv.set_object_pose``), so held-object collision and keypoints are right;
* constraints: the path constraints of the stage stage 1 picks (``ReplanContext.stage_for``):
  the grasp stage before the grasp, the stage after it once the object is held;
* keypoints: the keypoint key's world positions in that scene; those on the held object
  (and keypoint 0, the end-effector) move with the hand.

A segment keeps a qpos snapshot of its scene: :meth:`SourceSegment.apply` puts the env back
into it, so several solvers can be run on exactly the same segment.

**Sampled Square segments** (``bench/planner.py --sampled``): two per scene stand in for the
replannable parts of a Square demo: *approach* (home -> 8 cm above the nut handle, gripper
open) and *transport* (nut grasped and lifted 3 cm -> nut 4 cm above the square peg, a "keep
the nut level" path constraint in ReKep's format). The grasp is set kinematically (arm by IK,
nut placed rigidly in the closed gripper), so no physics runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Sequence

import mujoco
import numpy as np

from hybridgen import geometry as G
from hybridgen.keypoints.bundled import bundled_keypoints
from hybridgen.constraints.store import load_stored_program
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.errors import PlanningError
from hybridgen.generation.attempt import runs
from hybridgen.generation.replan import ReplanContext
from hybridgen.keypoints.keypoint import Keypoint
from hybridgen.planning import PandaIK, PlanningScene, world_keypoints
from hybridgen.planning.kinematics import joint_positions
from hybridgen.segmentation.boundaries import debounce, subtask_segments
from hybridgen.segmentation.labels import read_pose_labels
from hybridgen.sim import SimEnv, make_env

FINGER_JOINTS = ("gripper0_right_finger_joint1", "gripper0_right_finger_joint2")
GRASP_MIN_ON = 5  # steps: a shorter grasp-signal run is a contact blip, not a grasp
DOWN = np.array([0.0, 0.0, -1.0])


def _set_arm(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> None:
    """Write the Panda's seven arm joints (kinematic setups: no physics runs)."""
    for i in range(7):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot0_joint{i + 1}")
        data.qpos[model.jnt_qposadr[jid]] = q[i]


def _set_fingers(model: mujoco.MjModel, data: mujoco.MjData, values: Sequence[float]) -> None:
    for name, val in zip(FINGER_JOINTS, values):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = val


# ----------------------------------------------------------------------------- source segments
@dataclass
class SourceSegment:
    """One replannable segment in a new scene: the inputs of ``plan_replannable`` plus provenance."""

    name: str  # "<demo>:s<subtask>:R[a:b)"
    demo: str
    subtask: int
    run: tuple[int, int]
    scene_seed: int
    start: np.ndarray
    goal: np.ndarray
    gripper: float
    stage: int  # program stage whose path constraints apply (1-based; 0: none)
    held_bodies: list[str]
    held_indices: list[int]
    keypoints: np.ndarray  # (K, 3) world, at the planning moment
    path_constraints: list  # program Constraint objects (plan_replannable binds the grasp helper)
    qpos: np.ndarray = field(repr=False)  # the scene at the planning moment
    note: str = ""

    def apply(self, env: SimEnv) -> None:
        """Put the env's MuJoCo state into this segment's scene (positions only, velocities zero)."""
        d = env.mj_data
        d.qpos[:] = self.qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(env.mj_model, d)

    def plan_kwargs(self) -> dict:
        """Keyword arguments of :func:`hybridgen.planning.replan.plan_replannable` (after ``env``)."""
        return dict(start=self.start, goal=self.goal, path_constraints=self.path_constraints,
                    keypoints_world=self.keypoints, held_indices=self.held_indices, held_bodies=self.held_bodies,
                    gripper=self.gripper)


def replannable_runs(labels: np.ndarray, subtasks: Sequence[tuple[int, int]]) -> list[tuple[int, int, int]]:
    """(subtask, a, b): maximal R runs ``[a, b)`` inside a subtask followed, at ``b``, by a D step of that subtask."""
    lab = np.asarray(labels)
    return [(k, s0 + a, s0 + b) for k, (s0, s1) in enumerate(subtasks)
            for label, a, b in runs(lab[s0:s1]) if label == b"R" and s0 + b < s1]


def _source_fingers(model: mujoco.MjModel, demo: Any, t: int) -> np.ndarray | None:
    """Finger joint positions at step t from the stored flat state [time, qpos, qvel], if the layouts match."""
    states = np.asarray(demo.states)
    if states.ndim != 2 or states.shape[1] != 1 + model.nq + model.nv:
        return None
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in FINGER_JOINTS]
    return states[t, 1 + np.array(adr)]


def _debounced_grasp(demo: Any, sig_name: str | None, min_on: int) -> tuple[np.ndarray, Any]:
    """The debounced grasp signal, and the demo with it in place (its boundaries then ignore the blips too)."""
    if sig_name not in demo.signals:
        return np.zeros(len(demo), bool), demo
    raw = demo.signals[sig_name]
    grasp = debounce(raw, min_on)
    clean = dataclasses.replace(demo, signals={**demo.signals, sig_name: grasp.astype(np.asarray(raw).dtype)})
    return grasp, clean


def source_segments(
    env: SimEnv, demo: Any, labels: np.ndarray, program: Any, key: Sequence[Keypoint], scene_seed: int,
    grasp_signal: str | None = None, debounce_steps: int = GRASP_MIN_ON,
) -> list[SourceSegment]:
    """The replannable segments of one source demo in the new scene ``env.reset(scene_seed)`` (module doc).

    ``demo`` is a :class:`hybridgen.dataset.hdf5.SourceDemo`; ``labels`` its D/R labels;
    ``key`` the keypoint key (``bundled_keypoints(family)``). Segments whose start cannot be
    reached by the arm in the new scene are returned too, with a ``note``.
    """
    task = env.task
    sig_name = grasp_signal or next((s.term_signal for s in task.subtasks if s.term_signal), None)
    grasp, clean = _debounced_grasp(demo, sig_name, debounce_steps)
    subtasks = subtask_segments(clean, task)
    stages = ReplanContext(program, [])  # stage_for reads only the program
    env.reset(scene_seed)
    m, d = env.mj_model, env.mj_data
    mujoco.mj_forward(m, d)
    reset_qpos = d.qpos.copy()
    home = env.eef_pose()
    obj_of_kp = {k.index: k.body for k in key}
    out = []
    for k, a, b in replannable_runs(labels, subtasks):
        ref = task.subtasks[k].object_ref
        s0 = subtasks[k][0]
        src_frame, new_frame = demo.object_poses[ref][s0], env.object_pose(ref)
        d.qpos[:] = reset_qpos
        mujoco.mj_forward(m, d)
        start = home.copy() if a == 0 else G.transform_relative(demo.eef_pose[a], src_frame, new_frame)
        goal = G.transform_relative(demo.target_pose[b], src_frame, new_frame)
        held_obj = task.held_in(k)  # the object carried in this subtask, if any
        held = bool(grasp[a]) and held_obj is not None
        note = ""
        if a != 0:  # put the arm at start
            ik = PandaIK.from_mujoco(m, d)
            q = ik.solve(start, joint_positions(m, d), samples=36, interval_deg=360.0)
            if q is None:
                note = "start unreachable in the new scene"
            else:
                _set_arm(m, d, q)
                fingers = _source_fingers(m, demo, a)
                if fingers is not None:
                    _set_fingers(m, d, fingers)
                mujoco.mj_kinematics(m, d)
        held_bodies, held_idx = [], []
        if held:
            rel = G.pose_inv(demo.eef_pose[a]) @ demo.object_poses[held_obj][a]  # object in the grip site
            mujoco.mj_kinematics(m, d)
            env.set_object_pose(held_obj, env.eef_pose() @ rel)
            held_bodies = [held_obj]
            held_idx = sorted(i for i, o in obj_of_kp.items() if o == held_obj)
        mujoco.mj_forward(m, d)
        stage = stages.stage_for(held)
        out.append(SourceSegment(
            name=f"{demo.name}:s{k}:R[{a}:{b})", demo=demo.name, subtask=k, run=(a, b), scene_seed=scene_seed,
            start=start, goal=goal, gripper=float(np.asarray(demo.gripper_action[a]).ravel()[0]),
            stage=stage.index if stage else 0, held_bodies=held_bodies, held_indices=held_idx,
            keypoints=world_keypoints(env, key), path_constraints=list(stage.paths) if stage else [],
            qpos=d.qpos.copy(), note=note,
        ))
    d.qpos[:] = reset_qpos
    mujoco.mj_forward(m, d)
    return out


def load_source_segments(
    env: SimEnv, path: str, num_demos: int | None = None, scene_seed: int = 0, family: str | None = None,
) -> list[SourceSegment]:
    """Segments of the first ``num_demos`` demos of an analysed source file, demo i in scene ``scene_seed + i``."""
    program = load_stored_program(path)
    if program is None:
        raise PlanningError(f"{path}: no stored constraint program (run `hybridgen analyze` first)")
    labels = read_pose_labels(path)
    key = bundled_keypoints(family or env.task.family)
    out = []
    for i, demo in enumerate(load_sources(path)[:num_demos]):
        if labels.get(demo.name) is None:
            raise PlanningError(f"{path}: {demo.name} has no pose labels (run `hybridgen analyze` first)")
        out.extend(source_segments(env, demo, labels[demo.name], program, key, scene_seed + i))
    return out


# ----------------------------------------------------------------------------- sampled Square segments
def stage2_path_constraint1(end_effector: np.ndarray, keypoints: np.ndarray) -> float:
    """The nut stays level: the normal of its plane (keypoints 0, 1, 2) is vertical (sine of the tilt)."""
    n = np.cross(keypoints[1] - keypoints[0], keypoints[2] - keypoints[0])
    n = n / np.linalg.norm(n)
    return np.linalg.norm(np.cross(n, np.array([0.0, 0.0, 1.0])))


@dataclass
class Segment:
    """A sampled segment: the arguments of ``PathPlanner.plan``."""

    name: str
    start: np.ndarray
    goal: np.ndarray
    scene: PlanningScene
    constraints: list
    keypoints: np.ndarray | None
    held: list[int]
    gripper: float


def make_square_env() -> SimEnv:
    """The Square scene of the sampled segments: square_d0 (both pegs; the nut is placed by ``square_segments``)."""
    return make_env("square_d0")


def _grasp_rot(nut_rot: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Gripper pointing down, site x across the handle (along nut y); of the two signs the one nearer ``current``."""
    cands = []
    for sign in (1.0, -1.0):
        x = sign * nut_rot[:, 1].copy()
        x[2] = 0.0
        x /= np.linalg.norm(x)
        cands.append(np.stack([x, np.cross(DOWN, x), DOWN], axis=1))
    return min(cands, key=lambda r: G.rotation_angle(r, current))


def _transport_goal(ik: PandaIK, q: np.ndarray, peg: np.ndarray, nut_now: np.ndarray, ee_nut: np.ndarray) -> np.ndarray | None:
    """Grip-site goal with the nut 4 cm above the peg, at the reachable quarter turn nearest its yaw now."""
    yaw = np.arctan2(nut_now[1, 0], nut_now[0, 0])
    base = np.round(yaw / (np.pi / 2)) * (np.pi / 2)  # the peg is axis-aligned: any quarter turn fits
    for dyaw in sorted((base + k * np.pi / 2 - yaw for k in (-1, 0, 1, 2)), key=abs):
        nut_goal = G.make_pose(peg + [0, 0, 0.1 + 0.04 + 0.01], G.rot_z(dyaw) @ nut_now[:3, :3])
        cand = nut_goal @ G.pose_inv(ee_nut)
        if ik.solve(cand, q, samples=36, interval_deg=360.0) is not None:
            return cand
    return None


def square_segments(env: SimEnv, seed: int) -> list[Segment]:
    """Reset to a seeded scene and build its approach and transport segments."""
    env.reset(seed)
    m, d = env.mj_model, env.mj_data
    # the nut from our own RNG over Square's D0 ranges, as before scenes were seeded
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.115, 0.11], [-0.11, 0.225])
    nut_z = float(env.object_pose("square_nut")[2, 3])
    env.set_object_pose("square_nut", G.make_pose(np.array([*xy, nut_z]), G.rot_z(rng.uniform(0, 2 * np.pi))))
    mujoco.mj_kinematics(m, d)
    nut = env.object_pose("square_nut")
    handle = env.site_pos("square_nut", "handle")
    peg = env.object_pose("square_peg")[:3, 3]
    site = "gripper0_right_grip_site"
    home = PlanningScene.from_mujoco(m, d, ee_site=site, exclude_geoms=())
    rot = _grasp_rot(nut[:3, :3], home.ee_pose[:3, :3])
    pre = G.make_pose(handle + [0, 0, 0.08], rot)
    segs = [Segment("approach", home.ee_pose, pre, home, [], None, [], -1.0)]

    # grasped: EE at the handle, nut rigid in the hand, lifted 3 cm above the table
    ee_nut = G.pose_inv(G.make_pose(handle, rot)) @ nut
    lift = env.table_height() + 0.03 - nut[2, 3] + 0.01
    grasp = G.make_pose(handle + [0, 0, max(lift, 0.0)], rot)
    ik = PandaIK.from_mujoco(m, d)
    q = ik.solve(grasp, joint_positions(m, d), samples=36, interval_deg=360.0)
    if q is None:
        return segs
    _set_arm(m, d, q)
    nut_now = grasp @ ee_nut
    env.set_object_pose("square_nut", nut_now)
    _set_fingers(m, d, (0.02, -0.02))
    mujoco.mj_kinematics(m, d)
    held = PlanningScene.from_mujoco(m, d, ee_site=site, held_bodies=[m.body(env.body_id("square_nut")).name])
    goal = _transport_goal(ik, q, peg, nut_now, ee_nut)
    if goal is not None:
        kp = (nut_now @ np.array([[0, 0, 0, 1], [0.03, 0, 0, 1], [0, 0.03, 0, 1.0]]).T).T[:, :3]
        segs.append(Segment("transport", held.ee_pose, goal, held, [stage2_path_constraint1], kp, [0, 1, 2], 1.0))
    return segs
