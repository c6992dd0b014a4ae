"""Shared by the task tests: pose objects by hand, let them settle, collect one demo and replay it."""

from __future__ import annotations

import h5py
import numpy as np

from hybridgen.cli import main
from hybridgen.sim import SimState, make_env


def set_free(env, name: str, pos, yaw: float = 0.0) -> None:
    """Put object ``name`` (free joint) at ``pos`` turned ``yaw`` about z, at rest."""
    joint = env._free_joint(name)
    env.sim.data.set_joint_qpos(joint, np.concatenate([pos, [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]]))
    env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.sim.forward()


def set_joint(env, obj: str, joint: str, value: float) -> None:
    """Set one internal joint of a procedural object (drawer slide, lid hinge), at rest."""
    full = env.env.objects[obj].joint_name(joint)
    env.sim.data.set_joint_qpos(full, value)
    env.sim.data.set_joint_qvel(full, 0.0)
    env.sim.forward()


def settle(env, n: int = 15) -> None:
    for _ in range(n):
        env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))


def collect_demo(task: str, out) -> tuple[np.ndarray, np.ndarray, str, dict[str, np.ndarray]]:
    """One demo through the CLI: (states, actions, model XML, term signals)."""
    assert main(["collect", "--task", task, "-n", "1", "--out", str(out), "--seed", "0"]) == 0
    with h5py.File(out) as f:
        g = f["data/demo_0"]
        sig = g["datagen_info/subtask_term_signals"]
        return g["states"][()], g["actions"][()], str(g.attrs["model_file"]), {k: sig[k][()] for k in sig}


def replays_to_success(task: str, states: np.ndarray, actions: np.ndarray, xml: str) -> bool:
    """Actions from the stored first state reach success at some step and end successful."""
    env = make_env(task)
    try:
        env.set_state(SimState(flat=states[0], model_xml=xml))
        ok = False
        for a in actions:
            env.step(a)
            ok |= env.is_success()
        return ok and env.is_success()
    finally:
        env.close()
