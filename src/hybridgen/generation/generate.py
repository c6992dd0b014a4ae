"""The generation loop: attempts until ``num`` successes, written as they happen, resumable."""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..config import GenerationConfig
from ..dataset.hdf5 import DatasetWriter, SourceDemo
from ..errors import GenerationError, SimError
from ..sim.env import SimEnv
from .attempt import attempt_seed, run_attempt


@dataclass
class GenStats:
    task: str
    selection: str
    attempts: int = 0
    successes: int = 0
    sim_errors: int = 0
    env_steps: int = 0
    seconds: float = 0.0
    next_attempt: int = 0
    failure_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.successes / self.attempts if self.attempts else 0.0

    def as_dict(self) -> dict:
        d = asdict(self)
        d["success_rate"] = self.rate
        d["seconds_per_attempt"] = self.seconds / self.attempts if self.attempts else 0.0
        d["env_steps_per_second"] = self.env_steps / self.seconds if self.seconds else 0.0
        return d


def _write_json_atomic(path: Path, obj: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2))
    os.replace(tmp, path)


def stats_path(out: str | os.PathLike) -> Path:
    return Path(str(out) + ".stats.json")


def _load_progress(out: Path, resume: bool, cfg: GenerationConfig) -> GenStats:
    sp = stats_path(out)
    exists = out.exists() or Path(str(out) + ".parts").exists()
    if exists and not resume:
        raise GenerationError(f"{out} already exists; pass --resume to continue it or choose another --out")
    if resume and sp.exists():
        d = json.loads(sp.read_text())
        if d.get("task") != cfg.task:
            raise GenerationError(f"{sp}: was generated for task {d.get('task')!r}, not {cfg.task!r}")
        keep = {k: d[k] for k in GenStats.__dataclass_fields__ if k in d}
        return GenStats(**keep)
    return GenStats(task=cfg.task, selection=cfg.selection)


def generate(
    env: SimEnv,
    sources: list[SourceDemo],
    cfg: GenerationConfig,
    out: str | os.PathLike,
    resume: bool = False,
    cameras=(),
    progress: bool = True,
    ctx=None,
) -> GenStats:
    """Run attempts until ``cfg.num`` successes or ``cfg.max_attempts`` attempts.

    Every success is journaled immediately (see :class:`DatasetWriter`) and the stats JSON
    is rewritten atomically after each attempt, so a killed run resumes exactly where it
    stopped: the attempt index, not the RNG state, is what is persisted.
    """
    if not sources:
        raise GenerationError("no source demos given")
    out = Path(out)
    stats = _load_progress(out, resume, cfg)
    writer = DatasetWriter(out, env.env_args())
    stats.successes = writer.total
    reasons = Counter(stats.failure_reasons)
    bar = _progress_bar(progress, cfg.num, stats.successes)
    try:
        while stats.successes < cfg.num and (cfg.max_attempts is None or stats.attempts < cfg.max_attempts):
            t0 = time.perf_counter()
            result = None
            for retry in range(cfg.max_sim_retries + 1):
                seed = attempt_seed(cfg.seed, stats.next_attempt) + retry
                try:
                    result = run_attempt(env, sources, cfg, seed, cameras, ctx)
                    break
                except SimError:
                    stats.sim_errors += 1
            stats.next_attempt += 1
            stats.seconds += time.perf_counter() - t0
            if result is None:
                continue
            stats.attempts += 1
            stats.env_steps += result.steps
            if result.success:
                result.episode.attrs["attempt"] = stats.next_attempt - 1
                writer.add(result.episode)
                stats.successes += 1
                if bar is not None:
                    bar.update(1)
            else:
                reasons[result.reason] += 1
            stats.failure_reasons = dict(reasons)
            _write_json_atomic(stats_path(out), stats.as_dict())
            if bar is not None:
                bar.set_postfix(attempts=stats.attempts, rate=f"{100 * stats.rate:.1f}%")
    finally:
        writer.close()
        _write_json_atomic(stats_path(out), stats.as_dict())
        if bar is not None:
            bar.close()
    return stats


def _progress_bar(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="successes", unit="demo", dynamic_ncols=True)
