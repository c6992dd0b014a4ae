"""The generation loop: attempts until ``num`` successes, written as they happen, resumable."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from collections import Counter, deque
from concurrent.futures import ProcessPoolExecutor
from typing import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .config import GenerationConfig
from ..dataset.hdf5 import DatasetWriter, SourceDemo
from ..errors import GenerationError, SimError
from ..sim import Simulator, make_env
from .attempt import AttemptResult, attempt_seed, run_attempt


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
    planner_calls: int = 0
    planner_failures: int = 0
    planner_seconds: float = 0.0
    planner_failure_reasons: dict[str, int] = field(default_factory=dict)  # why plans fell back to the source path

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


@dataclass
class _Outcome:
    """One attempt index, whatever happened: the result (None after repeated sim errors)."""

    index: int
    result: AttemptResult | None
    sim_errors: int
    seconds: float
    planner: tuple[int, int, float]
    planner_reasons: dict[str, int] = field(default_factory=dict)


def _attempt(env: Simulator, sources, cfg: GenerationConfig, index: int, cameras, ctx) -> _Outcome:
    """Attempt ``index`` with simulator-error retries (retries use neighbouring seeds)."""
    t0 = time.perf_counter()
    before = ctx.snapshot() if ctx is not None else (0, 0, 0.0)
    reasons_before = dict(ctx.reasons) if ctx is not None else {}
    result, errors = None, 0
    for retry in range(cfg.max_sim_retries + 1):
        try:
            result = run_attempt(env, sources, cfg, attempt_seed(cfg.seed, index) + retry, cameras, ctx)
            break
        except SimError:
            errors += 1
    after = ctx.snapshot() if ctx is not None else (0, 0, 0.0)
    planner = tuple(a - b for a, b in zip(after, before))
    reasons = {k: n - reasons_before.get(k, 0) for k, n in (ctx.reasons.items() if ctx is not None else ())}
    return _Outcome(index, result, errors, time.perf_counter() - t0, planner, {k: n for k, n in reasons.items() if n})


_WORKER: dict = {}


def _worker_init(task: str, sources, cfg: GenerationConfig, cameras, ctx) -> None:
    _WORKER.update(env=make_env(task), sources=sources, cfg=cfg, cameras=cameras, ctx=ctx)


def _worker_run(index: int) -> _Outcome:
    w = _WORKER
    return _attempt(w["env"], w["sources"], w["cfg"], index, w["cameras"], w["ctx"])


def _outcomes(env, sources, cfg, start: int, cameras, ctx, workers: int) -> Iterator[_Outcome]:
    """Outcomes in attempt order from ``start`` on; ``workers`` > 1 runs them in processes."""
    if workers <= 1:
        i = start
        while True:
            yield _attempt(env, sources, cfg, i, cameras, ctx)
            i += 1
    pool = ProcessPoolExecutor(workers, mp.get_context("spawn"), _worker_init, (env.task.name, sources, cfg, cameras, ctx))
    pending: deque = deque()
    nxt = start
    try:
        while True:
            while len(pending) < 2 * workers:
                pending.append(pool.submit(_worker_run, nxt))
                nxt += 1
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def generate(
    env: Simulator,
    sources: list[SourceDemo],
    cfg: GenerationConfig,
    out: str | os.PathLike,
    resume: bool = False,
    cameras=(),
    progress: bool = True,
    ctx=None,
    workers: int = 1,
) -> GenStats:
    """Run attempts until ``cfg.num`` successes or ``cfg.max_attempts`` attempts.

    Every success is journaled immediately (see :class:`DatasetWriter`) and the stats JSON
    is rewritten atomically after each attempt, so a killed run resumes exactly where it
    stopped: the attempt index, not the RNG state, is what is persisted. Attempts are pure
    functions of (config, index), so ``workers`` processes give the same demos as one.
    """
    if not sources:
        raise GenerationError("no source demos given")
    out = Path(out)
    stats = _load_progress(out, resume, cfg)
    writer = DatasetWriter(out, env.env_args())
    stats.successes = writer.total
    reasons = Counter(stats.failure_reasons)
    bar = _progress_bar(progress, cfg.num, stats.successes)
    stream = _outcomes(env, sources, cfg, stats.next_attempt, cameras, ctx, workers)
    t_wall = time.perf_counter() - stats.seconds
    try:
        while stats.successes < cfg.num and (cfg.max_attempts is None or stats.attempts < cfg.max_attempts):
            oc = next(stream)
            _account(stats, oc, reasons, writer, bar)
            stats.seconds = time.perf_counter() - t_wall
            _write_json_atomic(stats_path(out), stats.as_dict())
            if bar is not None:
                bar.set_postfix(attempts=stats.attempts, rate=f"{100 * stats.rate:.1f}%")
    finally:
        stream.close()
        writer.close()
        _write_json_atomic(stats_path(out), stats.as_dict())
        if bar is not None:
            bar.close()
    return stats


def _account(stats: GenStats, oc: _Outcome, reasons: Counter, writer: DatasetWriter, bar) -> None:
    stats.next_attempt = oc.index + 1
    stats.sim_errors += oc.sim_errors
    stats.planner_calls += oc.planner[0]
    stats.planner_failures += oc.planner[1]
    stats.planner_seconds += oc.planner[2]
    for why, n in oc.planner_reasons.items():
        stats.planner_failure_reasons[why] = stats.planner_failure_reasons.get(why, 0) + n
    if oc.result is None:
        return
    stats.attempts += 1
    stats.env_steps += oc.result.steps
    if oc.result.success:
        oc.result.episode.attrs["attempt"] = oc.index
        writer.add(oc.result.episode)
        stats.successes += 1
        if bar is not None:
            bar.update(1)
    else:
        reasons[oc.result.reason] += 1
    stats.failure_reasons = dict(reasons)


def _progress_bar(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="successes", unit="demo", dynamic_ncols=True)
