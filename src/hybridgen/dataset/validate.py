"""Check a file against the dataset contract (see :mod:`hybridgen.dataset.hdf5`) and summarise it."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from ..errors import DatasetError
from .hdf5 import REQUIRED_DATAGEN_KEYS, REQUIRED_DEMO_KEYS, REQUIRED_OBS_KEYS, _attr_str, demo_names, open_dataset

_OBS_DIMS = {"robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2}


@dataclass
class Summary:
    path: str
    env_name: str
    num_demos: int
    lengths: list[int]
    successes: int
    obs_keys: list[str]
    datagen_keys: list[str]
    masks: dict[str, int]
    labels: dict[str, int] = field(default_factory=dict)

    def text(self) -> str:
        lens = np.array(self.lengths) if self.lengths else np.zeros(1)
        lines = [
            f"{self.path}: valid robomimic dataset ({self.env_name})",
            f"  demos: {self.num_demos}   steps: {int(lens.sum())}   length min/mean/max: "
            f"{int(lens.min())}/{lens.mean():.1f}/{int(lens.max())}",
            f"  successful (final reward 1): {self.successes}/{self.num_demos}",
            f"  obs: {', '.join(self.obs_keys)}",
            f"  datagen_info: {', '.join(self.datagen_keys) or '(none)'}",
            f"  masks: {', '.join(f'{k}={v}' for k, v in self.masks.items()) or '(none)'}",
        ]
        if self.labels:
            total = sum(self.labels.values())
            share = ", ".join(f"{k}={v} ({100 * v / total:.0f}%)" for k, v in sorted(self.labels.items()))
            lines.append(f"  pose labels: {share}")
        return "\n".join(lines)


def _fail(path, where: str, problem: str) -> None:
    raise DatasetError(f"{path}: {where}: {problem}")


def validate(path: str | os.PathLike, require_datagen: bool = True) -> Summary:
    """Raise :class:`DatasetError` naming demo, key and problem; else return a summary."""
    with open_dataset(path) as f:
        if "data" not in f:
            _fail(path, "/", "missing group 'data'")
        data = f["data"]
        env_name = _check_env_args(path, data)
        names = demo_names(f)
        lengths, successes, total = [], 0, 0
        labels: dict[str, int] = {}
        obs_keys: set[str] = set()
        dg_keys: set[str] = set()
        for name in names:
            n, ok, obs, dgk, lab = _check_demo(path, name, data[name], require_datagen)
            lengths.append(n)
            successes += ok
            total += n
            obs_keys |= obs
            dg_keys |= dgk
            for k, v in lab.items():
                labels[k] = labels.get(k, 0) + v
        if "total" not in data.attrs:
            _fail(path, "data", "missing attribute 'total'")
        if int(data.attrs["total"]) != total:
            _fail(path, "data.attrs['total']", f"is {int(data.attrs['total'])} but the demos hold {total} samples")
        masks = _check_masks(path, f, set(names))
    return Summary(str(path), env_name, len(names), lengths, successes, sorted(obs_keys), sorted(dg_keys), masks, labels)


def _check_env_args(path, data: h5py.Group) -> str:
    if "env_args" not in data.attrs:
        _fail(path, "data", "missing attribute 'env_args'")
    try:
        env_args = json.loads(_attr_str(data.attrs["env_args"]))
    except json.JSONDecodeError as exc:
        _fail(path, "data.attrs['env_args']", f"is not JSON ({exc})")
    for key in ("env_name", "env_kwargs", "type"):
        if key not in env_args:
            _fail(path, "data.attrs['env_args']", f"missing key '{key}'")
    return str(env_args["env_name"])


def _check_demo(path, name: str, g: h5py.Group, require_datagen: bool):
    where = f"data/{name}"
    for attr in ("num_samples", "model_file"):
        if attr not in g.attrs:
            _fail(path, where, f"missing attribute '{attr}'")
    n = int(g.attrs["num_samples"])
    if n <= 0:
        _fail(path, where, f"num_samples is {n}; expected > 0")
    for key in REQUIRED_DEMO_KEYS:
        if key not in g:
            _fail(path, f"{where}/{key}", "missing dataset")
        if g[key].shape[0] != n:
            _fail(path, f"{where}/{key}", f"has {g[key].shape[0]} rows; num_samples is {n}")
    if g["actions"].ndim != 2 or g["actions"].shape[1] != 7:
        _fail(path, f"{where}/actions", f"shape {g['actions'].shape}; expected ({n}, 7)")
    if not np.all(np.isfinite(g["actions"][()])):
        _fail(path, f"{where}/actions", "contains NaN or inf")
    if "obs" not in g:
        _fail(path, f"{where}/obs", "missing group")
    for key in REQUIRED_OBS_KEYS:
        if key not in g["obs"]:
            _fail(path, f"{where}/obs/{key}", "missing dataset")
        ds = g["obs"][key]
        if ds.shape[0] != n:
            _fail(path, f"{where}/obs/{key}", f"has {ds.shape[0]} rows; num_samples is {n}")
        if key in _OBS_DIMS and ds.shape[1:] != (_OBS_DIMS[key],):
            _fail(path, f"{where}/obs/{key}", f"shape {ds.shape}; expected ({n}, {_OBS_DIMS[key]})")
    for key in g["obs"]:
        if key.endswith("_image"):
            ds = g["obs"][key]
            if ds.dtype != np.uint8 or ds.ndim != 4 or ds.shape[0] != n or ds.shape[3] != 3:
                _fail(path, f"{where}/obs/{key}", f"shape {ds.shape} dtype {ds.dtype}; expected ({n}, H, W, 3) uint8")
    dg_keys, labels = _check_datagen(path, where, g, n, require_datagen)
    ok = bool(g["rewards"][-1] > 0 or g["dones"][-1] > 0)
    return n, ok, set(g["obs"].keys()), dg_keys, labels


def _check_datagen(path, where: str, g: h5py.Group, n: int, required: bool):
    if "datagen_info" not in g:
        if required:
            _fail(path, f"{where}/datagen_info", "missing group (run `hybridgen prepare` to add the per-step record)")
        return set(), {}
    dg = g["datagen_info"]
    for key in REQUIRED_DATAGEN_KEYS:
        if key not in dg:
            _fail(path, f"{where}/datagen_info/{key}", "missing")
    for key in ("eef_pose", "target_pose"):
        if dg[key].shape != (n, 4, 4):
            _fail(path, f"{where}/datagen_info/{key}", f"shape {dg[key].shape}; expected ({n}, 4, 4)")
    for obj in dg["object_poses"]:
        if dg["object_poses"][obj].shape != (n, 4, 4):
            _fail(path, f"{where}/datagen_info/object_poses/{obj}", f"shape {dg['object_poses'][obj].shape}; expected ({n}, 4, 4)")
    for sig in dg["subtask_term_signals"]:
        if dg["subtask_term_signals"][sig].shape != (n,):
            _fail(path, f"{where}/datagen_info/subtask_term_signals/{sig}", f"shape {dg['subtask_term_signals'][sig].shape}; expected ({n},)")
    labels: dict[str, int] = {}
    if "pose_labels" in dg:
        lab = dg["pose_labels"][()]
        if lab.shape != (n,):
            _fail(path, f"{where}/datagen_info/pose_labels", f"shape {lab.shape}; expected ({n},)")
        vals, counts = np.unique(lab, return_counts=True)
        for v, c in zip(vals, counts):
            s = v.decode() if isinstance(v, bytes) else str(v)
            if s not in ("D", "R"):
                _fail(path, f"{where}/datagen_info/pose_labels", f"value {s!r}; expected 'D' or 'R'")
            labels[s] = int(c)
    return set(dg.keys()), labels


def _check_masks(path, f: h5py.File, names: set[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    if "mask" not in f:
        return out
    for key in f["mask"]:
        members = [m.decode() if isinstance(m, bytes) else str(m) for m in f["mask"][key][()]]
        for m in members:
            if m not in names:
                _fail(path, f"mask/{key}", f"names {m!r}, which is not a demo in data/")
        out[key] = len(members)
    return out
