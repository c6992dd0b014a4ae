"""Replannable segments of labelled source demos placed in new scenes, as HybridGen's stage 1 meets them.

For each source demo and each maximal ``R`` run ``[a, b)`` inside a subtask (subtasks from
``hybridgen.generation.segments.subtask_segments``) whose next step ``b`` starts a ``D``
run of the same subtask, in a new scene:

* reference object: the subtask's ``object_ref`` (square: the nut for subtask 0, the peg for
  subtask 1); source frame = its pose at the subtask's first step, new frame = its pose in
  the new scene (MimicGen's object-centric transform, ``geometry.transform_relative``);
* start: where the robot is at ``a`` — the reset grip-site pose when ``a`` is the demo's
  first step, else the source grip-site pose at ``a`` transformed;
* goal: the source *target* pose at ``b`` (the first pose of the next D run) transformed;
* scene at the planning moment: the reset scene; when the object was grasped at ``a``
  (the grasp signal, debounced) the arm is put at ``start`` by IK, the fingers as in the
  source, and the held object rigidly in the hand with the source's object-in-grip-site
  relation at ``a`` (its free joint set), so held-object collision and keypoints are right;
* constraints: the program's path constraints of the stage in progress — stage 1 before the
  grasp, the stage after the grasp stage once the object is held;
* keypoints: the keypoint key's world positions in that scene; those on the held object
  (and keypoint 0, the end-effector) move with the hand.

The segment keeps a qpos snapshot of its scene: :meth:`SourceSegment.apply` puts the env back
into it, so several solvers can be run on exactly the same segment.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Sequence

import mujoco
import numpy as np

from .. import geometry as G
from .kinematics import PandaIK, joint_positions
from .replan import EE_SITE, resolve_body, world_keypoints

FINGER_JOINTS = ("gripper0_right_finger_joint1", "gripper0_right_finger_joint2")


@dataclass
class SourceSegment:
    """One replannable segment in a new scene: the inputs of :func:`plan_replannable` plus provenance."""

    name: str  # "<demo>:s<subtask>:R[a:b)"
    demo: str
    subtask: int
    run: tuple[int, int]
    scene_seed: int
    start: np.ndarray
    goal: np.ndarray
    gripper: float
    stage: int  # program stage whose path constraints apply (1-based)
    held_bodies: list[str]
    held_indices: list[int]
    keypoints: np.ndarray  # (K, 3) world, at the planning moment
    path_constraints: list  # program Constraint objects (plan_replannable binds the grasp helper)
    qpos: np.ndarray = field(repr=False)  # the scene at the planning moment
    note: str = ""

    def apply(self, env: Any) -> None:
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


def debounce(signal: np.ndarray, min_on: int = 5) -> np.ndarray:
    """The signal with 'on' runs shorter than ``min_on`` steps removed (a one-step contact is not a grasp)."""
    s = np.asarray(signal).astype(bool).copy()
    edges = np.flatnonzero(np.diff(np.concatenate([[0], s.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < min_on:
            s[a:b] = False
    return s


def replannable_runs(labels: np.ndarray, subtasks: Sequence[tuple[int, int]]) -> list[tuple[int, int, int]]:
    """(subtask, a, b): maximal R runs ``[a, b)`` inside a subtask followed, at ``b``, by a D step of that subtask."""
    lab = np.asarray(labels)
    out = []
    for k, (s0, s1) in enumerate(subtasks):
        t = s0
        while t < s1:
            if lab[t] != b"R":
                t += 1
                continue
            a = t
            while t < s1 and lab[t] == b"R":
                t += 1
            if t < s1:  # lab[t] == D inside the subtask
                out.append((k, a, t))
    return out


def _set_free_joint(model, data, body: str, pose: np.ndarray) -> None:
    """Place ``body`` at world ``pose`` through the free joint on it or on its nearest ancestor (kinematics must be current)."""
    bid = jb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    while jb > 0 and not (model.body_jntadr[jb] >= 0 and model.jnt_type[model.body_jntadr[jb]] == mujoco.mjtJoint.mjJNT_FREE):
        jb = model.body_parentid[jb]
    if jb <= 0:
        raise ValueError(f"body {body!r} has no free joint")
    cur_body = G.make_pose(data.xpos[bid], data.xmat[bid].reshape(3, 3))
    cur_joint = G.make_pose(data.xpos[jb], data.xmat[jb].reshape(3, 3))
    new_joint = pose @ G.pose_inv(cur_body) @ cur_joint  # the same rigid motion for the joint's body
    jnt = model.body_jntadr[jb]
    q, v = model.jnt_qposadr[jnt], model.jnt_dofadr[jnt]
    data.qpos[q : q + 3] = new_joint[:3, 3]
    data.qpos[q + 3 : q + 7] = G.mat_to_quat_wxyz(new_joint[:3, :3])
    data.qvel[v : v + 6] = 0.0


def _set_arm(model, data, q: np.ndarray) -> None:
    for i in range(7):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot0_joint{i + 1}")
        data.qpos[model.jnt_qposadr[jid]] = q[i]


def _source_fingers(model, demo, t: int) -> np.ndarray | None:
    """Finger joint positions at step t from the stored flat state [time, qpos, qvel], if the layouts match."""
    states = np.asarray(demo.states)
    if states.ndim != 2 or states.shape[1] != 1 + model.nq + model.nv:
        return None
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in FINGER_JOINTS]
    return states[t, 1 + np.array(adr)]


def _held_stage(program, grasped: bool) -> int:
    """Stage 1 before the (first) grasp; once held, the stage after the grasp stage."""
    grasp_stage = next((i + 1 for i, g in enumerate(program.grasp_keypoints) if g >= 0), 1)
    return min(grasp_stage + 1, program.num_stages) if grasped else grasp_stage


def source_segments(
    env: Any, demo: Any, labels: np.ndarray, program: Any, key: Sequence[dict], scene_seed: int,
    grasp_signal: str | None = None, debounce_steps: int = 5,
) -> list[SourceSegment]:
    """The replannable segments of one source demo in the new scene ``env.reset(scene_seed)`` (module doc).

    ``demo`` is a :class:`hybridgen.dataset.hdf5.SourceDemo`; ``labels`` its D/R labels;
    ``key`` the keypoint key (``bundled_keypoints(family)``). Segments whose start cannot be
    reached by the arm in the new scene are returned too, with a ``note``.
    """
    from ..segmentation.boundaries import subtask_segments

    task = env.task
    sig_name = grasp_signal or next((s.term_signal for s in task.subtasks if s.term_signal), None)
    grasp = debounce(demo.signals[sig_name], debounce_steps) if sig_name in demo.signals else np.zeros(len(demo), bool)
    clean = dataclasses.replace(demo, signals={**demo.signals, **({sig_name: grasp.astype(np.asarray(demo.signals[sig_name]).dtype)} if sig_name in demo.signals else {})})
    subtasks = subtask_segments(clean, task)
    env.reset(scene_seed)
    m, d = env.mj_model, env.mj_data
    mujoco.mj_forward(m, d)
    reset_qpos = d.qpos.copy()
    home = env.eef_pose()
    obj_of_kp = {int(k["index"]): k["object"] for k in key}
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
                    for j, v in zip(FINGER_JOINTS, fingers):
                        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]] = v
                mujoco.mj_kinematics(m, d)
        held_bodies, held_idx = [], []
        if held:
            rel = G.pose_inv(demo.eef_pose[a]) @ demo.object_poses[held_obj][a]  # object in the grip site
            mujoco.mj_kinematics(m, d)
            _set_free_joint(m, d, resolve_body(env, held_obj), env.eef_pose() @ rel)
            held_bodies = [held_obj]
            held_idx = sorted(i for i, o in obj_of_kp.items() if o == held_obj)
        mujoco.mj_forward(m, d)
        stage = _held_stage(program, held)
        out.append(SourceSegment(
            name=f"{demo.name}:s{k}:R[{a}:{b})", demo=demo.name, subtask=k, run=(a, b), scene_seed=scene_seed,
            start=start, goal=goal, gripper=float(np.asarray(demo.gripper_action[a]).ravel()[0]), stage=stage,
            held_bodies=held_bodies, held_indices=held_idx, keypoints=world_keypoints(env, key),
            path_constraints=list(program.stages[stage - 1].paths), qpos=d.qpos.copy(), note=note,
        ))
    d.qpos[:] = reset_qpos
    mujoco.mj_forward(m, d)
    return out


def load_source_segments(
    env: Any, path: str, num_demos: int | None = None, scene_seed: int = 0, family: str | None = None,
) -> list[SourceSegment]:
    """Segments of the first ``num_demos`` demos of an analysed source file, demo i in scene ``scene_seed + i``."""
    from ..constraints.bundled import bundled_keypoints
    from ..constraints.store import load_stored_program
    from ..dataset.hdf5 import load_sources
    from ..errors import PlanningError
    from ..segmentation.labels import read_pose_labels

    program = load_stored_program(path)
    if program is None:
        raise PlanningError(f"{path}: no stored constraint program (run `hybridgen analyze` first)")
    labels = read_pose_labels(path)
    key = bundled_keypoints(family or env.task.family)
    demos = load_sources(path)[:num_demos]
    out = []
    for i, demo in enumerate(demos):
        if labels.get(demo.name) is None:
            raise PlanningError(f"{path}: {demo.name} has no pose labels (run `hybridgen analyze` first)")
        out.extend(source_segments(env, demo, labels[demo.name], program, key, scene_seed + i))
    return out


__all__ = ["SourceSegment", "debounce", "load_source_segments", "replannable_runs", "source_segments", "EE_SITE"]
