"""Generation benchmark: MimicGen-faithful success rates and overhead over the physics floor.

For each variant: collect (or reuse) 10 source demos on the family's D0 variant, run N generation attempts,
then step the simulator through the same number of steps with the precomputed actions of
the generated demos (the physics floor, same env, same run). Prints a table and ends with
``RESULT square_d0=<rate> square_d1=<rate> square_d2=<rate> overhead=<ratio>``.

    python bench/generation.py --attempts 100 [--task square_d0 ...] [--sources FILE]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hybridgen.config import GenerationConfig
from hybridgen.dataset.hdf5 import DatasetWriter, load_sources
from hybridgen.generation.attempt import attempt_seed, run_attempt
from hybridgen.sim import SimState, make_env
from hybridgen.sources.collect import collect

PUBLISHED = {  # MimicGen paper, human sources (../shared/notes/mimicgen.md)
    "square_d0": 73.7, "square_d1": 48.9, "square_d2": 31.8,
    "threading_d0": 51.0, "threading_d1": 39.2, "threading_d2": 21.6,
    "coffee_d0": 78.2, "coffee_d1": 63.5, "coffee_d2": 27.7,
    "three_piece_assembly_d0": 35.6, "three_piece_assembly_d1": 35.5, "three_piece_assembly_d2": 31.3,
    "hammer_cleanup_d0": 47.6, "hammer_cleanup_d1": 20.4, "mug_cleanup_d0": 29.5, "mug_cleanup_d1": 17.0,
    "coffee_preparation_d0": 53.2, "coffee_preparation_d1": 36.1, "nut_assembly_d0": 50.0,
}
REAL_MIMICGEN_S_PER_ATTEMPT = {"square_d0": 4.8, "square_d1": 5.3}  # measured here (robosuite 1.4.1)


def _sources(path: str | None, seed: int, task: str):
    """The given file, or 10 fresh scripted demos on the task family's D0 variant."""
    if path:
        return load_sources(path), path
    from hybridgen.tasks import get_task

    tmp = Path(tempfile.mkdtemp()) / "src.hdf5"
    env = make_env(f"{get_task(task).family}_d0")
    w = DatasetWriter(tmp, env.env_args())
    collect(env, 10, seed=seed, on_demo=w.add)
    w.close()
    return load_sources(tmp), str(tmp)


def _floor(env, episodes) -> float:
    """Seconds to step the same env through the same actions (reset from each stored start)."""
    t = 0.0
    for states, actions, xml in episodes:
        env.set_state(SimState(flat=states[0], model_xml=xml))
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        t += time.perf_counter() - t0
    return t


def bench_task(task: str, sources, attempts: int, seed: int) -> dict:
    env = make_env(task)
    cfg = GenerationConfig(task=task, num=attempts, seed=seed)
    ok, steps, episodes = 0, 0, []
    t0 = time.perf_counter()
    for i in range(attempts):
        r = run_attempt(env, sources, cfg, attempt_seed(seed, i))
        ok += r.success
        steps += r.steps
        ep = r.episode
        episodes.append((np.asarray(ep.states), np.asarray(ep.actions), ep.model_xml))
    gen_s = time.perf_counter() - t0
    floor_s = _floor(env, episodes)
    env.close()
    return {"task": task, "rate": ok / attempts, "attempts": attempts, "steps": steps, "gen_s": gen_s, "floor_s": floor_s}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attempts", type=int, default=100)
    p.add_argument("--task", action="append", default=None)
    p.add_argument("--sources", default=None, help="source file (default: collect 10 on square_d0)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    tasks = args.task or ["square_d0", "square_d1", "square_d2"]
    families = {t.rsplit("_d", 1)[0] for t in tasks}
    if len(families) > 1 and not args.sources:
        raise SystemExit(f"tasks of several families {sorted(families)}: run one family per call (sources are per family)")
    sources, src_path = _sources(args.sources, args.seed, tasks[0])
    print(f"sources: {len(sources)} demos from {src_path}; {args.attempts} attempts per task; cpu count {os.cpu_count()}")
    rows = [bench_task(t, sources, args.attempts, args.seed) for t in tasks]
    hdr = f"{'task':<11} {'success %':>9} {'MimicGen %':>10} {'s/attempt':>9} {'real MG s/att':>13} {'steps/s':>8} {'overhead':>8}"
    print(hdr)
    print("-" * len(hdr))
    total_gen = total_floor = 0.0
    for r in rows:
        spa = r["gen_s"] / r["attempts"]
        real = REAL_MIMICGEN_S_PER_ATTEMPT.get(r["task"])
        print(
            f"{r['task']:<11} {100 * r['rate']:>9.1f} {PUBLISHED.get(r['task'], float('nan')):>10.1f} {spa:>9.2f} "
            f"{(f'{real:.1f}' if real else '-'):>13} {r['steps'] / r['gen_s']:>8.1f} {r['gen_s'] / r['floor_s']:>8.2f}"
        )
        total_gen += r["gen_s"]
        total_floor += r["floor_s"]
    overhead = total_gen / total_floor
    parts = " ".join(f"{r['task']}={r['rate']:.3f}" for r in rows)
    print(f"RESULT {parts} overhead={overhead:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
