"""Export a robomimic HDF5 file as a LeRobot dataset, format v3.0 (what LeRobot 0.4.x reads).

LeRobot pins a torch our ``[train]`` extra cannot share a venv with, so rather than calling its
writer we write its files directly, with pyarrow (the ``[lerobot]`` extra) and the ffmpeg that
imageio-ffmpeg ships. Layout (paths and field names as LeRobot's ``datasets/utils.py`` defines them)::

    meta/info.json                             codebase_version "v3.0", fps, features (dtype/shape/names), path templates
    meta/stats.json                            per feature: min, max, mean, std, count, q01..q99 (images: per channel, in [0, 1])
    meta/tasks.parquet                         task_index, indexed by the task's text (pandas index, as LeRobot writes it)
    meta/episodes/chunk-000/file-000.parquet   one row per demo: length, tasks, dataset_from/to_index, file indices,
                                               videos/<key>/from/to_timestamp, stats/<feature>/<stat>
    data/chunk-000/file-000.parquet            one row per step: observation.state, action, next.reward, next.done,
                                               timestamp, frame_index, episode_index, index, task_index
    videos/observation.images.<cam>/chunk-000/file-000.mp4   (--videos) every demo's frames back to back, h264 yuv420p

Row ``t`` of a demo is robomimic's step ``t``: the observation before ``actions[t]``, the action,
and ``rewards[t]`` / ``dones[t]`` (the outcome of that action, hence LeRobot's ``next.`` names).
Everything goes to a temporary folder beside ``--out`` that is renamed into place at the end, so
a failed or interrupted export leaves no half-written dataset.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..errors import ConfigError, DatasetError, TaskError, require_package
from ..tasks import get_task
from .hdf5 import REQUIRED_OBS_KEYS, _attr_str, demo_names, open_dataset

CODEBASE_VERSION = "v3.0"
DEFAULT_FPS = 20  # robosuite's default control_freq, used when env_args does not say
STATE_KEYS = REQUIRED_OBS_KEYS  # robomimic's low-dim policy input, concatenated in this order
CAMERAS = ("agentview_image", "robot0_eye_in_hand_image")
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}  # LeRobot's DEFAULT_QUANTILES
# LeRobot's defaults for when a file rolls over; one export writes file-000 of chunk-000 only
CHUNKS_SIZE, DATA_FILES_MB, VIDEO_FILES_MB = 1000, 100, 200
VIDEO_CODEC, VIDEO_CRF = "libx264", 18  # h264 decodes in pyav and torchcodec; crf 18 keeps 84 px frames crisp
VIDEO_GOP = 2  # a keyframe every 2 frames, as LeRobot encodes: random access decodes at most one extra frame
_COMPONENTS = {"robot0_eef_pos": ("x", "y", "z"), "robot0_eef_quat": ("x", "y", "z", "w"),
               "robot0_gripper_qpos": ("left", "right")}
# robosuite's OSC_POSE delta action: position delta, axis-angle rotation delta, gripper (-1 open, 1 closed)
ACTION_NAMES = ("delta_eef_pos.x", "delta_eef_pos.y", "delta_eef_pos.z",
                "delta_eef_rot.x", "delta_eef_rot.y", "delta_eef_rot.z", "gripper")
_REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*/[A-Za-z0-9][A-Za-z0-9._-]*$")
_SCALAR = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
           "task_index": "int64"}


@dataclass
class ExportResult:
    """What ``hybridgen export-lerobot`` prints: where the dataset went and what it holds."""

    out: Path
    repo_id: str
    episodes: int
    frames: int
    fps: int
    task: str
    state_names: list[str]
    videos: list[str] = field(default_factory=list)
    skipped_cameras: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def text(self) -> str:
        lines = [f"{self.out}: LeRobot dataset {CODEBASE_VERSION} ({self.repo_id}): {self.episodes} episodes, "
                 f"{self.frames} frames at {self.fps} fps, task {self.task!r} ({self.seconds:.1f} s)",
                 f"  observation.state ({len(self.state_names)}): {_groups(self.state_names)}",
                 f"  videos: {', '.join(self.videos) or '(none)'}"]
        if self.skipped_cameras:
            lines.append(f"  not exported: {', '.join(f'obs/{c}' for c in self.skipped_cameras)} (pass --videos)")
        lines.append(f"  load: LeRobotDataset({self.repo_id!r}, root={str(self.out)!r})")
        return "\n".join(lines)


def _groups(names: list[str]) -> str:
    """``robot0_eef_pos.x, robot0_eef_pos.y, ...`` -> ``robot0_eef_pos (3), ...``, in order."""
    counts: dict[str, int] = {}
    for name in names:
        key = name.rsplit(".", 1)[0]
        counts[key] = counts.get(key, 0) + 1
    return ", ".join(f"{k} ({n})" for k, n in counts.items())


@dataclass(frozen=True)
class _Layout:
    """What the export reads, checked on the whole file before anything is written."""

    demos: tuple[str, ...]
    lengths: tuple[int, ...]
    state_keys: tuple[str, ...]
    state_dims: tuple[int, ...]
    action_dim: int
    cameras: dict[str, tuple[int, int, int]]  # obs key -> (H, W, 3); empty without --videos
    rewards: bool
    dones: bool

    @property
    def state_names(self) -> list[str]:
        names = []
        for key, dim in zip(self.state_keys, self.state_dims):
            parts = _COMPONENTS.get(key)
            parts = parts if parts is not None and len(parts) == dim else tuple(str(i) for i in range(dim))
            names += [f"{key}.{p}" for p in parts]
        return names

    @property
    def action_names(self) -> list[str]:
        return list(ACTION_NAMES) if self.action_dim == len(ACTION_NAMES) else [f"action.{i}" for i in range(self.action_dim)]


def video_key(camera: str) -> str:
    """``agentview_image`` -> ``observation.images.agentview`` (LeRobot's camera feature name)."""
    return f"observation.images.{camera.removesuffix('_image')}"


def export_lerobot(dataset: str | os.PathLike, out: str | os.PathLike, fps: int | None = None,
                   repo_id: str | None = None, videos: bool = False, overwrite: bool = False,
                   state_keys: tuple[str, ...] = STATE_KEYS) -> ExportResult:
    """Write ``dataset`` (robomimic HDF5) as a LeRobot v3.0 dataset in folder ``out``.

    ``fps`` defaults to the file's ``env_args.env_kwargs.control_freq`` (robosuite's 20 when
    absent); ``videos`` encodes ``obs/agentview_image`` and ``obs/robot0_eye_in_hand_image``.
    Raises :class:`DatasetError` naming file, key and value for bad input, :class:`ConfigError`
    for bad options; in either case nothing is left at ``out``.
    """
    t0 = time.perf_counter()
    out = Path(out)
    pa = require_package("pyarrow", "lerobot")
    require_package("pyarrow.parquet", "lerobot", "pyarrow")
    repo_id = repo_id or f"hybridgen/{Path(dataset).stem}"
    if Path(dataset).resolve().is_relative_to(out.resolve()):
        raise ConfigError(f"--out {out}: holds the input {dataset}; choose a folder of its own")
    _check_options(out, fps, repo_id, overwrite)
    with open_dataset(dataset) as f:
        env_args = _env_args(dataset, f)
        fps = fps or _control_freq(dataset, env_args)
        task = _task_text(env_args)
        layout = _plan(dataset, f, tuple(state_keys), videos)
        skipped = [] if videos else [c for c in CAMERAS if c in f["data"][layout.demos[0]].get("obs", {})]
        tmp = _temp_dir(out)
        try:
            _write_all(pa, dataset, f, layout, tmp, fps, task, repo_id, _robot_type(env_args))
            _swap_in(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return ExportResult(out, repo_id, len(layout.demos), sum(layout.lengths), fps, task, layout.state_names,
                        [video_key(c) for c in layout.cameras], skipped, time.perf_counter() - t0)


# ------------------------------------------------------------------------------------ checking input
def _check_options(out: Path, fps: int | None, repo_id: str, overwrite: bool) -> None:
    if fps is not None and (not isinstance(fps, int) or fps <= 0):
        raise ConfigError(f"--fps {fps}: expected a positive whole number of frames per second")
    if not _REPO_ID.match(repo_id):
        raise ConfigError(f"--repo-id {repo_id!r}: expected OWNER/NAME (letters, digits, '.', '_', '-')")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ConfigError(f"--out {out}: folder exists and is not empty; pass --overwrite to replace it")
        if not (out / "meta/info.json").is_file():  # --overwrite replaces an export, never any folder
            raise ConfigError(f"--out {out}: not empty and not a LeRobot dataset (no meta/info.json); "
                              "--overwrite only replaces an earlier export")
    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: parent folder {out.parent} does not exist")


def _env_args(path, f: h5py.File) -> dict:
    if "data" not in f:
        raise DatasetError(f"{path}: /: missing group 'data' (not a robomimic dataset)")
    if "env_args" not in f["data"].attrs:
        raise DatasetError(f"{path}: data: missing attribute 'env_args' (robomimic's env header)")
    try:
        env_args = json.loads(_attr_str(f["data"].attrs["env_args"]))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: data.attrs['env_args'] is not JSON ({exc})") from None
    if not isinstance(env_args, dict):
        raise DatasetError(f"{path}: data.attrs['env_args'] is {type(env_args).__name__}; expected a JSON object")
    return env_args


def _control_freq(path, env_args: dict) -> int:
    """The env's control rate is the rate the demo's steps were taken at: LeRobot's fps."""
    value = (env_args.get("env_kwargs") or {}).get("control_freq", DEFAULT_FPS)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0 or value != int(value):
        raise DatasetError(f"{path}: env_args['env_kwargs']['control_freq'] is {value!r}; expected a positive whole "
                           "number (or pass --fps)")
    return int(value)


def _task_text(env_args: dict) -> str:
    """The task's sentence (LeRobot conditions language policies on it), else robosuite's env name."""
    name = env_args.get("hybridgen_task")
    if name:
        try:
            return get_task(str(name)).description
        except TaskError:
            return str(name)
    return str(env_args.get("env_name") or "robosuite task")


def _robot_type(env_args: dict) -> str | None:
    robots = (env_args.get("env_kwargs") or {}).get("robots")
    robots = [robots] if isinstance(robots, str) else list(robots or [])
    return "_".join(str(r).lower() for r in robots) or None


def _plan(path, f: h5py.File, state_keys: tuple[str, ...], videos: bool) -> _Layout:
    """Every demo's shapes checked against the first one's, so the export cannot fail half-way on shape."""
    names = demo_names(f)
    if not names:
        raise DatasetError(f"{path}: data: holds no demos")
    first = _demo_shapes(path, names[0], f["data"][names[0]], state_keys, videos)
    lengths = [first[0]]
    for name in names[1:]:
        shapes = _demo_shapes(path, name, f["data"][name], state_keys, videos)
        for what, a, b in zip(("actions columns", f"obs/{', obs/'.join(state_keys)} widths", "camera shapes"),
                              first[1:], shapes[1:]):
            if a != b:
                raise DatasetError(f"{path}: data/{name}: {what} {b} differ from {names[0]}'s {a}; "
                                   "every demo must have the same layout")
        lengths.append(shapes[0])
    demos = [f["data"][n] for n in names]
    action_dim, state_dims, cameras = first[1], first[2], first[3]
    return _Layout(tuple(names), tuple(lengths), state_keys, state_dims, action_dim, cameras,
                   rewards=all("rewards" in g for g in demos), dones=all("dones" in g for g in demos))


def _demo_shapes(path, name: str, g: h5py.Group, state_keys, videos: bool):
    """(T, action dim, state dims, camera shapes) of one demo, or DatasetError naming the key."""
    where = f"{path}: data/{name}"
    if "actions" not in g:
        raise DatasetError(f"{where}/actions: missing dataset")
    acts = g["actions"]
    if acts.ndim != 2 or acts.shape[0] == 0:
        raise DatasetError(f"{where}/actions: shape {acts.shape}; expected (T, action dim) with T > 0")
    n = acts.shape[0]
    for key in ("rewards", "dones"):
        if key in g and g[key].shape[:1] != (n,):
            raise DatasetError(f"{where}/{key}: shape {g[key].shape}; expected ({n},) like actions")
    if "obs" not in g:
        raise DatasetError(f"{where}/obs: missing group; observation.state is built from obs/{', obs/'.join(state_keys)} "
                           "(`hybridgen prepare` adds them)")
    dims = tuple(_obs_dim(where, g["obs"], key, n) for key in state_keys)
    cameras = {c: _camera_shape(where, g["obs"], c, n) for c in CAMERAS} if videos else {}
    return n, acts.shape[1], dims, cameras


def _obs_dim(where: str, obs: h5py.Group, key: str, n: int) -> int:
    if key not in obs:
        raise DatasetError(f"{where}/obs/{key}: missing dataset; observation.state needs it "
                           f"(obs holds {', '.join(sorted(obs.keys())) or 'nothing'})")
    ds = obs[key]
    if ds.ndim not in (1, 2) or ds.shape[0] != n:
        raise DatasetError(f"{where}/obs/{key}: shape {ds.shape}; expected ({n}, k) like actions")
    return 1 if ds.ndim == 1 else int(ds.shape[1])


def _camera_shape(where: str, obs: h5py.Group, key: str, n: int) -> tuple[int, int, int]:
    if key not in obs:
        raise DatasetError(f"{where}/obs/{key}: missing dataset; --videos exports {', '.join(CAMERAS)} "
                           "(`hybridgen add-images` renders them)")
    ds = obs[key]
    if ds.dtype != np.uint8 or ds.ndim != 4 or ds.shape[0] != n or ds.shape[3] != 3:
        raise DatasetError(f"{where}/obs/{key}: shape {ds.shape} dtype {ds.dtype}; expected ({n}, H, W, 3) uint8")
    if ds.shape[1] % 2 or ds.shape[2] % 2:
        raise DatasetError(f"{where}/obs/{key}: {ds.shape[1]}x{ds.shape[2]} px; h264 yuv420p needs even sizes")
    return int(ds.shape[1]), int(ds.shape[2]), 3


# ------------------------------------------------------------------------------------------ writing
def _write_all(pa, path, f: h5py.File, layout: _Layout, root: Path, fps: int, task: str, repo_id: str,
               robot_type: str | None) -> None:
    """Data, videos, then the metadata that points into them (written last: it describes what exists)."""
    frames, episodes = _write_data(pa, path, f, layout, root, fps)
    for camera in layout.cameras:
        _write_video(f, layout, camera, root, fps, episodes)
    stats = {key: _vector_stats(col) for key, col in frames.items()}
    for camera in layout.cameras:
        total = _PixelCounts()
        for ep in episodes:
            total.merge(ep["pixels"][camera])
        stats[video_key(camera)] = total.stats()
    _write_episodes(pa, root, layout, episodes, task, fps)
    _write_tasks(pa, root, [task])
    features = _features(layout, fps)
    _write_json(root / "meta/info.json", _info(layout, fps, features, robot_type))
    _write_json(root / "meta/stats.json", _jsonable(stats))
    (root / "README.md").write_text(_card(repo_id, layout, task))


def _episode_columns(path, g: h5py.Group, layout: _Layout, ep: int, start: int, fps: int) -> dict[str, np.ndarray]:
    """One demo's rows, in LeRobot's column order and dtypes."""
    n = layout.lengths[ep]
    state = np.concatenate([np.asarray(g["obs"][k][()], np.float64).reshape(n, -1) for k in layout.state_keys], axis=1)
    cols: dict[str, np.ndarray] = {"observation.state": state.astype(np.float32),
                                   "action": np.asarray(g["actions"][()], np.float64).astype(np.float32)}
    if layout.rewards:
        cols["next.reward"] = np.asarray(g["rewards"][()], np.float64).reshape(n).astype(np.float32)
    if layout.dones:
        cols["next.done"] = np.asarray(g["dones"][()]).reshape(n) > 0
    frame_index = np.arange(n, dtype=np.int64)
    cols.update({"timestamp": (frame_index / fps).astype(np.float32), "frame_index": frame_index,
                 "episode_index": np.full(n, ep, np.int64), "index": start + frame_index,
                 "task_index": np.zeros(n, np.int64)})
    for key in ("observation.state", "action", "next.reward"):
        _check_finite(path, layout.demos[ep], key, cols.get(key), layout)
    return cols


def _check_finite(path, demo: str, key: str, values: np.ndarray | None, layout: _Layout) -> None:
    if values is None:
        return
    bad = np.argwhere(~np.isfinite(values.reshape(len(values), -1)))
    if len(bad):
        step, dim = (int(x) for x in bad[0])
        source = {"action": "actions", "next.reward": "rewards"}.get(key) or _state_source(layout, dim)
        raise DatasetError(f"{path}: data/{demo}/{source}: step {step} is {values.reshape(len(values), -1)[step, dim]}; "
                           f"expected finite values ({len(bad)} non-finite entries in {key})")


def _state_source(layout: _Layout, dim: int) -> str:
    """The obs key that column ``dim`` of observation.state came from."""
    for key, d in zip(layout.state_keys, layout.state_dims):
        if dim < d:
            return f"obs/{key}"
        dim -= d
    return "obs"


def _arrow_column(pa, values: np.ndarray):
    """(T,) -> a scalar column; (T, k) -> fixed-size lists, the arrow type of LeRobot's Sequence(length=k)."""
    if values.ndim == 1:
        return pa.array(values)
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])


def _write_data(pa, path, f: h5py.File, layout: _Layout, root: Path, fps: int):
    """All demos into data/chunk-000/file-000.parquet, one row group per demo; returns columns and per-episode rows."""
    import pyarrow.parquet as pq

    target = root / DATA_PATH.format(chunk_index=0, file_index=0)
    target.parent.mkdir(parents=True)
    parts: dict[str, list[np.ndarray]] = {}
    episodes, start, writer = [], 0, None
    try:
        for ep, name in enumerate(layout.demos):
            cols = _episode_columns(path, f["data"][name], layout, ep, start, fps)
            table = pa.table({k: _arrow_column(pa, v) for k, v in cols.items()})
            writer = writer or pq.ParquetWriter(target, table.schema, compression="snappy")
            writer.write_table(table)
            for k, v in cols.items():
                parts.setdefault(k, []).append(v)
            n = layout.lengths[ep]
            episodes.append({"from": start, "to": start + n, "stats": {k: _vector_stats(v) for k, v in cols.items()},
                             "pixels": {}})
            start += n
    finally:
        if writer is not None:
            writer.close()
    return {k: np.concatenate(v) for k, v in parts.items()}, episodes


def _write_video(f: h5py.File, layout: _Layout, camera: str, root: Path, fps: int, episodes: list[dict]) -> None:
    """Every demo's frames of one camera, back to back in one mp4; episode ``e`` starts at from_index / fps."""
    import imageio_ffmpeg

    h, w, _ = layout.cameras[camera]
    target = root / VIDEO_PATH.format(video_key=video_key(camera), chunk_index=0, file_index=0)
    target.parent.mkdir(parents=True)
    writer = imageio_ffmpeg.write_frames(str(target), (w, h), fps=fps, codec=VIDEO_CODEC, quality=None,
                                         pix_fmt_out="yuv420p", macro_block_size=2,
                                         output_params=["-crf", str(VIDEO_CRF), "-g", str(VIDEO_GOP), "-bf", "0"])
    writer.send(None)
    try:
        for ep, name in enumerate(layout.demos):
            ds = f["data"][name]["obs"][camera]
            counts = _PixelCounts()
            for s in range(0, layout.lengths[ep], 64):
                block = np.ascontiguousarray(ds[s: s + 64])
                counts.add(block)
                writer.send(block)
            episodes[ep]["pixels"][camera] = counts
            episodes[ep]["stats"][video_key(camera)] = counts.stats()
    finally:
        writer.close()
    written, _ = imageio_ffmpeg.count_frames_and_secs(str(target))
    if written != sum(layout.lengths):
        raise DatasetError(f"{target}: ffmpeg wrote {written} frames of obs/{camera}; expected {sum(layout.lengths)}")


def _write_episodes(pa, root: Path, layout: _Layout, episodes: list[dict], task: str, fps: int) -> None:
    """One row per demo: where its rows and frames are, and its own stats (LeRobot's ``stats/`` columns)."""
    import pyarrow.parquet as pq

    rows = []
    for ep, row in enumerate(episodes):
        rec: dict = {"episode_index": ep, "tasks": [task], "length": layout.lengths[ep],
                     "data/chunk_index": 0, "data/file_index": 0,
                     "dataset_from_index": row["from"], "dataset_to_index": row["to"]}
        for camera in layout.cameras:
            key = video_key(camera)
            rec.update({f"videos/{key}/chunk_index": 0, f"videos/{key}/file_index": 0,
                        f"videos/{key}/from_timestamp": row["from"] / fps,
                        f"videos/{key}/to_timestamp": row["to"] / fps})
        for feature, stats in row["stats"].items():
            rec.update({f"stats/{feature}/{k}": v.tolist() for k, v in stats.items()})
        rec.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        rows.append(rec)
    target = root / EPISODES_PATH
    target.parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows), target, compression="snappy")


def _write_tasks(pa, root: Path, tasks: list[str]) -> None:
    """tasks.parquet as pandas writes LeRobot's DataFrame(task_index, index=task text): the index restored on read."""
    import pyarrow.parquet as pq

    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": pa.array(tasks)})
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    pq.write_table(table, root / "meta/tasks.parquet")


# --------------------------------------------------------------------------------------- metadata
def _features(layout: _Layout, fps: int) -> dict[str, dict]:
    feats: dict[str, dict] = {
        "observation.state": {"dtype": "float32", "shape": [sum(layout.state_dims)], "names": layout.state_names},
        "action": {"dtype": "float32", "shape": [layout.action_dim], "names": layout.action_names},
    }
    for camera, (h, w, c) in layout.cameras.items():
        feats[video_key(camera)] = {
            "dtype": "video", "shape": [h, w, c], "names": ["height", "width", "channels"],
            "info": {"video.height": h, "video.width": w, "video.codec": "h264", "video.pix_fmt": "yuv420p",
                     "video.is_depth_map": False, "video.fps": fps, "video.channels": c, "has_audio": False},
        }
    if layout.rewards:
        feats["next.reward"] = {"dtype": "float32", "shape": [1], "names": None}
    if layout.dones:
        feats["next.done"] = {"dtype": "bool", "shape": [1], "names": None}
    feats.update({k: {"dtype": dtype, "shape": [1], "names": None} for k, dtype in _SCALAR.items()})
    return feats


def _info(layout: _Layout, fps: int, features: dict, robot_type: str | None) -> dict:
    n = len(layout.demos)
    return {
        "codebase_version": CODEBASE_VERSION, "robot_type": robot_type,
        "total_episodes": n, "total_frames": sum(layout.lengths), "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILES_MB, "video_files_size_in_mb": VIDEO_FILES_MB,
        "fps": fps, "splits": {"train": f"0:{n}"},
        "data_path": DATA_PATH, "video_path": VIDEO_PATH if layout.cameras else None,
        "features": features,
    }


def _card(repo_id: str, layout: _Layout, task: str) -> str:
    """The dataset card LeRobot pushes: its ``configs`` entry lets the Hub's viewer read the parquet files."""
    return (f"---\ntask_categories:\n- robotics\ntags:\n- LeRobot\n- hybridgen\n- robomimic\nconfigs:\n"
            f"- config_name: default\n  data_files: data/*/*.parquet\n---\n\n# {repo_id}\n\n"
            f"{len(layout.demos)} demonstrations of \"{task}\" ({sum(layout.lengths)} frames), exported from a "
            f"robomimic file by `hybridgen export-lerobot` (LeRobot dataset format {CODEBASE_VERSION}).\n\n"
            f"observation.state: {', '.join(layout.state_names)}\n")


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=4, ensure_ascii=False))


def _jsonable(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {feat: {k: v.tolist() for k, v in s.items()} for feat, s in stats.items()}


# ------------------------------------------------------------------------------------------ stats
def _vector_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's statistics of a feature over frames: per dimension, population std, numpy's linear quantiles."""
    x = np.asarray(values, np.float64).reshape(len(values), -1)
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0), "count": np.array([len(x)])}
    out.update({k: np.quantile(x, q, axis=0) for k, q in QUANTILES.items()})
    return out


class _PixelCounts:
    """Per-channel counts of the 256 uint8 values: exact image stats over any number of frames, in bounded memory."""

    def __init__(self) -> None:
        self.counts = np.zeros((3, 256), np.int64)
        self.frames = 0

    def add(self, frames: np.ndarray) -> None:
        for c in range(3):
            self.counts[c] += np.bincount(frames[..., c].reshape(-1), minlength=256)
        self.frames += len(frames)

    def merge(self, other: "_PixelCounts") -> None:
        self.counts += other.counts
        self.frames += other.frames

    def stats(self) -> dict[str, np.ndarray]:
        """As LeRobot stores image stats: values scaled to [0, 1], shape (3, 1, 1) per channel."""
        v = np.arange(256, dtype=np.float64) / 255.0
        n = self.counts.sum(1).astype(np.float64)
        mean = self.counts @ v / n
        std = np.sqrt(np.maximum(self.counts @ (v * v) / n - mean ** 2, 0.0))
        nz = self.counts > 0
        lo = np.array([v[np.flatnonzero(row)[0]] for row in nz])
        hi = np.array([v[np.flatnonzero(row)[-1]] for row in nz])
        out = {"min": lo, "max": hi, "mean": mean, "std": std}
        out.update({k: np.array([_hist_quantile(row, q) for row in self.counts]) / 255.0 for k, q in QUANTILES.items()})
        out = {k: a.reshape(3, 1, 1) for k, a in out.items()}
        out["count"] = np.array([self.frames])
        return out


def _hist_quantile(counts: np.ndarray, q: float) -> float:
    """numpy's default (linear) quantile of the values a histogram of 0..255 counts."""
    cum = np.cumsum(counts)
    pos = q * (cum[-1] - 1)
    lo, hi = int(np.floor(pos)), int(np.ceil(pos))
    v_lo, v_hi = int(np.searchsorted(cum, lo, side="right")), int(np.searchsorted(cum, hi, side="right"))
    return v_lo + (pos - lo) * (v_hi - v_lo)


# ------------------------------------------------------------------------------------ swapping in
def _temp_dir(out: Path) -> Path:
    """A hidden folder beside ``out`` (same file system, so the final rename is atomic), with umask permissions."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    return tmp


def _swap_in(tmp: Path, out: Path) -> None:
    """Rename the finished folder onto ``out``; an old ``out`` (empty, or --overwrite) is moved aside first."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
