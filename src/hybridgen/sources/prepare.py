"""Add the per-step record to an outside robomimic dataset by replaying its stored states.

Users bring robomimic's Square PH or MimicGen's source files: we restore every stored
state, read poses and signals off the simulator, and derive the commanded target pose
from the stored delta action, so the file can feed generation.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..dataset.hdf5 import DatasetWriter, _attr_str, demo_names, open_dataset
from ..dataset.record import Episode
from ..errors import DatasetError
from ..sim import upgrade_controller_config
from ..sim.interface import Simulator
from ..sim.state import SimState


def convert_env_args(env_args: dict) -> dict:
    """robosuite-1.4 controller configs (a bare ``OSC_POSE`` dict) become 1.5 composite ones."""
    kwargs = dict(env_args.get("env_kwargs", {}))
    if "controller_configs" in kwargs:
        kwargs["controller_configs"] = upgrade_controller_config(kwargs["controller_configs"])
    out = dict(env_args)
    out["env_kwargs"] = kwargs
    return out


def _episode_from_states(env: Simulator, states: np.ndarray, actions: np.ndarray, model_xml: str) -> Episode:
    ep = Episode(model_xml=model_xml)
    for t, (flat, action) in enumerate(zip(states, actions)):
        env.set_state(SimState(flat=flat, model_xml=model_xml))
        eef = env.eef_pose()
        ep.states.append(np.asarray(flat))
        ep.actions.append(np.asarray(action, dtype=float))
        ep.eef_pose.append(eef)
        ep.target_pose.append(env.action_to_target(action, eef))
        ep.gripper_action.append(float(action[-1]))
        for name, pose in env.object_poses().items():
            ep.object_poses.setdefault(name, []).append(pose)
        for sig, val in env.term_signals().items():
            ep.signals.setdefault(sig, []).append(val)
        for k, v in env.low_dim_obs().items():
            ep.obs.setdefault(k, []).append(v)
        ep.rewards.append(float(env.is_success()))
    ep.success = bool(ep.rewards and ep.rewards[-1] > 0) or any(r > 0 for r in ep.rewards)
    return ep


def prepare(src: str | os.PathLike, out: str | os.PathLike, env: Simulator) -> int:
    """Write ``out`` with every demo of ``src`` plus its datagen info; returns demos written."""
    if os.path.exists(out):
        raise DatasetError(f"{out} already exists; choose another --out")
    with open_dataset(src) as f:
        if "data" not in f:
            raise DatasetError(f"{src}: no 'data' group (not a robomimic dataset)")
        try:
            env_args = json.loads(_attr_str(f["data"].attrs["env_args"]))
        except KeyError:
            raise DatasetError(f"{src}: data has no 'env_args' attribute") from None
        writer = DatasetWriter(out, {**convert_env_args(env_args), "hybridgen_task": env.task.name})
        for name in demo_names(f):
            g = f["data"][name]
            for key in ("states", "actions"):
                if key not in g:
                    raise DatasetError(f"{src}: data/{name}/{key} is missing")
            xml = _attr_str(g.attrs.get("model_file", "")) or env.model_xml()
            try:
                ep = _episode_from_states(env, g["states"][()], g["actions"][()], xml)
            except Exception as exc:  # noqa: BLE001 - name the demo whatever went wrong
                raise DatasetError(f"{src}: data/{name}: cannot replay its states ({exc})") from exc
            ep.attrs["source_demo"] = name
            writer.add(ep)
        writer.close()
        return writer.total
