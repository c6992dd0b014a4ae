"""Collect source demonstrations with a task's scripted expert; keep only successes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from ..dataset.record import Episode, Recorder
from ..errors import SimError, SourceError, TaskError
from ..execution import execute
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


def collect(
    env: Simulator, n: int, seed: int = 0, max_attempts: int | None = None, cameras=(), on_demo=None
) -> tuple[list[Episode], CollectStats]:
    """Collect ``n`` successful demos; failed attempts are counted, not kept."""
    limit = max_attempts or 5 * n + 10
    stats = CollectStats()
    demos: list[Episode] = []
    for k in range(limit):
        if len(demos) >= n:
            break
        stats.attempts += 1
        try:
            ep = collect_one(env, seed * 100003 + k, cameras=cameras, settle=int(np.random.default_rng(k).integers(3, 10)))
        except SimError:  # simulator instabilities are counted, not fatal
            stats.sim_errors += 1
            continue
        if ep.success:
            stats.successes += 1
            demos.append(ep)
            if on_demo is not None:
                on_demo(ep)
    if len(demos) < n:
        raise SourceError(f"collected only {len(demos)} of {n} successful demos in {stats.attempts} attempts")
    return demos, stats
