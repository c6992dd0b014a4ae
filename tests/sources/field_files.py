"""Files from the field, written by the tests: robosuite-1.4 raw demos and MimicGen outputs.

Built from demos collected here, then rewritten the way the older tools write them: robosuite
1.4's model XML (``mounts/`` asset paths, ``gripper0_`` / ``mount0_`` names, no
``robot0_right_center`` site, no mocap targets, another machine's install path), a bare 1.4
``OSC_POSE`` controller config and ``repository_version``; MimicGen's generated layout with its
own datagen info (targets from the actions, MimicGen's formula) and no rewards / dones / masks.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

from hybridgen import geometry as G

OTHER_INSTALL = "/home/someone/miniconda3/envs/mimicgen/lib/python3.8/site-packages/robosuite"
OSC_POSE_14 = {
    "type": "OSC_POSE", "input_max": 1, "input_min": -1, "output_max": [0.05] * 3 + [0.5] * 3,
    "output_min": [-0.05] * 3 + [-0.5] * 3, "kp": 150, "damping_ratio": 1, "impedance_mode": "fixed",
    "kp_limits": [0, 300], "damping_ratio_limits": [0, 10], "position_limits": None, "orientation_limits": None,
    "uncouple_pos_ori": True, "control_delta": True, "interpolation": None, "ramp_ratio": 0.2,
}
_REMOVED_IN_14 = ("robot0_right_center", "left_eef_target", "right_eef_target")


def xml_14(xml: str) -> str:
    """A robosuite 1.5.2 model XML as robosuite 1.4.1 would have written the same scene."""
    root = ET.fromstring(xml)
    for elem in root.iter():
        for key, value in list(elem.attrib.items()):
            if key == "file":
                tail = value.replace("\\", "/").split("/robosuite/", )[-1].replace("models/assets/bases/", "models/assets/mounts/")
                elem.set(key, f"{OTHER_INSTALL}/{tail}")
            else:
                elem.set(key, re.sub(r"^fixed_mount0_", "mount0_", re.sub(r"^gripper0_right_", "gripper0_", value)))
    parents = {c: p for p in root.iter() for c in p}
    for elem in [e for e in root.iter() if e.get("name") in _REMOVED_IN_14]:
        parents[elem].remove(elem)
    return ET.tostring(root, encoding="unicode")


def env_args_14(env_name: str = "NutAssemblySquare") -> dict:
    return {"env_name": env_name, "env_version": "1.4.1", "type": 1,
            "env_kwargs": {"robots": ["Panda"], "controller_configs": OSC_POSE_14, "has_renderer": False,
                           "has_offscreen_renderer": False, "use_camera_obs": False, "control_freq": 20,
                           "reward_shaping": False, "ignore_done": True}}


def write_raw_14(ours: Path, out: Path, xml=xml_14, env_name: str = "NutAssemblySquare") -> Path:
    """robomimic's raw layout from robosuite 1.4: states, actions, rewards, dones, model_file; no obs."""
    with h5py.File(ours, "r") as src, h5py.File(out, "w") as dst:
        data = dst.create_group("data")
        data.attrs["env_args"] = json.dumps(env_args_14(env_name))
        data.attrs["repository_version"] = "1.4.1"
        total = 0
        for name in src["data"]:
            g, h = src["data"][name], data.create_group(name)
            for key in ("states", "actions", "rewards", "dones"):
                h.create_dataset(key, data=g[key][()])
            h.attrs["model_file"] = xml(str(g.attrs["model_file"]))
            h.attrs["num_samples"] = len(g["actions"])
            total += len(g["actions"])
        data.attrs["total"] = total
    return out


def mimicgen_target(eef: np.ndarray, action: np.ndarray, max_dpos: float = 0.05, max_drot: float = 0.5) -> np.ndarray:
    """MimicGen's ``action_to_target_pose``: world-frame delta from the current eef pose."""
    pos = eef[:3, 3] + action[:3] * max_dpos
    return G.make_pose(pos, G.axisangle_to_mat(action[3:6] * max_drot) @ eef[:3, :3])


def write_mimicgen_generated(ours: Path, out: Path, env_name: str = "Square_D0") -> Path:
    """MimicGen's generated layout: actions, states, obs, datagen_info, src_demo_inds/labels; no rewards/dones."""
    with h5py.File(ours, "r") as src, h5py.File(out, "w") as dst:
        data = dst.create_group("data")
        data.attrs["env_args"] = json.dumps(env_args_14(env_name), indent=4)
        total = 0
        for i, name in enumerate(src["data"]):
            g, h = src["data"][name], data.create_group(name)
            actions, eef = g["actions"][()], g["datagen_info/eef_pose"][()]
            h.create_dataset("actions", data=actions)
            h.create_dataset("states", data=g["states"][()])
            for key in g["obs"]:
                h.create_dataset(f"obs/{key}", data=g["obs"][key][()], compression="gzip")
            dg = g["datagen_info"]
            h.create_dataset("datagen_info/eef_pose", data=eef)
            for obj in dg["object_poses"]:
                h.create_dataset(f"datagen_info/object_poses/{obj}", data=dg["object_poses"][obj][()])
            for sig in dg["subtask_term_signals"]:
                h.create_dataset(f"datagen_info/subtask_term_signals/{sig}", data=dg["subtask_term_signals"][sig][()].astype(int))
            h.create_dataset("datagen_info/target_pose", data=np.stack([mimicgen_target(e, a) for e, a in zip(eef, actions)]))
            h.create_dataset("datagen_info/gripper_action", data=actions[:, 6:7])
            h["datagen_info"].attrs["env_interface_name"] = "MG_Square"
            h["datagen_info"].attrs["env_interface_type"] = "robosuite"
            h.create_dataset("src_demo_inds", data=np.array([i, i]))
            h.create_dataset("src_demo_labels", data=np.full((len(actions), 1), i))
            h.attrs["model_file"] = xml_14(str(g.attrs["model_file"]))
            h.attrs["num_samples"] = len(actions)
            total += len(actions)
        data.attrs["total"] = total
    return out
