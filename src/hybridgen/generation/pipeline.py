"""``hybridgen run``: sources -> analysis -> keypoints -> stage 1 -> stage 2, resumable per stage.

Every stage writes its own file in the run directory; a rerun skips what is complete and
continues what is partial (the generators resume by attempt index).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from ..config import GenerationConfig
from ..dataset.hdf5 import DatasetWriter, load_sources
from ..errors import ConfigError, GenerationError, TaskError
from ..tasks import get_task
from .generate import GenStats, generate
from .replan import ReplanContext

METHODS = ("hybridgen", "mimicgen")


@dataclass(frozen=True)
class RunConfig:
    """The whole pipeline; the fields are ``hybridgen run``'s options."""

    task: str = "square_d0"
    out: str = "out/run"
    source: str | None = None  # an existing source file; default: collect ``sources`` demos
    source_task: str | None = None  # where sources are collected (default: the family's d0)
    sources: int = 10
    stage1: int = 50
    num: int = 1000
    vlm: str = "offline"
    vlm_model: str | None = None
    vlm_cache: str | None = None
    method: str = "hybridgen"
    no_vlm: bool = False  # ablation (b): R runs by linear interpolation instead of the planner
    selection: str = "grt"
    seed: int = 0
    max_attempts_factor: float = 6.0  # give up on a stage after this many attempts per wanted demo
    progress: bool = True
    workers: int = 1  # attempt processes per stage

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"method={self.method!r}: expected one of {METHODS}")
        if self.sources <= 0 or self.stage1 <= 0 or self.num <= 0:
            raise ConfigError("sources, stage1 and num must be positive")


def _collect_sources(cfg: RunConfig, path: Path) -> None:
    from ..sim import make_env
    from ..sources.collect import collect

    task = get_task(cfg.task)
    src_task = cfg.source_task or (f"{task.family}_d0" if _known(f"{task.family}_d0") else task.name)
    env = make_env(src_task)
    writer = DatasetWriter(path, env.env_args())
    collect(env, cfg.sources, seed=cfg.seed, on_demo=writer.add)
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


def analyze_sources(cfg: RunConfig, src: Path) -> None:
    """D/R labels and the constraint program, stored in DIR/source.hdf5 (skipped when present)."""
    from ..constraints.store import load_stored_program
    from ..segmentation.analyze import analyze_command

    if load_stored_program(src) is not None and all("pose_labels" in s.extra for s in load_sources(src)):
        return
    from functools import partial

    from ..keypoints.command import annotated_scene

    first = load_sources(src)[0]
    image = None if cfg.vlm == "offline" else partial(annotated_scene, first.states[0], first.model_xml)
    out = io.StringIO()
    rc = analyze_command(src, cfg.task, vlm=cfg.vlm, model=cfg.vlm_model, cache_dir=cfg.vlm_cache, out=out,
                         keypoint_image=image)
    if rc != 0:
        raise GenerationError(f"analysis of {src} failed:\n{out.getvalue()}")


def keypoint_context(cfg: RunConfig, run_dir: Path, src: Path) -> ReplanContext:
    """Keypoints and program for the planner; also writes DIR/keypoints.{png,json}."""
    from ..constraints.store import load_stored_program
    from ..keypoints.command import run_keypoints
    from ..keypoints.serialize import read_proposal

    kp_json = run_dir / "keypoints.json"
    if not kp_json.exists():
        run_keypoints(cfg.task, cfg.seed, None, run_dir / "keypoints.png", kp_json)
    program = load_stored_program(src)
    planner = None
    if not cfg.no_vlm:
        planner = hybrid_planner()
    if program is not None and program.origin.startswith("offline"):
        return ReplanContext.from_bundled(get_task(cfg.task).family, program, planner)
    return ReplanContext(program, list(read_proposal(kp_json)), planner)


def _stage(cfg: RunConfig, sources, gen: GenerationConfig, out: Path, ctx=None) -> GenStats:
    from ..sim import make_env

    env = make_env(cfg.task)
    try:
        return generate(env, sources, gen, out, resume=True, progress=cfg.progress, ctx=ctx, workers=cfg.workers)
    finally:
        env.close()


# Execution settings of both HybridGen stages (square_d1 stage 2, 40 seeds, 50-demo stage-1 pool:
# 24/40 open loop; catch-up 26/40; + rigid-grasp sources, place-aware GRT and the object servo 31/40).
HYBRID_CATCH_UP = 60  # extra half-speed steps while a carried object lags its path
HYBRID_EXECUTION = dict(catch_up=HYBRID_CATCH_UP, max_grasp_drift=0.02, max_grasp_rot=15.0, grt_place_weight=1.0, servo=2.0)


# Stage 1's planner could start each solve from a seeded random detour (PlannerConfig.explore, m). On the
# ablation's sources, 0.2 raised square_d0 stage-1 path diversity 0.095 -> 0.116 m at equal stage-1 success,
# but stage 2 from such pools did worse: square_d2, 80 held-out seeds, 54/80 (0.2) and 56/80 (0.2 only with
# the hand free) vs 64/80 (0). Off.
HYBRID_EXPLORE = 0.0


def hybrid_planner():
    """The path planner of HybridGen's stage 1."""
    from ..planning import PathPlanner, PlannerConfig

    return PathPlanner(PlannerConfig(explore=HYBRID_EXPLORE))


def hybrid_generation(base: GenerationConfig, selection: str = "grt") -> GenerationConfig:
    """HybridGen's generator on top of ``base``: Eq. 4 transforms, a source per subtask, closed-loop carrying."""
    return replace(base, transform="grasp_relative", selection=selection, select_src_per_subtask=True, **HYBRID_EXECUTION)


def run_pipeline(cfg: RunConfig) -> dict:
    """Run (or resume) every stage; returns and writes DIR/run.json with each stage's stats."""
    run_dir = Path(cfg.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    src = prepare_sources(cfg, run_dir)
    base = GenerationConfig(task=cfg.task, num=cfg.num, seed=cfg.seed)
    summary: dict = {"config": asdict(cfg), "source": str(src)}
    if cfg.method == "mimicgen":
        gen = replace(base, max_attempts=_cap(cfg, cfg.num))
        st = _stage(cfg, load_sources(src), gen, run_dir / "mimicgen.hdf5")
        summary["mimicgen"] = {"file": str(run_dir / "mimicgen.hdf5"), **st.as_dict()}
    else:
        analyze_sources(cfg, src)
        ctx = keypoint_context(cfg, run_dir, src)
        hyb = hybrid_generation(base, cfg.selection)
        s1 = replace(hyb, num=cfg.stage1, replan="linear" if cfg.no_vlm else "planner", max_attempts=_cap(cfg, cfg.stage1))
        st1 = _stage(cfg, load_sources(src), s1, run_dir / "stage1.hdf5", ctx)
        summary["stage1"] = {"file": str(run_dir / "stage1.hdf5"), **st1.as_dict()}
        if st1.successes == 0:
            raise GenerationError(f"stage 1 produced no successful demos in {st1.attempts} attempts")
        s2 = replace(hyb, num=cfg.num, replan="none", seed=cfg.seed + 1, max_attempts=_cap(cfg, cfg.num))
        st2 = _stage(cfg, load_sources(run_dir / "stage1.hdf5"), s2, run_dir / "stage2.hdf5")
        summary["stage2"] = {"file": str(run_dir / "stage2.hdf5"), **st2.as_dict()}
    (run_dir / "run.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def _cap(cfg: RunConfig, wanted: int) -> int:
    return max(1, int(round(cfg.max_attempts_factor * wanted)))
