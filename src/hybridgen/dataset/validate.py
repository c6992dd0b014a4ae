"""Check a file against the dataset contract (see :mod:`hybridgen.dataset.hdf5`) and summarise it.

Two levels, because files come from elsewhere (robomimic's releases, MimicGen, teleoperation,
robosuite 1.2-1.4): what robomimic itself requires (``data``, ``env_args``, per demo
``num_samples`` and ``actions``) is an error when missing, as is anything present but malformed;
what only some commands need (``states``, ``rewards``/``dones``, ``obs``, ``datagen_info``) is
reported per command, so a user learns which command needs which key and what adds it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from ..errors import DatasetError, TaskError
from ..tasks import get_task
from .hdf5 import REQUIRED_DATAGEN_KEYS, REQUIRED_OBS_KEYS, _attr_str, demo_names, open_dataset

_OBS_DIMS = {"robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2}
_DATAGEN = tuple(f"datagen_info/{k}" for k in REQUIRED_DATAGEN_KEYS)
_OBS = tuple(f"obs/{k}" for k in REQUIRED_OBS_KEYS)
# robomimic reads these when present (``rewards``/``dones`` are optional dataset keys there)
OPTIONAL_KEYS = ("states", "rewards", "dones", "obs", "model_file")
# what each command reads from every demo, beyond robomimic's required keys
COMMAND_NEEDS: dict[str, tuple[str, ...]] = {
    "prepare": ("states",),
    "replay": ("states",),
    "generate": ("states", *_DATAGEN),
    "analyze": ("states", *_DATAGEN),
    "train": ("rewards", "dones", *_OBS),
}
_ADDED_BY_PREPARE = "`hybridgen prepare` adds the per-step record: datagen_info, obs, rewards, dones"


def robosuite_version(f: h5py.File) -> str | None:
    """The robosuite a file was recorded with: ``env_args['env_version']`` or robosuite's ``repository_version``."""
    data = f.get("data")
    if data is None:
        return None
    try:
        version = json.loads(_attr_str(data.attrs.get("env_args", "{}"))).get("env_version")
    except (json.JSONDecodeError, AttributeError):
        version = None
    version = version or data.attrs.get("repository_version")
    return _attr_str(version) if version else None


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
    robosuite: str | None = None
    missing: dict[str, int] = field(default_factory=dict)  # optional key -> demos without it
    needs: dict[str, list[str]] = field(default_factory=dict)  # command -> keys some demo lacks ([]: ready)

    def text(self) -> str:
        lens = np.array(self.lengths) if self.lengths else np.zeros(1)
        lines = [
            f"{self.path}: valid robomimic dataset ({self.env_name})",
            f"  demos: {self.num_demos}   steps: {int(lens.sum())}   length min/mean/max: "
            f"{int(lens.min())}/{lens.mean():.1f}/{int(lens.max())}",
            f"  successful (final reward 1): {self.successes}/{self.num_demos}",
            f"  obs: {', '.join(self.obs_keys) or '(none)'}",
            f"  datagen_info: {', '.join(self.datagen_keys) or '(none)'}",
            f"  masks: {', '.join(f'{k}={v}' for k, v in self.masks.items()) or '(none)'}",
        ]
        if self.labels:
            total = sum(self.labels.values())
            share = ", ".join(f"{k}={v} ({100 * v / total:.0f}%)" for k, v in sorted(self.labels.items()))
            lines.append(f"  pose labels: {share}")
        lines.append(f"  robosuite: {self.robosuite or 'unknown (no env_args env_version / repository_version)'}")
        if self.missing:
            lines.append("  robomimic optional keys missing (reported, not errors): "
                         + ", ".join(f"{k} ({n} demos)" for k, n in self.missing.items()))
        lines += [f"  {line}" for line in self.command_lines()]
        return "\n".join(lines)

    def command_lines(self) -> list[str]:
        """Which commands the file is ready for; for each other one, the keys it needs and what adds them."""
        ready = [cmd for cmd, keys in self.needs.items() if not keys]
        out = [f"ready for: {', '.join(ready) or '(no command)'}"]
        for cmd, keys in self.needs.items():
            if keys:
                hint = "" if cmd in ("prepare", "replay") else f"; {_ADDED_BY_PREPARE}"
                out.append(f"hybridgen {cmd} needs {_short(keys)}{hint}")
        return out


def _short(keys: list[str]) -> str:
    """Keys as a list, a group named once where every key of it is missing (``datagen_info``)."""
    out: list[str] = []
    for key in keys:
        group = next((g for g in (_DATAGEN, _OBS) if key in g and all(k in keys for k in g)), None)
        name = key if group is None else key.split("/")[0]
        if name not in out:
            out.append(name)
    return ", ".join(out)


def _fail(path, where: str, problem: str) -> None:
    raise DatasetError(f"{path}: {where}: {problem}")


def validate(path: str | os.PathLike, require_datagen: bool = True) -> Summary:
    """Raise :class:`DatasetError` naming demo, key and problem; else return a summary.

    ``require_datagen`` checks the whole contract of a file this tool writes (``datagen_info``
    and the low-dim ``obs``); without it only robomimic's required keys are, and the rest is
    reported per command in the summary. Missing ``rewards``/``dones`` are never errors.
    """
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
        missing: dict[str, int] = {}
        lacking: set[str] = set()
        for name in names:
            d = _check_demo(path, name, data[name], require_datagen)
            lengths.append(d.n)
            successes += d.ok
            total += d.n
            obs_keys |= d.obs
            dg_keys |= d.datagen
            lacking |= d.lacking
            for k in d.missing:
                missing[k] = missing.get(k, 0) + 1
            for k, v in d.labels.items():
                labels[k] = labels.get(k, 0) + v
        if "total" not in data.attrs:
            _fail(path, "data", "missing attribute 'total'")
        if int(data.attrs["total"]) != total:
            _fail(path, "data.attrs['total']", f"is {int(data.attrs['total'])} but the demos hold {total} samples")
        masks = _check_masks(path, f, set(names))
        version = robosuite_version(f)
    needs = {cmd: [k for k in keys if k in lacking] for cmd, keys in COMMAND_NEEDS.items()}
    return Summary(str(path), env_name, len(names), lengths, successes, sorted(obs_keys), sorted(dg_keys), masks, labels,
                   version, {k: missing[k] for k in OPTIONAL_KEYS if k in missing}, needs)


def inspect(path: str | os.PathLike) -> Summary:
    """What ``hybridgen inspect`` shows: robomimic's requirements checked, every command's needs reported."""
    return validate(path, require_datagen=False)


def require(path: str | os.PathLike, command: str) -> Summary:
    """The file's summary, or DatasetError naming the first key ``command`` needs that a demo lacks."""
    if command not in COMMAND_NEEDS:
        raise DatasetError(f"unknown command {command!r}; expected one of {sorted(COMMAND_NEEDS)}")
    summary = inspect(path)
    keys = summary.needs[command]
    if keys:
        with open_dataset(path) as f:
            demo = next(n for n in demo_names(f) if keys[0] not in f["data"][n])
        hint = "" if command in ("prepare", "replay") else f" ({_ADDED_BY_PREPARE})"
        raise DatasetError(f"{path}: data/{demo}/{keys[0]}: missing; `hybridgen {command}` needs it{hint}")
    return summary


def check_input(path: str | os.PathLike, command: str, task: str | None = None) -> Summary:
    """The one check every command runs on an input file before using it.

    robomimic's contract (a readable file, ``actions`` in every demo, finite values...), the keys
    ``command`` reads, and with ``task`` that the file was recorded for the same task family and
    holds the poses of that task's objects. Raises :class:`DatasetError` naming file, key and value.
    """
    summary = require(path, command) if command in COMMAND_NEEDS else inspect(path)
    if task is not None:
        _check_task(path, task, command)
    return summary


def _check_task(path, task: str, command: str) -> None:
    try:
        spec = get_task(task)
    except TaskError as exc:
        raise DatasetError(f"--task {task!r}: {exc}") from None
    with open_dataset(path) as f:
        data = f["data"]
        env_args = json.loads(_attr_str(data.attrs["env_args"]))
        recorded = env_args.get("hybridgen_task")
        if recorded is not None:
            try:
                family = get_task(str(recorded)).family
            except TaskError:
                family = None
            if family != spec.family:
                _fail(path, "data.attrs['env_args']['hybridgen_task']",
                      f"is {recorded!r}; `hybridgen {command} --task {task}` expects a {spec.family} file")
        elif spec.env_name != "HybridTable" and env_args.get("env_name") != spec.env_name \
                and not str(env_args.get("env_name", "")).lower().startswith(spec.family.replace("_", "")):
            _fail(path, "data.attrs['env_args']['env_name']",
                  f"is {env_args.get('env_name')!r}; `hybridgen {command} --task {task}` expects {spec.env_name!r}")
        for name in demo_names(f):
            poses = data[name].get("datagen_info/object_poses")
            if poses is None:
                continue
            lacking = [o for o in spec.object_names if o not in poses]
            if lacking:
                _fail(path, f"data/{name}/datagen_info/object_poses",
                      f"holds {sorted(poses.keys())}; task {task} needs {', '.join(spec.object_names)} "
                      f"(missing {', '.join(lacking)})")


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


@dataclass
class _Demo:
    n: int
    ok: bool
    obs: set[str]
    datagen: set[str]
    labels: dict[str, int]
    missing: list[str]  # robomimic-optional keys this demo lacks
    lacking: set[str]  # command keys (COMMAND_NEEDS) this demo lacks


def _check_demo(path, name: str, g: h5py.Group, require_datagen: bool) -> _Demo:
    where = f"data/{name}"
    for attr in ("num_samples", "model_file") if require_datagen else ("num_samples",):
        if attr not in g.attrs:
            _fail(path, where, f"missing attribute '{attr}'")
    n = int(g.attrs["num_samples"])
    if n <= 0:
        _fail(path, where, f"num_samples is {n}; expected > 0")
    if "actions" not in g:
        _fail(path, f"{where}/actions", "missing dataset")
    for key in ("actions", "states", "rewards", "dones"):
        if key in g and g[key].shape[0] != n:
            _fail(path, f"{where}/{key}", f"has {g[key].shape[0]} rows; num_samples is {n}")
    if g["actions"].ndim != 2 or g["actions"].shape[1] != 7:
        _fail(path, f"{where}/actions", f"shape {g['actions'].shape}; expected ({n}, 7)")
    actions = g["actions"][()]
    bad = np.argwhere(~np.isfinite(actions))
    if len(bad):
        step, dim = (int(x) for x in bad[0])
        _fail(path, f"{where}/actions", f"step {step} dimension {dim} is {actions[step, dim]}; expected finite values "
                                        f"({len(bad)} non-finite entries)")
    missing = [k for k in OPTIONAL_KEYS if (k not in g.attrs if k == "model_file" else k not in g)]
    obs = _check_obs(path, where, g, n, require_datagen)
    dg_keys, labels = _check_datagen(path, where, g, n, require_datagen)
    lacking = {k for keys in COMMAND_NEEDS.values() for k in keys if k not in g}
    ok = any(k in g and g[k][-1] > 0 for k in ("rewards", "dones"))
    return _Demo(n, ok, obs, dg_keys, labels, missing, lacking)


def _check_obs(path, where: str, g: h5py.Group, n: int, required: bool) -> set[str]:
    if "obs" not in g:
        if required:
            _fail(path, f"{where}/obs", "missing group (run `hybridgen prepare` to add the per-step record)")
        return set()
    for key in REQUIRED_OBS_KEYS:
        if key not in g["obs"]:
            if required:
                _fail(path, f"{where}/obs/{key}", "missing dataset (run `hybridgen prepare` to add the per-step record)")
            continue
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
    return set(g["obs"].keys())


def _check_datagen(path, where: str, g: h5py.Group, n: int, required: bool):
    if "datagen_info" not in g:
        if required:
            _fail(path, f"{where}/datagen_info", "missing group (run `hybridgen prepare` to add the per-step record)")
        return set(), {}
    dg = g["datagen_info"]
    for key in REQUIRED_DATAGEN_KEYS:
        if key not in dg and required:
            _fail(path, f"{where}/datagen_info/{key}", "missing")
    for key in ("eef_pose", "target_pose"):
        if key in dg and dg[key].shape != (n, 4, 4):
            _fail(path, f"{where}/datagen_info/{key}", f"shape {dg[key].shape}; expected ({n}, 4, 4)")
    if "gripper_action" in dg and dg["gripper_action"].shape[0] != n:
        _fail(path, f"{where}/datagen_info/gripper_action", f"shape {dg['gripper_action'].shape}; expected ({n}, 1)")
    for obj in dg.get("object_poses", {}):
        if dg["object_poses"][obj].shape != (n, 4, 4):
            _fail(path, f"{where}/datagen_info/object_poses/{obj}", f"shape {dg['object_poses'][obj].shape}; expected ({n}, 4, 4)")
    for sig in dg.get("subtask_term_signals", {}):
        if dg["subtask_term_signals"][sig].shape not in ((n,), (n, 1)):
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
