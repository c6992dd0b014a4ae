"""Collect source demonstrations with a task's scripted expert; keep only successes.

Attempt ``k`` is a pure function of (task, seed, k): its scene seed, expert style and settle
steps all derive from them, so ``workers`` processes give the same demos, in the same order,
as one. The caller's ``on_demo`` (the file writer) runs here, once per demo, in attempt order.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from ..dataset.record import Episode, Recorder
from ..errors import ConfigError, SimError, SourceError, TaskError
from ..execution import execute
from ..options import option
from ..sim.interface import Simulator
from .expert import Phase, Style, run_phases
from .assembly_expert import three_piece_phases
from .cleanup_expert import hammer_cleanup_phases, mug_cleanup_phases
from .coffee_prep_expert import coffee_prep_phases
from .fine_expert import coffee_phases, threading_phases
from .nut_assembly_expert import nut_assembly_phases
from .square_expert import square_phases

PhaseScript = Callable[[Simulator, np.random.Generator], Iterator[Phase]]
EXPERTS: dict[str, PhaseScript] = {
    "square": square_phases,
    "threading": threading_phases,
    "coffee": coffee_phases,
    "three_piece_assembly": three_piece_phases,
    "hammer_cleanup": hammer_cleanup_phases,
    "mug_cleanup": mug_cleanup_phases,
    "nut_assembly": nut_assembly_phases,
    "coffee_preparation": coffee_prep_phases,
}


@dataclass
class CollectStats:
    attempts: int = 0
    successes: int = 0
    sim_errors: int = 0

    def as_dict(self) -> dict:
        rate = self.successes / self.attempts if self.attempts else 0.0
        return {"attempts": self.attempts, "successes": self.successes, "failed": self.attempts - self.successes - self.sim_errors,
                "sim_errors": self.sim_errors, "success_rate": rate}


def expert_for(env: Simulator) -> PhaseScript:
    try:
        return EXPERTS[env.task.family]
    except KeyError:
        raise TaskError(f"no scripted expert for task family {env.task.family!r} (task {env.task.name})") from None


def collect_one(env: Simulator, seed: int, cameras=(), settle: int = 0) -> Episode:
    """One scripted attempt from scene ``seed``; the episode says whether it succeeded."""
    rng = np.random.default_rng(seed + 7919)
    env.reset(seed)
    rec = Recorder(env, cameras=cameras)
    style = Style.sample(rng)
    run_phases(env, expert_for(env)(env, rng), style, rng, rec)
    # a few still steps after success, as a teleoperator lets go and waits
    for _ in range(settle if rec.success_any else 0):
        execute(env, rec, np.array([0, 0, 0, 0, 0, 0, -1.0]))
    ep = rec.episode
    ep.attrs["seed"] = seed
    ep.success = rec.success_any and env.is_success()
    return ep


@dataclass(frozen=True)
class CollectConfig:
    """``hybridgen collect``'s options besides the task, ``-n`` and the output file."""

    seed: int = option(0, "base seed: attempt k plays scene seed * 100003 + k")
    max_attempts: int | None = option(None, "give up after this many attempts (default: 5 n + 10)")
    workers: int = option(1, "attempt processes; the same demos for any number (attempts are independent)")

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError(f"workers={self.workers}: expected >= 1")
        if self.max_attempts is not None and self.max_attempts < 1:
            raise ConfigError(f"max_attempts={self.max_attempts}: expected >= 1")


def attempt(env: Simulator, seed: int, k: int, cameras=()) -> Episode | None:
    """Attempt ``k`` of a collection with base ``seed``; None where the simulator failed."""
    try:
        return collect_one(env, seed * 100003 + k, cameras=cameras, settle=int(np.random.default_rng(k).integers(3, 10)))
    except SimError:  # simulator instabilities are counted, not fatal
        return None


_WORKER: dict = {}


def _worker_init(task: str, cameras) -> None:  # noqa: ANN001 - camera specs as collect takes them
    from ..sim import make_env

    _WORKER.update(env=make_env(task), cameras=cameras)


def _worker_attempt(seed: int, k: int) -> Episode | None:
    return attempt(_WORKER["env"], seed, k, _WORKER["cameras"])


def _pooled(task: str, seed: int, limit: int, cameras, workers: int) -> Iterator[Episode | None]:  # noqa: ANN001
    """Attempts ``0..limit-1`` in ``workers`` spawned processes (each builds its own simulator), in order.

    At most ``2 * workers`` run ahead of the consumer, so stopping at the n-th success wastes
    little; what is still queued is cancelled when the caller closes the iterator.
    """
    pool = ProcessPoolExecutor(workers, mp.get_context("spawn"), _worker_init, (task, tuple(cameras)))
    pending: deque[Future] = deque()
    nxt = 0
    try:
        while nxt < limit or pending:
            while nxt < limit and len(pending) < 2 * workers:
                pending.append(pool.submit(_worker_attempt, seed, nxt))
                nxt += 1
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _attempts(env: Simulator, seed: int, limit: int, cameras, workers: int) -> Iterator[Episode | None]:  # noqa: ANN001
    if workers > 1:
        return _pooled(env.task.name, seed, limit, cameras, workers)
    return (attempt(env, seed, k, cameras) for k in range(limit))


def collect(
    env: Simulator, n: int, seed: int = 0, max_attempts: int | None = None, cameras=(), on_demo=None,
    workers: int = 1,
) -> tuple[list[Episode], CollectStats]:
    """Collect ``n`` successful demos; failed attempts are counted, not kept.

    ``workers`` > 1 runs attempts in that many processes, each on ``make_env(env.task.name)``
    (``env`` itself then only names the task); the demos, their order and the stats are the
    serial run's.
    """
    if n < 1:
        raise ConfigError(f"n={n}: expected >= 1 demos")
    CollectConfig(seed, max_attempts, workers)  # the same checks as the CLI's
    stats = CollectStats()
    demos: list[Episode] = []
    stream = _attempts(env, seed, max_attempts or 5 * n + 10, cameras, workers)
    try:
        for ep in stream:
            stats.attempts += 1
            if ep is None:
                stats.sim_errors += 1
                continue
            if ep.success:
                stats.successes += 1
                demos.append(ep)
                if on_demo is not None:
                    on_demo(ep)
                if len(demos) >= n:
                    break
    finally:
        stream.close()
    if len(demos) < n:
        raise SourceError(f"collected only {len(demos)} of {n} successful demos in {stats.attempts} attempts")
    return demos, stats
