"""``hybridgen view FILE --demo N``: one demo as a rerun recording (``.rrd``), for those who use rerun.

Everything is logged on a ``step`` timeline (and ``time``, seconds at the env's control rate):

    camera/<camera>            Image: stored ``obs/<camera>_image`` frames, else rendered from ``states``
    world/eef, world/target    Points3D: the eef (``datagen_info/eef_pose``) and commanded target position now
    world/eef_path, .../target_path   LineStrips3D (static): the whole path of each
    world/objects/<name>       Transform3D: ``datagen_info/object_poses/<name>``
    world/keypoints            Points3D: ``--keypoints`` placed through their body frames (keypoint 0 on the eef)
    labels/pose_label          Scalars (D=0, R=1) and labels/segments TextLog at each change of label
    signals/<name>             Scalars: ``datagen_info/subtask_term_signals/<name>``
    action/gripper             Scalars: ``datagen_info/gripper_action``
    demo                       TextDocument (static): file, demo, length, success, source demos, attrs

The recording goes to a file sink only (no viewer, no network); it is written beside ``--out`` and
renamed at the end, so a failed run leaves no half-written ``.rrd``. Every input is read and checked
before anything is logged.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..dataset.hdf5 import _attr_str, demo_names, open_dataset
from ..errors import ConfigError, DatasetError, require_package
from ..keypoints.keypoint import END_EFFECTOR, Keypoint, world_points
from ..keypoints.serialize import read_proposal
from ..training.images import CAMERAS, image_key

DEFAULT_RENDER = 128  # pixels, when the file has no camera observations
DEFAULT_FPS = 20.0  # robosuite's default control_freq, when env_args does not say
LABEL_VALUE = {"D": 0.0, "R": 1.0}
_PREPARE_HINT = "run `hybridgen prepare` on the file first to add it"
_PER_STEP = ("eef_pose", "target_pose", "gripper_action")


@dataclass
class DemoRecord:
    """What one demo holds that the recording shows, read and checked up front."""

    file: str
    name: str
    eef_pose: np.ndarray  # (T, 4, 4)
    target_pose: np.ndarray  # (T, 4, 4)
    gripper: np.ndarray  # (T,)
    object_poses: dict[str, np.ndarray]  # name -> (T, 4, 4)
    signals: dict[str, np.ndarray]  # name -> (T,)
    states: np.ndarray  # (T, n)
    model_xml: str
    fps: float
    task: str | None
    env_kwargs: dict = field(default_factory=dict)  # to rebuild the env for rendering
    pose_labels: list[str] | None = None  # (T,) 'D' / 'R'
    images: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> (T, H, W, 3) uint8
    info: dict[str, Any] = field(default_factory=dict)  # success, src_demo_inds, attrs

    def __len__(self) -> int:
        return len(self.eef_pose)


@dataclass(frozen=True)
class ViewResult:
    out: Path
    demo: str
    steps: int
    frames: str  # where the camera frames came from
    keypoints: int

    def text(self) -> str:
        kp = f", {self.keypoints} keypoints" if self.keypoints else ""
        return f"{self.demo}: {self.steps} steps, camera frames {self.frames}{kp} -> {self.out}"


# ------------------------------------------------------------------------------------------- reading
def _demo_name(path: str, f: Any, demo: int | str) -> str:
    """``demo_N`` for ``--demo N``, or DatasetError listing the demos the file has."""
    names = demo_names(f) if "data" in f else []
    name = demo if isinstance(demo, str) and demo.startswith("demo_") else f"demo_{demo}"
    if name not in names:
        have = ", ".join(names[:20]) + (f", ... ({len(names)} in all)" if len(names) > 20 else "")
        raise DatasetError(f"{path}: no demo {demo!r} (data/{name}); the file has: {have or 'no demos'}")
    return name


def _per_step(path: str, where: str, arr: np.ndarray, n: int, shape: tuple[int, ...]) -> np.ndarray:
    """``arr`` as (n, *shape) floats, or DatasetError naming the field and the shape it has."""
    a = np.asarray(arr)
    if a.shape[:1] != (n,) or int(np.prod(a.shape[1:])) != int(np.prod(shape)):
        raise DatasetError(f"{path}: {where}: shape {a.shape}; expected ({n}, {', '.join(map(str, shape))}) "
                           "(one row per step of actions)")
    return a.reshape(n, *shape).astype(np.float64)


def _labels(path: str, where: str, arr: np.ndarray, n: int) -> list[str]:
    labels = [_attr_str(v).strip() for v in np.asarray(arr).reshape(-1)]
    if len(labels) != n:
        raise DatasetError(f"{path}: {where}: {len(labels)} labels for {n} steps")
    bad = next(((t, v) for t, v in enumerate(labels) if v not in LABEL_VALUE), None)
    if bad:
        raise DatasetError(f"{path}: {where}[{bad[0]}]: label {bad[1]!r}; expected 'D' or 'R'")
    return labels


def _env_args(path: str, f: Any) -> dict:
    try:
        return json.loads(_attr_str(f["data"].attrs.get("env_args", "{}")))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: data.attrs['env_args'] is not JSON ({exc})") from None


def _fps(path: str, env_args: dict) -> float:
    value = (env_args.get("env_kwargs") or {}).get("control_freq", DEFAULT_FPS)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
        raise DatasetError(f"{path}: env_args['env_kwargs']['control_freq'] is {value!r}; expected a positive rate")
    return float(value)


def _info(g: Any) -> dict[str, Any]:
    """Success (the ``success`` attr, else any reward), source demo indices and the other attrs."""
    attrs = {k: _attr_str(v) if isinstance(v, (bytes, str)) else np.asarray(v).tolist()
             for k, v in g.attrs.items() if k != "model_file"}
    success = attrs.get("success")
    if success is None and "rewards" in g:
        success = bool(np.asarray(g["rewards"][()]).any())
    src = np.asarray(g["src_demo_inds"][()]).tolist() if "src_demo_inds" in g else None
    return {"success": success, "src_demo_inds": src, "attrs": attrs}


def read_demo(path: str | os.PathLike, demo: int | str) -> DemoRecord:
    """One demo's record (see the module doc), or a DatasetError naming the file, demo and field."""
    path = str(path)
    with open_dataset(path) as f:
        name = _demo_name(path, f, demo)
        g = f["data"][name]
        where = f"data/{name}"
        for key in ("actions", "states"):
            if key not in g:
                raise DatasetError(f"{path}: {where}/{key}: missing (not a robomimic demo)")
        if "datagen_info" not in g:
            raise DatasetError(f"{path}: {where}/datagen_info: missing; `hybridgen view` logs the eef path, "
                               f"object poses and labels from it; {_PREPARE_HINT}")
        dg, n = g["datagen_info"], len(g["actions"])
        for key in (*_PER_STEP, "object_poses"):
            if key not in dg:
                raise DatasetError(f"{path}: {where}/datagen_info/{key}: missing; {_PREPARE_HINT}")
        pose = {k: _per_step(path, f"{where}/datagen_info/{k}", dg[k][()], n, (4, 4)) for k in _PER_STEP[:2]}
        sig = dg.get("subtask_term_signals", {})
        env_args = _env_args(path, f)
        return DemoRecord(
            file=path, name=name, eef_pose=pose["eef_pose"], target_pose=pose["target_pose"],
            gripper=_per_step(path, f"{where}/datagen_info/gripper_action", dg["gripper_action"][()], n, (1,))[:, 0],
            object_poses={k: _per_step(path, f"{where}/datagen_info/object_poses/{k}", dg["object_poses"][k][()], n,
                                       (4, 4)) for k in dg["object_poses"]},
            signals={k: _per_step(path, f"{where}/datagen_info/subtask_term_signals/{k}", sig[k][()], n, (1,))[:, 0]
                     for k in sig},
            states=np.asarray(g["states"][()]), model_xml=_attr_str(g.attrs.get("model_file", "")),
            fps=_fps(path, env_args), task=env_args.get("hybridgen_task"),
            env_kwargs=dict(env_args.get("env_kwargs") or {}),
            pose_labels=(_labels(path, f"{where}/datagen_info/pose_labels", dg["pose_labels"][()], n)
                         if "pose_labels" in dg else None),
            images=_stored_images(path, g, where, n), info=_info(g),
        )


def _stored_images(path: str, g: Any, where: str, n: int) -> dict[str, np.ndarray]:
    obs = g.get("obs")
    out: dict[str, np.ndarray] = {}
    for cam in CAMERAS:
        if obs is None or image_key(cam) not in obs:
            continue
        arr = obs[image_key(cam)]
        if arr.ndim != 4 or arr.shape[0] != n or arr.shape[-1] != 3:
            raise DatasetError(f"{path}: {where}/obs/{image_key(cam)}: shape {arr.shape}; expected ({n}, H, W, 3)")
        out[cam] = np.asarray(arr[()], dtype=np.uint8)
    return out


# ------------------------------------------------------------------------------------- keypoints
def place_keypoints(keypoints: Sequence[Keypoint], demo: DemoRecord, where: str = "--keypoints") -> np.ndarray:
    """(T, K, 3) world positions: each keypoint through its body's stored pose at each step."""
    missing = [k for k in keypoints if not k.on_hand and k.body not in demo.object_poses]
    if missing:
        k = missing[0]
        raise DatasetError(f"{where}: keypoint {k.index} is on {k.body!r}, but {demo.file}: data/{demo.name}/"
                           f"datagen_info/object_poses has only {sorted(demo.object_poses)}")
    out = np.empty((len(demo), len(keypoints), 3))
    for t in range(len(demo)):
        poses = {END_EFFECTOR: demo.eef_pose[t], **{b: p[t] for b, p in demo.object_poses.items()}}
        out[t] = world_points(keypoints, poses)
    return out


# ------------------------------------------------------------------------------------------ frames
def camera_frames(demo: DemoRecord, render: int | None = None,
                  task: str | None = None) -> tuple[dict[str, np.ndarray], str]:
    """The frames to log and where they came from: the stored images, else renders at ``render`` px.

    ``render`` given renders even when the file has images (e.g. a larger size than stored).
    """
    if render is None and demo.images:
        h, w = next(iter(demo.images.values())).shape[1:3]
        return demo.images, f"stored obs ({', '.join(image_key(c) for c in demo.images)}, {h}x{w})"
    size = DEFAULT_RENDER if render is None else render
    return _render(demo, size, task or demo.task), f"rendered at {size}x{size} from the stored states"


def _render(demo: DemoRecord, size: int, task: str | None) -> dict[str, np.ndarray]:
    from ..segmentation.replay import replay
    from ..sim import make_env

    if not task:
        raise ConfigError(f"{demo.file}: env_args has no 'hybridgen_task' to render frames with; pass --task")
    env = make_env(task, **demo.env_kwargs)
    try:
        out = {c: np.empty((len(demo), size, size, 3), dtype=np.uint8) for c in CAMERAS}
        for t in replay(env, demo.states, demo.model_xml):
            for c in CAMERAS:
                out[c][t] = env.render(c, size, size).rgb
        return out
    finally:
        env.close()


# ----------------------------------------------------------------------------------------- logging
def _info_text(demo: DemoRecord, frames: str, keypoints: Sequence[Keypoint]) -> str:
    lines = [f"# {Path(demo.file).name}: {demo.name}", "", f"- steps: {len(demo)} at {demo.fps:g} Hz",
             f"- success: {demo.info['success']}", f"- source demos per subtask (src_demo_inds): "
             f"{demo.info['src_demo_inds']}", f"- camera frames: {frames}",
             f"- objects: {', '.join(sorted(demo.object_poses)) or 'none'}",
             f"- subtask signals: {', '.join(sorted(demo.signals)) or 'none'}",
             f"- pose labels: {'yes' if demo.pose_labels is not None else 'none (run `hybridgen analyze`)'}"]
    lines += [f"- keypoint {k.index}: {k.name or '?'} on {k.body} at {list(k.point)}" for k in keypoints]
    lines += [f"- attr {k}: {v}" for k, v in demo.info["attrs"].items()]
    return "\n".join(lines)


def _log_static(rr: Any, rec: Any, demo: DemoRecord, frames: str, keypoints: Sequence[Keypoint]) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("demo", rr.TextDocument(_info_text(demo, frames, keypoints), media_type=rr.MediaType.MARKDOWN),
            static=True)
    rec.log("world/eef_path", rr.LineStrips3D([demo.eef_pose[:, :3, 3]], colors=[[255, 140, 0]]), static=True)
    rec.log("world/target_path", rr.LineStrips3D([demo.target_pose[:, :3, 3]], colors=[[90, 90, 255]]), static=True)


def _log_step(rr: Any, rec: Any, demo: DemoRecord, t: int, frames: dict[str, np.ndarray],
              keypoints: Sequence[Keypoint], kp_world: np.ndarray | None) -> None:
    rec.set_time("step", sequence=t)
    rec.set_time("time", duration=t / demo.fps)
    rec.log("world/eef", rr.Points3D([demo.eef_pose[t, :3, 3]], colors=[[255, 140, 0]], radii=0.01))
    rec.log("world/target", rr.Points3D([demo.target_pose[t, :3, 3]], colors=[[90, 90, 255]], radii=0.007))
    for name, poses in demo.object_poses.items():
        rec.log(f"world/objects/{name}", rr.Transform3D(translation=poses[t, :3, 3], mat3x3=poses[t, :3, :3]))
    if kp_world is not None:
        rec.log("world/keypoints", rr.Points3D(kp_world[t], radii=0.008, class_ids=[k.index for k in keypoints],
                                               labels=[f"{k.index}: {k.name or k.body}" for k in keypoints]))
    for cam, arr in frames.items():
        rec.log(f"camera/{cam}", rr.Image(arr[t]))
    rec.log("action/gripper", rr.Scalars(float(demo.gripper[t])))
    for name, values in demo.signals.items():
        rec.log(f"signals/{name}", rr.Scalars(float(values[t])))
    if demo.pose_labels is not None:
        label = demo.pose_labels[t]
        rec.log("labels/pose_label", rr.Scalars(LABEL_VALUE[label]))
        if t == 0 or demo.pose_labels[t - 1] != label:
            rec.log("labels/segments", rr.TextLog(f"{label} from step {t}"))


def write_recording(out: Path, demo: DemoRecord, frames: dict[str, np.ndarray], source: str,
                    keypoints: Sequence[Keypoint] = (), kp_world: np.ndarray | None = None) -> None:
    """Log ``demo`` into ``out`` through a file sink only (nothing spawns a viewer or connects)."""
    rr = require_package("rerun", "view", "rerun-sdk")
    rec = rr.RecordingStream("hybridgen_view", recording_id=f"{Path(demo.file).name}/{demo.name}")
    rec.save(str(out))
    with rec:
        _log_static(rr, rec, demo, source, keypoints)
        for t in range(len(demo)):
            _log_step(rr, rec, demo, t, frames, keypoints, kp_world)
        rec.flush()
    rec.disconnect()


def export_rerun(path: str | os.PathLike, demo: int | str, out: str | os.PathLike,
                 keypoints: str | os.PathLike | None = None, render: int | None = None,
                 task: str | None = None) -> ViewResult:
    """Write demo ``demo`` of ``path`` as the rerun recording ``out`` (see the module doc)."""
    if render is not None and render < 8:
        raise ConfigError(f"--render {render}: expected an image size of at least 8 pixels")
    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"--out {out}: is a folder; expected a .rrd file path")
    require_package("rerun", "view", "rerun-sdk")
    record = read_demo(path, demo)
    kps = read_proposal(keypoints) if keypoints is not None else ()  # keypoint 0 rides with the eef
    kp_world = place_keypoints(kps, record, str(keypoints)) if kps else None
    frames, source = camera_frames(record, render, task)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    try:
        write_recording(tmp, record, frames, source, kps, kp_world)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return ViewResult(out, record.name, len(record), source, len(kps))
