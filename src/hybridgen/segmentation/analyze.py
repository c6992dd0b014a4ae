"""``hybridgen analyze``: label every source demo D/R and store the task's constraint program.

Offline (the default) labels come from physics; with a live VLM each demo's video is
rendered from its stored states, interpolated 10x, analysed, and the answered seconds are
mapped back to steps. Either way the labels land in ``datagen_info/pose_labels`` and the
constraint program in the file's ``data`` attributes, so generation reads one file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..constraints import ConstraintProgram, load_program
from ..constraints.store import save_program
from ..errors import SegmentationError
from ..keypoints.command import SceneKeypoints
from ..keypoints.serialize import write_record
from ..sim import make_env
from ..tasks import get_task
from ..vlm.backend import VLMBackend
from ..vlm.registry import make_backend
from ..vlm.media import INTERPOLATION_FACTOR, Image, Video
from ..vlm.manual import WrittenRequest, write_index, write_request
from ..vlm.segments import VideoSegment, video_segments
from ..vlm.tasks import analyze_video, constraint_request, propose_constraints, video_request
from .boundaries import subtask_segments
from .labels import label_summary, labels_from_spans, spans, write_pose_labels
from .labels_file import read_labels_file
from .physics import DemoRecord, PhysicsLabelConfig, label_from_physics, label_subtasks
from .replay import DEFAULT_FPS, contact_masks, model_extents, render_demo_video
from .shapes import Box, family_extents
from .subtasks import probe_objects, subtask_probes


@dataclass(frozen=True)
class TaskObjects:
    """Which objects the labeller looks at: (held, target) pairs and graspable objects."""

    family: str
    pairs: list[tuple[str, str]]
    graspable: list[str]


def task_objects(task) -> TaskObjects:  # noqa: ANN001 - hybridgen.tasks.TaskSpec
    """From the task spec: (object held in subtask k, subtask k's reference) pairs, movable objects."""
    pairs: list[tuple[str, str]] = []
    for k, sub in enumerate(task.subtasks):
        held = task.held_in(k)
        if held and (held, sub.object_ref) not in pairs:
            pairs.append((held, sub.object_ref))
    graspable = list(task.movable) or [h for h, _ in pairs]
    return TaskObjects(task.family, pairs, graspable)


@dataclass
class DemoAnalysis:
    name: str
    labels: np.ndarray
    method: str
    detail: dict = field(default_factory=dict)
    video: Video | None = field(default=None, repr=False)  # what a live VLM watched (before 10x)


def _extents(objs: TaskObjects, env, record: DemoRecord, task) -> dict[str, Box]:  # noqa: ANN001
    names = sorted({*objs.graspable, *(o for p in objs.pairs for o in p), *probe_objects(task)})
    if env is not None and record.states is not None:
        return model_extents(env, names, record.states[0], record.model_xml)
    return family_extents(objs.family)


def physics_labels(record: DemoRecord, task, cfg: PhysicsLabelConfig | None = None,  # noqa: ANN001
                   env=None) -> DemoAnalysis:  # noqa: ANN001
    """Offline labels; with ``env`` and stored states, model extents and MuJoCo contacts refine them.

    A record with subtask term signals is labelled per subtask (:func:`label_subtasks`);
    one without falls back to the (held, target) pair test.
    """
    cfg = cfg or PhysicsLabelConfig()
    objs = task_objects(task)
    extents = _extents(objs, env, record, task)
    contacts = None
    if env is not None and record.states is not None:
        contacts = contact_masks(env, record.states, objs.pairs, cfg.contact_margin, record.model_xml)
    method = "physics+contacts" if contacts is not None else "physics"
    if record.signals:
        probes = subtask_probes(record, task, cfg)
        labels = label_subtasks(record, probes, extents, cfg, contacts)
        detail = {"pairs": objs.pairs, "subtasks": [(p.start, p.end) for p in probes]}
        return DemoAnalysis(record.name, labels, method, detail)
    labels = label_from_physics(record, objs.pairs, extents, cfg, objs.graspable, contacts)
    return DemoAnalysis(record.name, labels, method, {"pairs": objs.pairs})


def vlm_labels(record: DemoRecord, task, backend: VLMBackend, env, *, fps: float = DEFAULT_FPS,  # noqa: ANN001
               factor: int = INTERPOLATION_FACTOR, height: int = 256, width: int = 256) -> DemoAnalysis:
    """Labels from a VLM watching the demo's agentview video."""
    if record.states is None:
        raise SegmentationError(f"{record.name}: no stored states to render the video from")
    video = render_demo_video(env, record.states, fps, model_xml=record.model_xml, height=height, width=width)
    result = analyze_video(backend, video, len(record), task=task.name, factor=factor)
    labels = labels_from_spans(len(record), result.steps)
    detail = {"seconds": result.seconds, "steps": result.steps, "video_s": result.video_duration_s,
              "cached": result.response.cached, "cache_key": result.response.key}
    return DemoAnalysis(record.name, labels, f"vlm:{backend.name}:{backend.model}", detail, video)


def analyze_file(path: str | os.PathLike, task, backend: VLMBackend | None = None, *,  # noqa: ANN001
                 env=None, cfg: PhysicsLabelConfig | None = None, write: bool = True,  # noqa: ANN001
                 demos: list[str] | None = None, video_size: tuple[int, int] = (256, 256)) -> list[DemoAnalysis]:
    """Label the demos of a source file (all, or ``demos``) and optionally write the labels."""
    records = read_records(path, demos)
    out = []
    for rec in records:
        if backend is None or backend.offline:
            out.append(physics_labels(rec, task, cfg, env))
        else:
            if env is None:
                raise SegmentationError("a live VLM needs a simulator env to render the demo videos")
            out.append(vlm_labels(rec, task, backend, env, height=video_size[0], width=video_size[1]))
    if write:
        write_pose_labels(path, {a.name: a.labels for a in out})
    return out


def read_records(path: str | os.PathLike, demos: list[str] | None = None) -> list[DemoRecord]:
    """The demos of a source file in demo order (all, or ``demos``)."""
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise SegmentationError(f"{path}: no 'data' group (not a robomimic dataset)")
        names = demos or sorted(f["data"].keys(), key=lambda n: int(n.rsplit("_", 1)[-1]) if n[-1].isdigit() else 0)
        return [DemoRecord.from_group(f["data"][n], n) for n in names]


def file_labels(path: str | os.PathLike, labels_file: str | os.PathLike, write: bool = True) -> list[DemoAnalysis]:
    """Labels a user supplied (``--labels``, see :mod:`.labels_file`), checked against the demos and written."""
    records = read_records(path)
    labels = read_labels_file(labels_file, {r.name: len(r) for r in records})
    if write:
        write_pose_labels(path, labels)
    return [DemoAnalysis(r.name, labels[r.name], "file", {"file": str(labels_file)}) for r in records]


def format_table(analyses: list[DemoAnalysis]) -> str:
    """Per-demo table: steps, D share, method and the D/R spans."""
    rows = [f"{'demo':<10} {'steps':>5} {'D%':>4}  {'method':<18} spans"]
    for a in analyses:
        n = len(a.labels)
        share = 100.0 * float((a.labels == b"D").sum()) / max(1, n)
        sp = " ".join(f"{k}[{s}:{e})" for k, s, e in spans(a.labels))
        rows.append(f"{a.name:<10} {n:>5} {share:>4.0f}  {a.method:<18} {sp}")
    return "\n".join(rows)


@dataclass(frozen=True)
class AnalysisResult:
    """What ``analyze_sources`` labelled and stored."""

    path: str
    analyses: list[DemoAnalysis]
    program: object  # hybridgen.constraints.program.ConstraintProgram
    program_out: str | None = None

    def report(self) -> str:
        """The span table and where the labels and the program were stored."""
        where = f" and {self.program_out}" if self.program_out else ""
        return (f"{format_table(self.analyses)}\nlabels written to {self.path} (datagen_info/pose_labels); constraint "
                f"program {self.program.origin} with {self.program.num_stages} stages stored in {self.path}{where}")


def analyze_sources(src: str | os.PathLike, task_name: str, *, vlm: str = "offline", model: str | None = None,
                    cache_dir: str | None = None, base_url: str | None = None, contacts: bool = False,
                    program_out: str | os.PathLike | None = None, cfg: PhysicsLabelConfig | None = None,
                    keypoint_image: Callable[[object], np.ndarray] | np.ndarray | None = None,
                    env_factory: Callable[[str], object] | None = None, labels_file: str | os.PathLike | None = None,
                    program_file: str | os.PathLike | None = None,
                    video_size: tuple[int, int] = (256, 256)) -> AnalysisResult:
    """Label ``src`` and store its constraint program; raises the stage's typed error on failure.

    ``keypoint_image`` (array, or function of the env returning one) is the annotated scene
    for a live constraint query; ``contacts`` replays states for MuJoCo contact refinement.
    ``labels_file`` / ``program_file``: labels and a program a user wrote or pasted from a chat
    model, checked like a model's answer; whatever they do not give is asked of ``vlm``.
    """
    task = get_task(task_name)
    backend = make_backend(vlm, model, cache_dir=cache_dir, base_url=base_url)
    live = not backend.offline
    env = None
    if (contacts and labels_file is None) or (live and (labels_file is None or program_file is None)):
        env = (env_factory or make_env)(task_name)
    analyses = (file_labels(src, labels_file) if labels_file is not None
                else analyze_file(src, task, backend, env=env, cfg=cfg, video_size=video_size))
    if program_file is not None:
        program = load_program(program_file)
    else:
        video, segments = _query_video(src, env, analyses, live, video_size, task)
        program = _ask_program(backend, task, env, keypoint_image, video, segments)
    save_program(src, program)
    if program_out is not None:
        with open(program_out, "w") as fh:
            fh.write(program.source_text)
    return AnalysisResult(str(src), analyses, program, str(program_out) if program_out else None)


def _scene_image(keypoint_image, env) -> Image | None:  # noqa: ANN001 - array or f(env) -> array
    image = keypoint_image(env) if callable(keypoint_image) else keypoint_image
    return Image(np.asarray(image, dtype=np.uint8)) if image is not None else None


def query_segments(record: DemoRecord, task, video: Video) -> tuple[VideoSegment, ...]:  # noqa: ANN001 - TaskSpec
    """The subtask segments of ``record`` on its video, for the constraint query.

    From the subtask boundaries generation uses (term signals, no random offsets); a record
    without term signals has none to show, so the query goes without segments.
    """
    if not record.signals:
        return ()
    spans = subtask_segments(record, task)
    return video_segments(video, spans, [(s.description or s.object_ref, s.object_ref) for s in task.subtasks])


def _query_video(src, env, analyses: list[DemoAnalysis], live: bool, size: tuple[int, int],  # noqa: ANN001
                 task) -> tuple[Video | None, tuple[VideoSegment, ...]]:  # noqa: ANN001
    """The first demo's video and subtask segments for the constraint query (video rendered when
    its labels came from a file)."""
    if not live:
        return None, ()
    first = read_records(src)[0]
    if analyses and analyses[0].video is not None:
        video = analyses[0].video
    elif first.states is None:
        raise SegmentationError(f"{first.name}: no stored states to render the video from")
    else:
        video = render_demo_video(env, first.states, DEFAULT_FPS, model_xml=first.model_xml, height=size[0],
                                  width=size[1])
    return video, query_segments(first, task, video)


def _ask_program(backend: VLMBackend, task, env, keypoint_image, video: Video | None,  # noqa: ANN001
                 segments: tuple[VideoSegment, ...]) -> ConstraintProgram:
    return propose_constraints(backend, task.name, task.description, image=_scene_image(keypoint_image, env),
                               video=video, segments=segments).program


def write_prompts(src: str | os.PathLike, task_name: str, out_dir: str | os.PathLike, *,
                  keypoint_image: Callable[[object], np.ndarray] | np.ndarray | None = None,
                  env_factory: Callable[[str], object] | None = None, height: int = 256,
                  width: int = 256, scene: Callable[[object], SceneKeypoints] | None = None,
                  ) -> tuple[list[WrittenRequest], str]:
    """Write every request a live analysis of ``src`` sends (prompts, keypoint image, videos) to ``out_dir``.

    For a user without an API key: ask any model with these files, then give the answers
    back with ``--constraints`` and ``--labels`` (a template of the latter is written too).
    Nothing is sent and nothing is stored in ``src``. Returns the requests and the index path.
    ``scene`` (instead of ``keypoint_image``) extracts the keypoints the image shows; their
    numbered list is written as ``keypoints.json``, for ``run --keypoints``.
    """
    task = get_task(task_name)
    env = (env_factory or make_env)(task_name)
    written, lengths, videos = [], {}, []
    records = read_records(src)
    if not records:
        raise SegmentationError(f"{src}: no demos to write prompts for")
    for rec in records:
        if rec.states is None:
            raise SegmentationError(f"{rec.name}: no stored states to render the video from")
        video = render_demo_video(env, rec.states, DEFAULT_FPS, model_xml=rec.model_xml, height=height, width=width)
        written.append(write_request(video_request(video, task=task.name), out_dir, f"video_analysis_{rec.name}"))
        lengths[rec.name] = len(rec)
        videos.append(video)
    kps = scene(env) if scene is not None else None
    if kps is not None:
        write_record(Path(out_dir, KEYPOINTS_FILE), kps.record)
    image = Image(np.asarray(kps.image, dtype=np.uint8)) if kps is not None else _scene_image(keypoint_image, env)
    req = constraint_request(task.name, task.description, image, videos[0], query_segments(records[0], task, videos[0]))
    written.append(write_request(req, out_dir, "constraints"))
    timing = {"fps": DEFAULT_FPS, "factor": INTERPOLATION_FACTOR}
    template = {"units": "seconds", "video": timing,
                "demos": {n: f"<paste the model's answer to video_analysis_{n} here>" for n in lengths}}
    Path(out_dir, LABELS_TEMPLATE).write_text(json.dumps(template, indent=1), encoding="utf-8")
    index = write_index(out_dir, written, task=task.name, source=str(src), steps=lengths, video=timing,
                        answers={"labels": LABELS_TEMPLATE, "constraints": "a .py file or the pasted answer"},
                        **({"keypoints": KEYPOINTS_FILE} if kps is not None else {}))
    return written, str(index)


LABELS_TEMPLATE = "labels.template.json"
KEYPOINTS_FILE = "keypoints.json"


__all__ = ["DemoAnalysis", "TaskObjects", "AnalysisResult", "analyze_sources", "analyze_file", "file_labels", "format_table",
           "label_summary", "physics_labels", "query_segments", "read_records", "task_objects", "vlm_labels",
           "write_prompts"]
