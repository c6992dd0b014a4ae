"""The generation loop: attempts until ``num`` successes, written as they happen, resumable."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .config import GenerationConfig
from ..dataset.hdf5 import DatasetWriter, SourceDemo, demo_names, open_dataset, read_env_args
from ..errors import GenerationError, SimError
from ..sim import Simulator, make_env
from ..tasks import get_task
from .attempt import AttemptResult, attempt_seed, run_attempt
from .backends import open_backend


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
    subgoal_ends: dict[str, int] = field(default_factory=dict)  # runs ending at a grasp/release: met / refined / unmet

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


def attempts_path(out: str | os.PathLike) -> Path:
    return Path(str(out) + ".attempts.jsonl")


class _AttemptLog:
    """``<out>.attempts.jsonl``: one line per attempt index, in order, appended after its demo is committed.

    With the demos' ``attempt`` attributes it is what resume reads: the last complete line is the
    last finished attempt (a torn last line is cut off); a success committed to the file whose line
    was never written (a kill between the two) is logged again from the file.
    """

    def __init__(self, path: Path):
        self.path = path
        self.lines: list[dict] = []
        good = 0
        if path.exists():
            raw = path.read_bytes()
            for line in raw.splitlines(keepends=True):
                if not line.endswith(b"\n"):
                    break
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    break
                if rec.get("attempt") != (self.lines[-1]["attempt"] + 1 if self.lines else rec.get("attempt")):
                    break
                self.lines.append(rec)
                good += len(line)
            if good != len(raw):
                with open(path, "r+b") as fh:
                    fh.truncate(good)
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def append(self, rec: dict) -> None:
        os.write(self._fd, (json.dumps(rec, sort_keys=True) + "\n").encode())
        self.lines.append(rec)

    def close(self) -> None:
        os.close(self._fd)


def _file_attempts(out: Path) -> list[int]:
    """The attempt index of every demo in ``out``, in demo order."""
    with open_dataset(out) as f:
        data = f["data"]
        return [int(data[name].attrs.get("attempt", -1)) for name in demo_names(f)]


def _load_progress(out: Path, resume: bool, cfg: GenerationConfig, env_args: dict):
    """(stats, writer, log) rebuilt from what was durably written: the file's demos and the attempt log."""
    ap = attempts_path(out)
    exists = out.exists() or ap.exists() or Path(str(out) + ".parts").exists()
    if exists and not resume:
        raise GenerationError(f"{out} already exists; pass --resume to continue it or choose another --out")
    if out.exists():
        task = read_env_args(out).get("hybridgen_task")
        if task is not None and task != cfg.task:
            raise GenerationError(f"{out}: data.attrs['env_args'] hybridgen_task is {task!r}; this run is for {cfg.task!r}")
    writer = DatasetWriter(out, env_args)
    log = _AttemptLog(ap)
    stats = GenStats(task=cfg.task, selection=cfg.selection_for(get_task(cfg.task)))
    done = _file_attempts(out)
    logged = {r["attempt"] for r in log.lines if r.get("result") == "success"}
    start = log.lines[-1]["attempt"] + 1 if log.lines else 0
    for rec in log.lines:
        _account_record(stats, rec)
    for i, n in zip(done, _lengths(out)):
        if i >= start and i not in logged:  # committed, then killed before its line
            rec = {"attempt": i, "result": "success", "steps": n, "sim_errors": 0, "planner": [0, 0, 0.0],
                   "planner_reasons": {}, "seconds": stats.seconds, "recovered": True}
            log.append(rec)
            _account_record(stats, rec)
    stats.successes = writer.total
    return stats, writer, log


def _lengths(out: Path) -> list[int]:
    with open_dataset(out) as f:
        return [int(f["data"][name].attrs["num_samples"]) for name in demo_names(f)]


def _account_record(stats: GenStats, rec: dict) -> None:
    """Fold one attempt-log line into the counters (the same sums a live run makes)."""
    stats.next_attempt = rec["attempt"] + 1
    stats.sim_errors += rec["sim_errors"]
    calls, fails, secs = rec["planner"]
    stats.planner_calls += calls
    stats.planner_failures += fails
    stats.planner_seconds += secs
    for why, n in rec["planner_reasons"].items():
        stats.planner_failure_reasons[why] = stats.planner_failure_reasons.get(why, 0) + n
    for what, n in rec.get("subgoals", {}).items():
        stats.subgoal_ends[what] = stats.subgoal_ends.get(what, 0) + n
    stats.seconds = max(stats.seconds, rec.get("seconds", 0.0))
    if rec["result"] == "sim_error":
        return
    stats.attempts += 1
    stats.env_steps += rec["steps"]
    if rec["result"] == "success":
        stats.successes += 1
    else:
        stats.failure_reasons[rec["reason"]] = stats.failure_reasons.get(rec["reason"], 0) + 1


@dataclass
class _Outcome:
    """One attempt index, whatever happened: the result (None after repeated sim errors)."""

    index: int
    result: AttemptResult | None
    sim_errors: int
    seconds: float
    planner: tuple[int, int, float]
    planner_reasons: dict[str, int] = field(default_factory=dict)
    subgoals: dict[str, int] = field(default_factory=dict)


def _delta(after: dict[str, int], before: dict[str, int]) -> dict[str, int]:
    return {k: n - before.get(k, 0) for k, n in after.items() if n - before.get(k, 0)}


def _attempt(env: Simulator, sources, cfg: GenerationConfig, index: int, cameras, ctx) -> _Outcome:
    """Attempt ``index`` with simulator-error retries (retries use neighbouring seeds)."""
    t0 = time.perf_counter()
    before = ctx.snapshot() if ctx is not None else (0, 0, 0.0)
    reasons_before = dict(ctx.reasons) if ctx is not None else {}
    subgoals_before = dict(getattr(ctx, "subgoals", {}))
    result, errors = None, 0
    for retry in range(cfg.max_sim_retries + 1):
        try:
            result = run_attempt(env, sources, cfg, attempt_seed(cfg.seed, index) + retry, cameras, ctx)
            break
        except SimError:
            errors += 1
    after = ctx.snapshot() if ctx is not None else (0, 0, 0.0)
    planner = tuple(a - b for a, b in zip(after, before))
    reasons = _delta(ctx.reasons, reasons_before) if ctx is not None else {}
    subgoals = _delta(getattr(ctx, "subgoals", {}), subgoals_before)
    return _Outcome(index, result, errors, time.perf_counter() - t0, planner, reasons, subgoals)


class _Runner:
    """Attempt index -> :class:`_Outcome`: what every backend's workers run (see :mod:`.backends`).

    Pickled once per worker without its simulator; a worker builds its own on the first attempt
    and keeps it, since building a robosuite env costs about as much as a short attempt.
    """

    def __init__(self, task: str, sources, cfg: GenerationConfig, cameras, ctx, sim: Simulator | None = None):
        self.task, self.sources, self.cfg, self.cameras, self.ctx = task, sources, cfg, cameras, ctx
        self._sim = sim

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_sim": None}

    def __call__(self, index: int) -> _Outcome:
        if self._sim is None:
            self._sim = make_env(self.task)
        return _attempt(self._sim, self.sources, self.cfg, index, self.cameras, self.ctx)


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
    ray: str | None = None,
) -> GenStats:
    """Run attempts until ``cfg.num`` successes or ``cfg.max_attempts`` attempts.

    Every success is committed to ``out`` as it happens (see :class:`DatasetWriter`), tagged with
    its attempt index, and then every attempt gets a line in ``<out>.attempts.jsonl``; a killed
    run resumes from those two, exactly once (the stats JSON is a report, never read back): the
    attempt index, not the RNG state, is what is persisted. Attempts are pure
    functions of (config, index), so ``workers`` processes, or Ray actors on the cluster at ``ray``
    (an address or ``auto``; :mod:`.backends`), give the same demos as one.
    """
    if not sources:
        raise GenerationError("no source demos given")
    out = Path(out)
    # a missing Ray or an address where nothing answers fails here, before a file is written
    backend = open_backend(_Runner(env.task.name, sources, cfg, cameras, ctx, sim=env), workers, ray)
    stats, writer, log = _load_progress(out, resume, cfg, env.env_args())
    bar = _progress_bar(progress, cfg.num, stats.successes)
    stream = backend.outcomes(stats.next_attempt)
    t_wall = time.perf_counter() - stats.seconds
    try:
        while stats.successes < cfg.num and (cfg.max_attempts is None or stats.attempts < cfg.max_attempts):
            oc = next(stream)
            rec = _record(oc, time.perf_counter() - t_wall)
            if rec["result"] == "success":
                oc.result.episode.attrs["attempt"] = oc.index
                writer.add(oc.result.episode)  # committed before its log line: resume trusts the file
                if bar is not None:
                    bar.update(1)
            log.append(rec)
            _account_record(stats, rec)
            _write_json_atomic(stats_path(out), stats.as_dict())
            if bar is not None:
                bar.set_postfix(attempts=stats.attempts, rate=f"{100 * stats.rate:.1f}%")
    finally:
        stream.close()
        writer.close()
        log.close()
        _write_json_atomic(stats_path(out), stats.as_dict())
        if bar is not None:
            bar.close()
    return stats


def _record(oc: _Outcome, seconds: float) -> dict:
    """The attempt-log line of one outcome."""
    rec = {"attempt": oc.index, "sim_errors": oc.sim_errors, "planner": list(oc.planner),
           "planner_reasons": dict(oc.planner_reasons), "seconds": seconds}
    if oc.subgoals:
        rec["subgoals"] = dict(oc.subgoals)
    if oc.result is None:
        return {**rec, "result": "sim_error"}
    rec["steps"] = oc.result.steps
    if oc.result.success:
        return {**rec, "result": "success"}
    return {**rec, "result": "failure", "reason": oc.result.reason}


def _progress_bar(enabled: bool, total: int, initial: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="successes", unit="demo", dynamic_ncols=True)
