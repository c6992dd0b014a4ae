"""Add the per-step record to an outside robomimic dataset by replaying its stored states.

Users bring robomimic's Square PH, MimicGen's source or generated files, or their own
teleoperation, often recorded with robosuite 1.2-1.4: we restore every stored state, read poses
and signals off the simulator, and derive the commanded target pose from the stored delta
action, so the file can feed generation. Stored models that robosuite 1.5 cannot load are mapped
or rebuilt by the simulator layer; the report says which, and how many demos reach success.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from ..dataset.hdf5 import DatasetWriter, _attr_str, demo_names, open_dataset
from ..dataset.record import Episode
from ..dataset.validate import robosuite_version
from ..errors import DatasetError, HybridGenError, SourceError
from ..sim import upgrade_controller_config
from ..sim.interface import Simulator
from ..sim.legacy import model_origin, upgrade_model_xml
from ..sim.state import SimState
from ..tasks import all_tasks

# MimicGen's env names (robosuite 1.4 registrations) and robomimic's, as our task variants
_MIMICGEN_FAMILIES = {
    "Square": "square", "Threading": "threading", "Coffee": "coffee", "ThreePieceAssembly": "three_piece_assembly",
    "NutAssembly": "nut_assembly", "HammerCleanup": "hammer_cleanup", "MugCleanup": "mug_cleanup",
    "CoffeePreparation": "coffee_preparation",
}
_ROBOMIMIC_TASKS = {"NutAssemblySquare": "square_d0"}


def convert_env_args(env_args: dict) -> dict:
    """robosuite-1.4 controller configs (a bare ``OSC_POSE`` dict) become 1.5 composite ones."""
    kwargs = dict(env_args.get("env_kwargs", {}))
    if "controller_configs" in kwargs:
        kwargs["controller_configs"] = upgrade_controller_config(kwargs["controller_configs"])
    out = dict(env_args)
    out["env_kwargs"] = kwargs
    return out


def task_for(env_args: dict) -> str | None:
    """The task variant a file was recorded in: ours, MimicGen's ``Square_D1``..., robomimic's Square."""
    if env_args.get("hybridgen_task"):
        return str(env_args["hybridgen_task"])
    name = str(env_args.get("env_name", ""))
    if name in _ROBOMIMIC_TASKS:
        return _ROBOMIMIC_TASKS[name]
    family, _, variant = name.rpartition("_")
    task = f"{_MIMICGEN_FAMILIES.get(family, '?')}_{variant.lower()}"
    return task if task in {t.name for t in all_tasks()} else None


@dataclass
class PrepareReport:
    """What ``prepare`` wrote and how each demo's scene was loaded."""

    path: str
    robosuite: str | None  # version the source was recorded with, where the file says
    origins: dict[str, str] = field(default_factory=dict)  # demo -> stored / mapped / rebuilt / current
    success: dict[str, bool] = field(default_factory=dict)  # demo -> a restored state solves the task
    changes: tuple[str, ...] = ()  # robosuite 1.4 -> 1.5 mappings applied to stored models

    @property
    def demos(self) -> int:
        return len(self.origins)

    @property
    def successes(self) -> int:
        return sum(self.success.values())

    def text(self) -> str:
        counts = {o: list(self.origins.values()).count(o) for o in ("stored", "mapped", "rebuilt", "current")}
        how = ", ".join(f"{k} {v}" for k, v in counts.items() if v)
        lines = [f"prepared {self.demos} demos with their per-step record -> {self.path}",
                 f"  recorded with robosuite {self.robosuite or 'unknown'}; models: {how or '-'}"]
        if self.changes:
            lines.append(f"  mapped: {'; '.join(self.changes)}")
        if counts["rebuilt"]:
            lines.append("  rebuilt: the stored model does not load here; scene rebuilt from the current environment "
                         "with the stored fixture poses (state size and objects checked)")
        if counts["current"]:
            lines.append("  current: no model_file; the states were restored in the current environment's scene")
        failed = [d for d, ok in self.success.items() if not ok]
        lines.append(f"  reach success from their stored states: {self.successes}/{self.demos}"
                     + (f" (not: {', '.join(failed)})" if failed else ""))
        return "\n".join(lines)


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


def _demo_arrays(src, name: str, g) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - h5py.Group
    for key in ("states", "actions"):
        if key not in g:
            raise DatasetError(f"{src}: data/{name}/{key}: missing; `hybridgen prepare` replays the stored states and actions")
    states, actions = g["states"][()], g["actions"][()]
    if states.ndim != 2 or len(states) != len(actions):
        raise DatasetError(f"{src}: data/{name}/states: shape {states.shape}; expected ({len(actions)}, n), one row per action")
    return states, actions


def prepare(src: str | os.PathLike, out: str | os.PathLike, env: Simulator) -> PrepareReport:
    """Write ``out`` with every demo of ``src`` plus its datagen info; report how each demo loaded."""
    if os.path.exists(out):
        raise DatasetError(f"{out} already exists; choose another --out")
    with open_dataset(src) as f:
        if "data" not in f:
            raise DatasetError(f"{src}: no 'data' group (not a robomimic dataset)")
        try:
            env_args = json.loads(_attr_str(f["data"].attrs["env_args"]))
        except KeyError:
            raise DatasetError(f"{src}: data has no 'env_args' attribute") from None
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{src}: data.attrs['env_args'] is not JSON ({exc})") from None
        report = PrepareReport(str(out), robosuite_version(f))
        writer = DatasetWriter(out, {**convert_env_args(env_args), "hybridgen_task": env.task.name})
        changes: list[str] = []
        for name in demo_names(f):
            g = f["data"][name]
            states, actions = _demo_arrays(src, name, g)
            stored = _attr_str(g.attrs.get("model_file", ""))
            xml = stored or env.model_xml()
            try:
                ep = _episode_from_states(env, states, actions, xml)
            except HybridGenError as exc:
                raise SourceError(f"{src}: data/{name}: cannot restore its states ({exc})") from exc
            except Exception as exc:  # noqa: BLE001 - name the demo whatever went wrong
                raise SourceError(f"{src}: data/{name}: cannot replay its states ({exc})") from exc
            report.origins[name] = model_origin(stored, env.model_xml()) if stored else "current"
            if report.origins[name] == "mapped":
                changes += [c for c in upgrade_model_xml(stored).changes if c not in changes]
            ep.model_xml = env.model_xml()  # what loads here: the stored model, or its mapped / rebuilt scene
            ep.attrs["source_demo"] = name
            if report.origins[name] in ("mapped", "rebuilt"):
                ep.attrs["source_model"] = report.origins[name]
            report.success[name] = ep.success
            writer.add(ep)
        writer.close()
    report.changes = tuple(changes)
    return report
