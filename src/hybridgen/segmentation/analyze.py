"""``hybridgen analyze``: label every source demo D/R and store the task's constraint program.

Offline (the default) labels come from physics; with a live VLM each demo's video is
rendered from its stored states, interpolated 10x, analysed, and the answered seconds are
mapped back to steps. Either way the labels land in ``datagen_info/pose_labels`` and the
constraint program in the file's ``data`` attributes, so generation reads one file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import h5py
import numpy as np

from ..constraints.store import save_program
from ..errors import SegmentationError
from ..sim import make_env
from ..tasks import get_task
from ..vlm.backend import VLMBackend
from ..vlm.registry import make_backend
from ..vlm.media import INTERPOLATION_FACTOR, Image, Video
from ..vlm.tasks import analyze_video, propose_constraints
from .labels import label_summary, labels_from_spans, spans, write_pose_labels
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
    with h5py.File(path, "r") as f:
        if "data" not in f:
            raise SegmentationError(f"{path}: no 'data' group (not a robomimic dataset)")
        names = demos or sorted(f["data"].keys(), key=lambda n: int(n.rsplit("_", 1)[-1]) if n[-1].isdigit() else 0)
        records = [DemoRecord.from_group(f["data"][n], n) for n in names]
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
                    env_factory: Callable[[str], object] | None = None) -> AnalysisResult:
    """Label ``src`` and store its constraint program; raises the stage's typed error on failure.

    ``keypoint_image`` (array, or function of the env returning one) is the annotated scene
    for a live constraint query; ``contacts`` replays states for MuJoCo contact refinement.
    """
    task = get_task(task_name)
    backend = make_backend(vlm, model, cache_dir=cache_dir, base_url=base_url)
    env = None
    if contacts or not backend.offline:
        env = (env_factory or make_env)(task_name)
    analyses = analyze_file(src, task, backend, env=env, cfg=cfg)
    image = keypoint_image(env) if callable(keypoint_image) else keypoint_image
    img = Image(np.asarray(image, dtype=np.uint8)) if image is not None else None
    proposal = propose_constraints(backend, task.name, task.description, image=img, video=analyses[0].video)
    save_program(src, proposal.program)
    if program_out is not None:
        with open(program_out, "w") as fh:
            fh.write(proposal.program.source_text)
    return AnalysisResult(str(src), analyses, proposal.program, str(program_out) if program_out else None)


__all__ = ["DemoAnalysis", "TaskObjects", "AnalysisResult", "analyze_sources", "analyze_file", "format_table", "label_summary",
           "physics_labels", "task_objects", "vlm_labels"]
