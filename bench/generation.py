"""Generation benchmark: MimicGen-faithful success rates and overhead over the physics floor.

For each variant: collect (or reuse) 10 source demos on the family's D0 variant, run N generation attempts,
then step the simulator through the same number of steps with the precomputed actions of
the generated demos (the physics floor, same env, same run). With ``--osc both`` (default) each
variant runs twice, stepped by robosuite's own controller loop and by the fast OSC path (the
default, ``hybridgen.sim.fast_osc``), and the two runs' demos are compared bit for bit. Prints a
table and ends with ``RESULT square_d0=<rate> ... overhead=<ratio> steps_per_s=<robosuite path>
steps_per_s_fast=<fast path> cpu_steps_per_s[_fast]=... fast_speedup=<ratio> fast_identical=<0|1>``
(rates and overhead: the default, fast path; steps_per_s: env steps per wall second of generation,
cpu_steps_per_s: per CPU second of this process, i.e. per core whatever else runs on the machine;
fast_speedup: the CPU-second ratio).

    python bench/generation.py --attempts 100 [--task square_d0 ...] [--sources FILE] [--osc both|fast|robosuite]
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


def bench_task(task: str, sources, attempts: int, seed: int, fast_osc: bool = True) -> dict:
    env = make_env(task, fast_osc=fast_osc)
    env.reset(seed)
    env.step(np.zeros(7))  # untimed: loads (or, first time on a machine, compiles) the fast path's numba kernel
    cfg = GenerationConfig(task=task, num=attempts, seed=seed)
    ok, steps, episodes = 0, 0, []
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(attempts):
        r = run_attempt(env, sources, cfg, attempt_seed(seed, i))
        ok += r.success
        steps += r.steps
        ep = r.episode
        episodes.append((np.asarray(ep.states), np.asarray(ep.actions), ep.model_xml))
    gen_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    floor_s = _floor(env, episodes)
    env.close()
    return {"task": task, "osc": "fast" if fast_osc else "robosuite", "rate": ok / attempts, "attempts": attempts,
            "steps": steps, "gen_s": gen_s, "cpu_s": cpu_s, "floor_s": floor_s, "episodes": episodes}


def _same_demos(a: dict, b: dict) -> bool:
    """Both runs wrote the same actions and states, bit for bit."""
    return len(a["episodes"]) == len(b["episodes"]) and all(
        np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(a["episodes"], b["episodes"]))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attempts", type=int, default=100)
    p.add_argument("--task", action="append", default=None)
    p.add_argument("--sources", default=None, help="source file (default: collect 10 on square_d0)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--osc", choices=("both", "fast", "robosuite"), default="both",
                   help="step with the fast OSC path, robosuite's own loop, or both (compared)")
    args = p.parse_args()
    tasks = args.task or ["square_d0", "square_d1", "square_d2"]
    families = {t.rsplit("_d", 1)[0] for t in tasks}
    if len(families) > 1 and not args.sources:
        raise SystemExit(f"tasks of several families {sorted(families)}: run one family per call (sources are per family)")
    sources, src_path = _sources(args.sources, args.seed, tasks[0])
    print(f"sources: {len(sources)} demos from {src_path}; {args.attempts} attempts per task; cpu count {os.cpu_count()}")
    modes = {"both": (False, True), "fast": (True,), "robosuite": (False,)}[args.osc]
    runs = {(t, m): bench_task(t, sources, args.attempts, args.seed, fast_osc=m) for t in tasks for m in modes}
    hdr = (f"{'task':<11} {'osc':<9} {'success %':>9} {'MimicGen %':>10} {'s/attempt':>9} {'real MG s/att':>13} "
           f"{'steps/s':>8} {'steps/cpu-s':>11} {'overhead':>8}")
    print(hdr)
    print("-" * len(hdr))
    for r in runs.values():
        spa = r["gen_s"] / r["attempts"]
        real = REAL_MIMICGEN_S_PER_ATTEMPT.get(r["task"])
        print(
            f"{r['task']:<11} {r['osc']:<9} {100 * r['rate']:>9.1f} {PUBLISHED.get(r['task'], float('nan')):>10.1f} "
            f"{spa:>9.2f} {(f'{real:.1f}' if real else '-'):>13} {r['steps'] / r['gen_s']:>8.1f} "
            f"{r['steps'] / r['cpu_s']:>11.1f} {r['gen_s'] / r['floor_s']:>8.2f}"
        )
    main_mode = modes[-1]  # the fast path when it ran (the default), else robosuite's
    rows = [runs[(t, main_mode)] for t in tasks]
    overhead = sum(r["gen_s"] for r in rows) / sum(r["floor_s"] for r in rows)
    parts = " ".join(f"{r['task']}={r['rate']:.3f}" for r in rows)
    def rate(m: bool, clock: str) -> float:
        return sum(runs[(t, m)]["steps"] for t in tasks) / sum(runs[(t, m)][clock] for t in tasks)

    extra = ""
    for m, suffix in ((False, ""), (True, "_fast")):
        if m in modes:
            extra += f" steps_per_s{suffix}={rate(m, 'gen_s'):.1f} cpu_steps_per_s{suffix}={rate(m, 'cpu_s'):.1f}"
    if len(modes) == 2:
        same = all(_same_demos(runs[(t, False)], runs[(t, True)]) for t in tasks)
        speedup = rate(True, "cpu_s") / rate(False, "cpu_s")
        print(f"fast OSC / robosuite: {speedup:.2f}x env steps per CPU-second of generation "
              f"({rate(True, 'gen_s') / rate(False, 'gen_s'):.2f}x wall); demos {'bit-identical' if same else 'DIFFER'}")
        extra += f" fast_speedup={speedup:.3f} fast_identical={int(same)}"
    print(f"RESULT {parts} overhead={overhead:.3f}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
