"""robomimic HDF5 files: crash-safe incremental writing, reading, and the file contract.

Contract (what :func:`validate` checks)::

    data                      attrs: total (int), env_args (JSON: env_name, env_kwargs, type)
    data/demo_<i>             attrs: num_samples (int), model_file (MJCF XML)
        actions   (T, 7)      states (T, n)    rewards (T,)    dones (T,)   (rewards/dones: optional for
                                                 robomimic; MimicGen's generated files lack them)
        obs/robot0_eef_pos (T, 3)  obs/robot0_eef_quat (T, 4)  obs/robot0_gripper_qpos (T, 2)  obs/object (T, k)
        obs/<camera>_image (T, H, W, 3) uint8           (when images were asked for)
        datagen_info/eef_pose (T, 4, 4)  target_pose (T, 4, 4)  gripper_action (T, 1)
        datagen_info/object_poses/<name> (T, 4, 4)  datagen_info/subtask_term_signals/<sig> (T,)
        datagen_info/pose_labels (T,) S1 'D'/'R'         (after analysis)
        src_demo_inds (k,)                               (generated demos: source demo per subtask)
    mask/train, mask/valid    demo names (bytes)

Writing is journaled: each demo lands first as its own small file in ``<out>.parts/`` (written
to a temporary name and renamed, so it is whole or absent), and is merged into ``<out>``
by building a new copy and renaming it over the old one. A run killed at any moment leaves
``<out>`` valid and the unmerged demos in the journal; reopening merges them.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..errors import DatasetError
from .record import Episode

REQUIRED_DEMO_KEYS = ("actions", "states", "rewards", "dones")
REQUIRED_OBS_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object")
REQUIRED_DATAGEN_KEYS = ("eef_pose", "target_pose", "gripper_action", "object_poses", "subtask_term_signals")
_COMPRESS = {"compression": "lzf"}


def _demo_key(i: int) -> str:
    return f"demo_{i}"


def _demo_index(name: str) -> int:
    return int(name.split("_")[1])


def write_episode(group: h5py.Group, ep: Episode) -> None:
    """Write one episode's arrays and attributes into an (empty) ``demo_i`` group."""
    for path, arr in ep.arrays().items():
        big = arr.ndim >= 2 and arr.size > 256
        group.create_dataset(path, data=arr, **(_COMPRESS if big else {}))
    group.attrs["num_samples"] = len(ep)
    group.attrs["model_file"] = ep.model_xml
    for k, v in ep.attrs.items():
        group.attrs[k] = v


class DatasetWriter:
    """Append successful demos to a robomimic file, one atomic unit at a time.

    ``merge_every`` demos are merged into the main file per rewrite; the interval grows with
    the file (at least a tenth of what is already merged) so the total copying stays linear.
    """

    def __init__(self, path: str | os.PathLike, env_args: dict, merge_every: int = 10, valid_fraction: float = 0.1):
        self.path = Path(path)
        self.parts = Path(str(self.path) + ".parts")
        self.env_args = env_args
        self.merge_every = merge_every
        self.valid_fraction = valid_fraction
        self.parts.mkdir(parents=True, exist_ok=True)
        self._merged = count_demos(self.path) if self.path.exists() else 0
        self._pending = sorted(self.parts.glob("demo_*.h5"), key=lambda p: _demo_index(p.stem))
        self._next = self._merged + len(self._pending)
        if self._pending:
            self.merge()

    @property
    def total(self) -> int:
        return self._next

    def add(self, ep: Episode) -> int:
        """Journal one demo (atomic); returns its index."""
        idx = self._next
        tmp = self.parts / f".tmp_{_demo_key(idx)}.h5"
        with h5py.File(tmp, "w") as f:
            write_episode(f.create_group(_demo_key(idx)), ep)
        os.replace(tmp, self.parts / f"{_demo_key(idx)}.h5")
        self._pending.append(self.parts / f"{_demo_key(idx)}.h5")
        self._next += 1
        if len(self._pending) >= max(self.merge_every, self._merged // 10):
            self.merge()
        return idx

    def merge(self) -> None:
        """Fold journaled demos into a fresh copy of the main file, then rename it into place."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        if self.path.exists():
            shutil.copyfile(self.path, tmp)
        with h5py.File(tmp, "a") as f:
            data = f.require_group("data")
            for part in self._pending:
                with h5py.File(part, "r") as src:
                    name = next(iter(src.keys()))
                    if name in data:
                        del data[name]
                    src.copy(src[name], data, name=name)
            data.attrs["total"] = int(sum(int(data[k].attrs["num_samples"]) for k in data))
            data.attrs["env_args"] = json.dumps(self.env_args)
            _write_masks(f, sorted(data.keys(), key=_demo_index), self.valid_fraction)
        os.replace(tmp, self.path)
        for part in self._pending:
            part.unlink(missing_ok=True)
        self._merged += len(self._pending)
        self._pending = []

    def close(self) -> None:
        """Merge what is left and remove the journal; a file with zero demos is still valid."""
        if self._pending or not self.path.exists():
            self.merge()
        shutil.rmtree(self.parts, ignore_errors=True)


def _write_masks(f: h5py.File, names: list[str], valid_fraction: float) -> None:
    """robomimic filter keys: the last ``valid_fraction`` of demos (at least one) validate."""
    if "mask" in f:
        del f["mask"]
    n_valid = max(1, int(round(len(names) * valid_fraction))) if len(names) > 1 else 0
    train, valid = names[: len(names) - n_valid], names[len(names) - n_valid :]
    mask = f.create_group("mask")
    mask.create_dataset("train", data=np.array(train, dtype="S"))
    mask.create_dataset("valid", data=np.array(valid, dtype="S"))


def write_dataset(path: str | os.PathLike, episodes: list[Episode], env_args: dict) -> None:
    """Write a whole file at once (atomic)."""
    writer = DatasetWriter(path, env_args, merge_every=10**9)
    if writer.total:
        raise DatasetError(f"{path}: refusing to overwrite a file that already holds {writer.total} demos")
    for ep in episodes:
        writer.add(ep)
    writer.close()


def open_dataset(path: str | os.PathLike) -> h5py.File:
    """Open an HDF5 file read-only, or raise DatasetError naming it."""
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc})") from None


def count_demos(path: str | os.PathLike) -> int:
    with open_dataset(path) as f:
        return len(f["data"].keys()) if "data" in f else 0


def demo_names(f: h5py.File) -> list[str]:
    return sorted(f["data"].keys(), key=_demo_index)


@dataclass
class SourceDemo:
    """A source demonstration with its per-step record, as generation consumes it."""

    name: str
    actions: np.ndarray
    states: np.ndarray
    model_xml: str
    eef_pose: np.ndarray
    target_pose: np.ndarray
    gripper_action: np.ndarray
    object_poses: dict[str, np.ndarray]
    signals: dict[str, np.ndarray]
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    @staticmethod
    def from_episode(ep: Episode, name: str) -> "SourceDemo":
        """A generated episode used directly as a source (as if written and read back)."""
        a = ep.arrays()
        dg = "datagen_info/"
        return SourceDemo(
            name=name,
            actions=a["actions"],
            states=a["states"],
            model_xml=ep.model_xml,
            eef_pose=a[dg + "eef_pose"],
            target_pose=a[dg + "target_pose"],
            gripper_action=a[dg + "gripper_action"],
            object_poses={k: a[f"{dg}object_poses/{k}"] for k in ep.object_poses},
            signals={k: a[f"{dg}subtask_term_signals/{k}"] for k in ep.signals},
            extra={k: np.asarray(v) for k, v in ep.extra.items()},
        )


def load_sources(path: str | os.PathLike) -> list[SourceDemo]:
    """Every demo of a file that has the per-step record (``hybridgen prepare`` adds it).

    Our files and MimicGen's (prepared sources and generated datasets) carry the same
    ``datagen_info``; MimicGen's lack ``rewards`` / ``dones``, which generation does not read.
    """
    with open_dataset(path) as f:
        if "data" not in f:
            raise DatasetError(f"{path}: no 'data' group (not a robomimic dataset)")
        out = [_source_demo(path, name, f["data"][name]) for name in demo_names(f)]
    if not out:
        raise DatasetError(f"{path}: holds no demos")
    return out


_SOURCE_HINT = "`hybridgen generate` and `analyze` read it; run `hybridgen prepare` on the file first to add it"


def _source_demo(path, name: str, g: h5py.Group) -> SourceDemo:
    """One demo's arrays as generation reads them, or DatasetError naming the key that is missing."""
    for key in ("actions", "states", "datagen_info", *(f"datagen_info/{k}" for k in REQUIRED_DATAGEN_KEYS)):
        if key not in g:
            raise DatasetError(f"{path}: data/{name}/{key}: missing; {_SOURCE_HINT}")
    dg = g["datagen_info"]
    n = len(g["actions"])
    extra = {k: dg[k][()] for k in dg.keys() if k not in REQUIRED_DATAGEN_KEYS and isinstance(dg[k], h5py.Dataset)}
    return SourceDemo(
        name=name,
        actions=g["actions"][()],
        states=g["states"][()],
        model_xml=_attr_str(g.attrs.get("model_file", "")),
        eef_pose=dg["eef_pose"][()],
        target_pose=dg["target_pose"][()],
        gripper_action=np.asarray(dg["gripper_action"][()], dtype=np.float64).reshape(n, -1),
        object_poses={k: dg["object_poses"][k][()] for k in dg["object_poses"]},
        # MimicGen stores a signal as ints or floats, (T,) or (T, 1); ours are (T,) int64
        signals={k: np.asarray(dg["subtask_term_signals"][k][()]).reshape(n).astype(np.int64)
                 for k in dg["subtask_term_signals"]},
        extra=extra,
    )


def read_env_args(path: str | os.PathLike) -> dict:
    with h5py.File(path, "r") as f:
        try:
            return json.loads(_attr_str(f["data"].attrs["env_args"]))
        except KeyError:
            raise DatasetError(f"{path}: data has no 'env_args' attribute") from None
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{path}: data.attrs['env_args'] is not JSON ({exc})") from None


def _attr_str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)
