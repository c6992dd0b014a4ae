"""``hybridgen run``: sources -> analysis -> keypoints -> stage 1 -> stage 2, resumable per stage.

Every stage writes its own file in the run directory; a rerun skips what is complete and
continues what is partial (the generators resume by attempt index).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path

from ..constraints import load_program
from ..constraints.bundled import available_families, bundled_program_text
from ..constraints.program import parse_program
from ..constraints.renumber import renumber_program
from ..constraints.store import load_stored_program
from ..dataset.hdf5 import DatasetWriter, load_sources
from ..errors import ConfigError, GenerationError, HybridGenError, TaskError
from ..keypoints.command import SceneKeypoints, annotated_scene, source_scene
from ..keypoints.bundled import bundled_keypoints
from ..keypoints.named import resolve_named
from ..keypoints.serialize import read_proposal
from ..options import option
from ..planning import PathPlanner, PlannerConfig
from ..segmentation.analyze import analyze_sources
from ..sim import make_env
from ..sources.collect import collect
from ..tasks import get_task
from ..vlm.registry import BACKENDS
from .backends import ParallelConfig
from .config import EXECUTION_MODES, ExecutionConfig, GenerationConfig
from .generate import GenStats, generate
from .replan import ReplanContext
from .selection import STRATEGIES, TIES

METHODS = ("hybridgen", "mimicgen")


@dataclass(frozen=True)
class RunConfig:
    """The whole pipeline; the fields are ``hybridgen run``'s options."""

    task: str = option("square_d0", "task variant to generate for")
    out: str = option("out/run", "run directory (a rerun resumes)")
    source: str | None = option(None, "an existing source file (default: collect --sources demos)")
    source_task: str | None = option(None, "where sources are collected (default: the family's d0)")
    sources: int = option(10, "source demos to collect")
    stage1: int = option(50, "stage-1 demos (replanned by the constrained planner)")
    num: int = option(1000, "final demos")
    vlm: str = option("offline", "who labels D/R and writes the constraint program", choices=BACKENDS)
    vlm_model: str | None = option(None, "model name for --vlm gemini|openai")
    vlm_base_url: str | None = option(None, "endpoint for --vlm openai (any OpenAI-compatible server: vLLM, Ollama...) "
                                            "or gemini; default: OPENAI_BASE_URL, else the service's own")
    vlm_cache: str | None = option(None, "directory of cached VLM answers")
    constraints: str | None = option(None, "a constraint program you wrote or pasted from a chat model (.py, or the "
                                           "whole answer with its fences and prose); checked like a model's answer "
                                           "and used instead of asking --vlm for one")
    labels: str | None = option(None, "D/R labels JSON (demo -> a model's answer, intervals in seconds of the "
                                      "`analyze --print-prompt` video, or a D/R string) used instead of --vlm's")
    keypoints: str | None = option(None, "the numbered keypoints --constraints was written against (the "
                                         "keypoints.json `analyze --print-prompt` wrote); default: extracted in the "
                                         "source scene")
    method: str = option("hybridgen", "hybridgen (two stages) or mimicgen (the baseline)", choices=METHODS)
    no_vlm: bool = option(False, "ablation (b): R runs by linear interpolation instead of the planner")
    selection: str = option("grt", "HybridGen's source selection (MimicGen keeps nearest_object)",
                          choices=tuple(STRATEGIES))
    seed: int = option(0, "base seed (stage 2 uses seed + 1)")
    symmetry: bool = option(False, "both stages carry segments in the reference object's symmetric frame that turns "
                                   "the hand least (the task's declared n-fold symmetry; in neither paper)")
    snap_boundaries: bool = option(False, "both stages end a subtask where the expert (D) run its boundary falls in "
                                          "ends, so a release and lift stay with their own object (in neither paper)")
    selection_ties: str = option("first", "both stages: candidates tied at the k-th nearest source (a fixed "
                                          "reference object ties them all): first (the first k by index, MimicGen's "
                                          "argsort) or all (draw among every tied one; in neither paper)",
                                 choices=TIES)
    max_attempts_factor: float = option(6.0, "give up on a stage after this many attempts per wanted demo")
    progress: bool = option(True, "progress bar with live success rate")
    workers: int = option(1, "attempt processes per stage and for collecting sources "
                             "(with --ray: Ray actors; 0: one per cluster CPU)")
    ray: str | None = option(None, "run each stage's attempts on this existing Ray cluster: ADDRESS or auto "
                                   "(see `hybridgen generate --ray`)")
    execution: ExecutionConfig = field(default_factory=ExecutionConfig, metadata={
        "help": "execution extras, the same for either method (default: paper, nothing added)", "modes": EXECUTION_MODES})
    planner: PlannerConfig = field(default_factory=PlannerConfig, metadata={"prefix": "planner_"})

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"method={self.method!r}: expected one of {METHODS}")
        if self.sources <= 0 or self.stage1 <= 0 or self.num <= 0:
            raise ConfigError(f"sources={self.sources}, stage1={self.stage1}, num={self.num}: expected positive")
        if self.selection_ties not in TIES:
            raise ConfigError(f"selection_ties={self.selection_ties!r}: expected one of {TIES}")
        if self.selection not in STRATEGIES:
            raise ConfigError(f"selection={self.selection!r}: expected one of {tuple(STRATEGIES)}")
        if self.vlm not in BACKENDS:
            raise ConfigError(f"vlm={self.vlm!r}: expected one of {BACKENDS}")
        ParallelConfig(self.workers, self.ray)  # the same check as generate's


def _collect_sources(cfg: RunConfig, path: Path) -> None:
    task = get_task(cfg.task)
    src_task = cfg.source_task or (f"{task.family}_d0" if _known(f"{task.family}_d0") else task.name)
    env = make_env(src_task)
    writer = DatasetWriter(path, env.env_args())
    collect(env, cfg.sources, seed=cfg.seed, on_demo=writer.add, workers=max(1, cfg.workers) if not cfg.ray else 1)
    writer.close()
    env.close()


def _known(name: str) -> bool:
    try:
        get_task(name)
        return True
    except TaskError:
        return False


def prepare_sources(cfg: RunConfig, run_dir: Path) -> Path:
    """DIR/source.hdf5: collected, or a copy of the user's file (theirs is never modified)."""
    path = run_dir / "source.hdf5"
    if path.exists():
        return path
    tmp = run_dir / "source.tmp.hdf5"
    tmp.unlink(missing_ok=True)
    shutil.rmtree(str(tmp) + ".parts", ignore_errors=True)
    if cfg.source:
        shutil.copyfile(cfg.source, tmp)
    else:
        _collect_sources(cfg, tmp)
    os.replace(tmp, path)
    return path


def analysis_needed(cfg: RunConfig, src: Path) -> bool:
    """Whether labels and program must be (re)made: missing, or given by the user (applied on every run)."""
    if cfg.constraints is not None or cfg.labels is not None:
        return True
    return load_stored_program(src) is None or not all("pose_labels" in s.extra for s in load_sources(src))


def analyze_run_sources(cfg: RunConfig, src: Path, image=None) -> None:  # noqa: ANN001 - (H, W, 3) array or None
    """D/R labels and the constraint program, stored in DIR/source.hdf5.

    Skipped when both are present, unless the user gave ``--constraints`` / ``--labels``:
    those are applied on every run (what they leave out is asked again; ``--vlm-cache`` makes
    that free).
    """
    if not analysis_needed(cfg, src):
        return
    first = load_sources(src)[0]
    if cfg.vlm == "offline":
        image = None
    elif image is None:  # the keypoint image of the run's one extraction, when the caller has it
        image = partial(annotated_scene, first.states[0], first.model_xml)
    analyze_sources(src, cfg.task, vlm=cfg.vlm, model=cfg.vlm_model, cache_dir=cfg.vlm_cache, base_url=cfg.vlm_base_url,
                    keypoint_image=image, labels_file=cfg.labels, program_file=cfg.constraints)


def is_bundled(program, family: str) -> bool:  # noqa: ANN001 - a ConstraintProgram or None
    """Whether ``program`` is the family's bundled (hand-written) one: decided by its text, never by the
    stored ``origin`` attribute, which a file's author controls."""
    if program is None or family not in available_families():
        return False
    return program.source_text.strip() == bundled_program_text(family).strip()


def oracle_program(cfg: RunConfig, src: Path) -> bool:
    """Whether the run's program is (or, once analysed offline, will be) the family's bundled one."""
    family = get_task(cfg.task).family
    if family not in available_families():
        return False
    stored = load_stored_program(src) if src.exists() else None
    if stored is not None:
        return is_bundled(stored, family) and cfg.constraints is None
    return cfg.vlm == "offline" and cfg.constraints is None


def keypoint_scene(cfg: RunConfig, run_dir: Path, src: Path) -> SceneKeypoints:
    """The run's one keypoint extraction: source demo 0's first frame, written as DIR/keypoints.{png,json}.

    The image is what a model is shown; the planner places the same numbered list in every
    new scene through the keypoints' body frames, so keypoint i is one physical point throughout.
    """
    first = load_sources(src)[0]
    family = get_task(cfg.task).family
    named = bundled_keypoints(family) if oracle_program(cfg, src) else None
    env = make_env(cfg.task)
    try:
        scene = {"task": cfg.task, "scene": {"source": str(src), "demo": first.name, "step": 0}}
        sk = source_scene(first.states[0], first.model_xml, env, scene, named)
    finally:
        env.close()
    sk.write(run_dir / "keypoints.png", run_dir / "keypoints.json")
    return sk


def keypoint_context(cfg: RunConfig, run_dir: Path, src: Path) -> ReplanContext:
    """Keypoints and program for the planner: ``--keypoints``, else DIR/keypoints.json (extracted when missing)."""
    kp_json = run_dir / "keypoints.json"
    if cfg.keypoints is None and not kp_json.exists():
        keypoint_scene(cfg, run_dir, src)
    program = load_stored_program(src)
    planner = None
    if not cfg.no_vlm:
        planner = hybrid_planner(cfg.planner)
    keypoints = list(read_proposal(cfg.keypoints or kp_json))
    family = get_task(cfg.task).family
    if is_bundled(program, family):
        record = json.loads(Path(cfg.keypoints or kp_json).read_text())
        program, keypoints = _renumbered(program, keypoints, record, family)
    if program is not None:
        program.check_keypoints(len(keypoints))
    return ReplanContext(program, keypoints, planner)


def _renumbered(program, keypoints: list, record: dict, family: str):  # noqa: ANN001, ANN202 - ConstraintProgram
    """The bundled program rewritten to the run's numbering: its named keypoints resolved onto the
    extraction (the mapping keypoints.json stored, else resolved now and the unmatched appended)."""
    stored = record.get("named_mapping")
    if stored is not None:
        mapping = {int(k): int(v) for k, v in stored.items()}
    else:
        keypoints, mapping, _ = resolve_named(keypoints, bundled_keypoints(family))
    text = renumber_program(program.source_text, mapping)
    return parse_program(text, f"{program.origin}; renumbered to the run's keypoints"), keypoints


def _stage(cfg: RunConfig, sources, gen: GenerationConfig, out: Path, ctx=None) -> GenStats:
    env = make_env(cfg.task)
    try:
        return generate(env, sources, gen, out, resume=True, progress=cfg.progress, ctx=ctx, workers=cfg.workers,
                        ray=cfg.ray)
    finally:
        env.close()


def hybrid_planner(cfg: PlannerConfig | None = None) -> PathPlanner:
    """The path planner of HybridGen's stage 1."""
    return PathPlanner(cfg or PlannerConfig())


def hybrid_generation(base: GenerationConfig, selection: str = "grt",
                      execution: ExecutionConfig | None = None) -> GenerationConfig:
    """HybridGen's generator on top of ``base``: Eq. 4 transforms and a source per subtask."""
    ex = execution if execution is not None else base.execution
    return replace(base, transform="grasp_relative", selection=selection, select_src_per_subtask=True, execution=ex)


def run_pipeline(cfg: RunConfig) -> dict:
    """Run (or resume) every stage; returns and writes DIR/run.json with each stage's stats.

    run.json is written after every stage and when a stage fails (with ``"error"``), so a failed
    run still says what was attempted and why plans and attempts failed.
    """
    run_dir = Path(cfg.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    summary: dict = {"config": asdict(cfg), "execution": asdict(cfg.execution)}
    try:
        _run_stages(cfg, run_dir, summary)
    except HybridGenError as exc:
        summary["error"] = f"{type(exc).__name__}: {exc}"
        _write_summary(run_dir, summary)
        raise
    _write_summary(run_dir, summary)
    return summary


def _run_stages(cfg: RunConfig, run_dir: Path, summary: dict) -> None:
    """Every stage in order, each one's stats added to ``summary`` (and written) as it ends."""
    if cfg.constraints is not None:
        load_program(cfg.constraints)  # a bad file fails before sources are collected
    src = prepare_sources(cfg, run_dir)
    summary["source"] = str(src)
    base = GenerationConfig(task=cfg.task, num=cfg.num, seed=cfg.seed, execution=cfg.execution, symmetry=cfg.symmetry,
                            snap_boundaries=cfg.snap_boundaries, selection_ties=cfg.selection_ties)
    if cfg.method == "mimicgen":
        gen = replace(base, max_attempts=_cap(cfg, cfg.num))
        st = _stage(cfg, load_sources(src), gen, run_dir / "mimicgen.hdf5")
        summary["mimicgen"] = {"file": str(run_dir / "mimicgen.hdf5"), **st.as_dict()}
        return
    image = None
    if analysis_needed(cfg, src) or not (run_dir / "keypoints.json").exists():
        image = keypoint_scene(cfg, run_dir, src).image  # one extraction: the model's image, the planner's list
    analyze_run_sources(cfg, src, image)
    ctx = keypoint_context(cfg, run_dir, src)
    summary["analysis"] = analysis_origins(cfg, ctx, oracle_program(cfg, src))
    hyb = hybrid_generation(base, cfg.selection, cfg.execution)
    s1 = replace(hyb, num=cfg.stage1, replan="linear" if cfg.no_vlm else "planner", max_attempts=_cap(cfg, cfg.stage1))
    st1 = _stage(cfg, load_sources(src), s1, run_dir / "stage1.hdf5", ctx)
    summary["stage1"] = {"file": str(run_dir / "stage1.hdf5"), **st1.as_dict()}
    _write_summary(run_dir, summary)
    if st1.successes == 0:
        raise GenerationError(f"stage 1 produced no successful demos in {st1.attempts} attempts; "
                              f"{_why(st1)}; see {run_dir / 'run.json'}")
    s2 = replace(hyb, num=cfg.num, replan="none", seed=cfg.seed + 1, max_attempts=_cap(cfg, cfg.num))
    st2 = _stage(cfg, load_sources(run_dir / "stage1.hdf5"), s2, run_dir / "stage2.hdf5")
    summary["stage2"] = {"file": str(run_dir / "stage2.hdf5"), **st2.as_dict()}


def analysis_origins(cfg: RunConfig, ctx: ReplanContext, oracle: bool) -> dict:
    """Where labels, program and keypoints came from: the offline path is an oracle, and says so."""
    origin = ctx.program.origin if ctx.program is not None else None
    labels = (f"file {cfg.labels}" if cfg.labels else "physics oracle (simulator state, no model)" if cfg.vlm == "offline"
              else f"vlm {cfg.vlm}")
    kps = cfg.keypoints or "extracted in the source scene (keypoints.json)"
    if oracle:
        kps += "; the bundled program's hand-placed keypoints resolved onto them (unmatched ones appended: named_added)"
    return {"labels": labels, "program": f"{origin} (hand-written, bundled)" if oracle else origin, "keypoints": kps}


def _why(st: GenStats) -> str:
    """The most frequent attempt failure and planner failure, for an error message."""
    top = max(st.failure_reasons.items(), key=lambda kv: kv[1], default=None)
    plan = max(st.planner_failure_reasons.items(), key=lambda kv: kv[1], default=None)
    out = f"most attempts: {top[0]!r} ({top[1]}x)" if top else "no attempt finished"
    out += f"; planner failed {st.planner_failures} of {st.planner_calls} calls"
    return out + (f", most: {plan[0]!r} ({plan[1]}x)" if plan else "")


def _write_summary(run_dir: Path, summary: dict) -> None:
    tmp = run_dir / "run.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, default=str))
    os.replace(tmp, run_dir / "run.json")


def _cap(cfg: RunConfig, wanted: int) -> int:
    return max(1, int(round(cfg.max_attempts_factor * wanted)))
