"""What a run directory records, read once for the report.

Only the few arrays a figure needs are read (end-effector positions, labels, gripper, signals
of a handful of demos; the ``attempt`` attribute of every demo), so a report on a run of
thousands of demos reads a small part of its files.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..constraints.store import ATTR_ORIGIN, ATTR_TEXT
from ..dataset.hdf5 import demo_names
from ..errors import ConfigError, DatasetError

STAGE_FILES = ("source", "stage1", "stage2", "mimicgen")  # the files `hybridgen run` writes, in pipeline order


@dataclass(frozen=True)
class DemoTrace:
    """One demo as the figures draw it."""

    name: str
    eef: np.ndarray  # (T, 3) end-effector positions
    labels: str  # one 'D' / 'R' per step ('' when the file has no pose_labels)
    closed: np.ndarray  # (T,) bool, gripper commanded closed
    signals: dict[str, np.ndarray]  # subtask term signals, (T,) each
    objects_start: dict[str, np.ndarray]  # object -> (3,) position at step 0
    attempt: int | None  # the generator's attempt index (None for sources)
    states: np.ndarray | None = None  # (T, n) flattened states, kept only for demos that get a video
    model_xml: str = ""

    def __len__(self) -> int:
        return len(self.eef)


@dataclass(frozen=True)
class StageFile:
    """One dataset of the run and its generator statistics."""

    name: str  # "source" | "stage1" | "stage2" | "mimicgen"
    path: Path
    task: str
    total: int  # demos in the file
    stats: dict  # the generator's stats ({} for the sources)
    attempts: list[int]  # attempt index of every demo (generated files only), ascending
    samples: list[DemoTrace]


@dataclass(frozen=True)
class RunData:
    """Everything the report shows, read from one run directory."""

    run_dir: Path
    summary: dict  # run.json ({} while a run has not finished)
    files: list[StageFile]
    keypoint_png: bytes | None = None
    keypoints: list[dict] = field(default_factory=list)
    bundled_keypoints: list[dict] = field(default_factory=list)  # the family's named keys (keypoints.json "bundled")
    program_text: str | None = None
    program_origin: str = ""

    @property
    def task(self) -> str:
        return str(self.summary.get("config", {}).get("task") or next((f.task for f in self.files), "?"))

    def file(self, name: str) -> StageFile | None:
        return next((f for f in self.files if f.name == name), None)

    @property
    def generated(self) -> list[StageFile]:
        return [f for f in self.files if f.name != "source"]


def _text(value: object) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not JSON ({exc})") from None


def _trace(g: h5py.Group, name: str, keep_states: bool) -> DemoTrace:
    """A demo's drawn arrays; the error names the demo and the key that is missing."""
    try:
        dg = g["datagen_info"]
        eef = np.asarray(dg["eef_pose"][:, :3, 3], dtype=float)
        grip = np.asarray(dg["gripper_action"][()], dtype=float).reshape(len(eef), -1)[:, -1]
        signals = {k: np.asarray(v[()]).reshape(-1) for k, v in dg["subtask_term_signals"].items()}
        objects = {k: np.asarray(v[0, :3, 3], dtype=float) for k, v in dg.get("object_poses", {}).items()}
    except KeyError as exc:
        raise DatasetError(f"{g.file.filename}: data/{name}: missing {exc.args[0]!r} in datagen_info") from None
    labels = dg["pose_labels"][()].tobytes().decode("ascii", "replace") if "pose_labels" in dg else ""
    attempt = int(g.attrs["attempt"]) if "attempt" in g.attrs else None
    states = np.asarray(g["states"][()]) if keep_states and "states" in g else None
    xml = _text(g.attrs.get("model_file", "")) if keep_states else ""
    return DemoTrace(name, eef, labels, grip > 0, signals, objects, attempt, states, xml)


def _stage_stats(run_dir: Path, name: str, summary: dict) -> dict:
    """The stage's stats: run.json's entry, or the live ``<file>.stats.json`` of an unfinished run."""
    if name == "source":
        return {}
    if isinstance(summary.get(name), dict):
        return dict(summary[name])
    live = run_dir / f"{name}.hdf5.stats.json"
    return _read_json(live) if live.exists() else {}


def read_stage_file(run_dir: Path, name: str, summary: dict, samples: int, with_states: int) -> StageFile:
    """One of the run's datasets: its first ``samples`` demos, the first ``with_states`` with their states."""
    path = run_dir / f"{name}.hdf5"
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise DatasetError(f"{path}: no 'data' group (not a robomimic dataset)")
        env_args = json.loads(_text(f["data"].attrs.get("env_args", "{}")))
        names = demo_names(f)
        attempts = sorted(int(f["data"][n].attrs["attempt"]) for n in names if "attempt" in f["data"][n].attrs)
        traces = [_trace(f["data"][n], n, i < with_states) for i, n in enumerate(names[:samples])]
    task = str(env_args.get("hybridgen_task") or summary.get("config", {}).get("task") or "")
    return StageFile(name, path, task, len(names), _stage_stats(run_dir, name, summary), attempts, traces)


def read_program(source: Path) -> tuple[str | None, str]:
    """The constraint program's text and origin as stored in the source file (None: it has none)."""
    with h5py.File(source, "r") as f:
        attrs = f["data"].attrs if "data" in f else {}
        if ATTR_TEXT not in attrs:
            return None, ""
        return _text(attrs[ATTR_TEXT]), _text(attrs.get(ATTR_ORIGIN, ""))


def load_run(run_dir: str | os.PathLike, samples: int = 8, with_states: int = 2) -> RunData:
    """Read ``run_dir`` (finished or not); ConfigError when it holds no run at all."""
    d = Path(run_dir)
    summary = _read_json(d / "run.json") if (d / "run.json").exists() else {}
    names = [n for n in STAGE_FILES if (d / f"{n}.hdf5").exists()]
    if not names:
        raise ConfigError(f"{d}: no run.json and none of {', '.join(n + '.hdf5' for n in STAGE_FILES)}; "
                          "not a `hybridgen run` directory")
    files = [read_stage_file(d, n, summary, samples, with_states) for n in names]
    kp_json = d / "keypoints.json"
    kp = _read_json(kp_json) if kp_json.exists() else {}
    png = (d / "keypoints.png").read_bytes() if (d / "keypoints.png").exists() else None
    text, origin = read_program(d / "source.hdf5") if "source" in names else (None, "")
    return RunData(d, summary, files, png, list(kp.get("keypoints", [])), list(kp.get("bundled") or []), text, origin)
