"""Scaling: attempts per second with 1 and 2 workers, as processes and as local Ray actors, same seeds.

Runs the same attempt indices of one generation config through every backend of
``hybridgen.generation.backends`` (in-process, 1 and 2 spawned processes, 1 and 2 Ray actors on a
local 2-CPU Ray started by ``ray.init``), with the single writer appending each success to HDF5 as
``generate()`` does, and checks that every backend returned the same actions. Per setting: wall
time to the last outcome (start-up included), the steady rate after the first outcome, the
attempt's own compute time (measured inside the worker), start-up (spawn, env build, actor
creation), the per-attempt overhead over in-process (steady seconds per attempt minus
in-process's), and the driver's CPU seconds per attempt (what bounds one writer).

It then fits ``aps(N) ~= min(N * e / (t_attempt + t_overhead), 1 / t_driver)`` with the measured
constants (``e``: the 2-worker efficiency, ``aps(2) / (2 aps(1))``) and prints what it predicts for
N workers or machines; on a real cluster ``e`` is close to 1 per machine and ``t_overhead`` is the
Ray row's (plus network transfer of a demo, ~size / bandwidth).

This machine has 2 cores and other jobs may run on it: every number, the 2-worker ones above all
(two workers plus Ray's own processes compete for two cores), moves with the load; ratios come from
one run. With the kernel's autogroup scheduling (on here), Ray's workers run in Ray's own session
and so get a CPU share of their own against other jobs, while the process pool's children share
the driver's: under outside load Ray can look faster than processes for that reason alone (the
attempt's CPU seconds, measured inside the worker, are the load-free comparison). Last line ``RESULT w1_aps=<in-process> w2_aps=<2 processes> efficiency=<w2 / (2 w1)>
steps_per_s=<env steps per wall second, 2 processes>``; the rates there are steady (after the first
outcome: start-up is paid once per run, the table's wall column has it).

    .venv/bin/python bench/scaling.py [--attempts 10] [--sources FILE] [--task square_d0] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hybridgen.config import GenerationConfig
from hybridgen.dataset.hdf5 import DatasetWriter, load_sources
from hybridgen.generation.backends import LocalBackend, ProcessBackend, RayBackend
from hybridgen.generation.generate import _Runner
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect


class _CpuRunner(_Runner):
    """The attempt runner that also records the CPU seconds the attempt took in its worker: on a loaded
    machine wall time says how busy the cores were, CPU time what the attempt costs."""

    def __call__(self, index: int):  # noqa: ANN204 - an _Outcome
        c0 = time.process_time()
        oc = super().__call__(index)
        oc.cpu = time.process_time() - c0
        return oc


def _sources(path: str | None, task: str) -> tuple[list, str]:
    """The given file, or 3 fresh scripted demos (seed 7, as tests/test_reproducible.py)."""
    if path:
        return load_sources(path), path
    tmp = Path(tempfile.mkdtemp()) / "src.hdf5"
    env = make_env(task)
    w = DatasetWriter(tmp, env.env_args())
    collect(env, 3, seed=7, on_demo=w.add)
    w.close()
    env.close()
    return load_sources(tmp), str(tmp)


def _run(name: str, backend, n: int, out: Path, env_args: dict) -> dict:
    """Drive ``backend`` for ``n`` attempts through one writer, timing each outcome's arrival."""
    writer = DatasetWriter(out, env_args)
    arrivals, compute, cpu, actions = [], [], [], {}
    steps = ok = 0
    write_s = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    pids = _start_ray(backend)
    stream = backend.outcomes(0)
    try:
        for _ in range(n):
            oc = next(stream)
            arrivals.append(time.perf_counter() - t0)
            compute.append(oc.seconds)
            cpu.append(oc.cpu)
            if oc.result is None:
                continue
            steps += oc.result.steps
            actions[oc.index] = np.asarray(oc.result.episode.actions)
            if oc.result.success:
                ok += 1
                tw = time.perf_counter()
                oc.result.episode.attrs["attempt"] = oc.index
                writer.add(oc.result.episode)
                write_s += time.perf_counter() - tw
        driver_cpu = time.process_time() - c0
        extra = _rss(pids)
    finally:
        stream.close()
        writer.close()
    steady = (arrivals[-1] - arrivals[0]) / (n - 1)
    return {"name": name, "workers": getattr(backend, "workers", 1), "n": n, "wall": arrivals[-1],
            "aps": n / arrivals[-1], "steady_aps": 1 / steady, "steady": steady, "compute": statistics.fmean(compute),
            "startup": arrivals[0] - compute[0], "cpu": statistics.fmean(cpu[1:]), "steps": steps, "ok": ok, "write": write_s / n,
            "driver_cpu": (driver_cpu - (sum(cpu) if isinstance(backend, LocalBackend) else 0.0)) / n, "actions": actions, **extra}


def _start_ray(backend) -> list[int]:
    """Ray actors are started (inside the timed start-up) before the first attempt, to read their pids."""
    if not isinstance(backend, RayBackend):
        return []
    backend.start()
    return backend.worker_pids()


def _rss(pids: list[int]) -> dict:
    """Mean resident memory of the Ray actors (local cluster: their /proc entries), a per-worker cost."""
    rss = []
    for pid in pids:
        with open(f"/proc/{pid}/status") as fh:
            rss += [int(line.split()[1]) / 1024 for line in fh if line.startswith("VmRSS:")]
    return {"rss_mb": statistics.fmean(rss)} if rss else {}


def _identical(runs: list[dict]) -> bool:
    ref = runs[0]["actions"]
    return all(r["actions"].keys() == ref.keys() and all(np.array_equal(r["actions"][i], ref[i]) for i in ref)
               for r in runs[1:])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attempts", type=int, default=10, help="attempts per setting (>= 2)")
    p.add_argument("--task", default="square_d0")
    p.add_argument("--sources", default=None, help="source file (default: collect 3 scripted demos)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-ray", action="store_true", help="processes only")
    args = p.parse_args()
    if args.attempts < 2:
        raise SystemExit("--attempts: at least 2 (the steady rate is measured after the first outcome)")
    sources, src = _sources(args.sources, args.task)
    cfg = GenerationConfig(task=args.task, num=args.attempts, seed=args.seed)
    env = make_env(args.task)
    print(f"sources: {len(sources)} demos from {src}; {args.attempts} attempts of {args.task} per setting; "
          f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
    runner = _CpuRunner(args.task, sources, cfg, (), None)
    tmp = Path(tempfile.mkdtemp())
    settings = [("in-process", lambda: LocalBackend(_CpuRunner(args.task, sources, cfg, (), None, sim=env))),
                ("processes", lambda: ProcessBackend(runner, 1)), ("processes", lambda: ProcessBackend(runner, 2))]
    ray = None
    if not args.no_ray:
        import ray  # noqa: PLC0415 - the [ray] extra

        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
        settings += [("ray local", lambda: RayBackend(runner, "local", 1)), ("ray local", lambda: RayBackend(runner, "local", 2))]
    runs = []
    try:
        for i, (name, make) in enumerate(settings):
            runs.append(_run(name, make(), args.attempts, tmp / f"{i}.hdf5", env.env_args()))
    finally:
        if ray is not None:
            ray.shutdown()
    _report(runs)
    return 0


def _report(runs: list[dict]) -> None:
    base = runs[0]
    hdr = (f"{'backend':<11} {'workers':>7} {'wall s':>6} {'att/s':>6} {'steady att/s':>12} {'x in-proc':>9} "
           f"{'attempt s':>9} {'attempt cpu s':>13} {'startup s':>9} {'overhead s/att':>14} {'driver cpu s/att':>16} "
           f"{'worker MB':>9}")
    print(hdr)
    print("-" * len(hdr))
    for r in runs:
        over = f"{r['steady'] - base['steady']:.3f}" if r["workers"] == 1 else "-"
        rss = f"{r['rss_mb']:.0f}" if "rss_mb" in r else "-"
        print(f"{r['name']:<11} {r['workers']:>7} {r['wall']:>6.1f} {r['aps']:>6.3f} {r['steady_aps']:>12.3f} "
              f"{r['steady_aps'] / base['steady_aps']:>9.2f} {r['compute']:>9.2f} {r['cpu']:>13.3f} {r['startup']:>9.2f} "
              f"{over:>14} {r['driver_cpu']:>16.4f} {rss:>9}")
    print(f"att/s: attempts / wall, start-up included; steady: after the first outcome; attempt s / cpu s: inside the "
          f"worker; overhead: steady s/att - in-process's; driver cpu: the writer's process, attempts excluded\n"
          f"successes {base['ok']}/{base['n']}; actions {'identical' if _identical(runs) else 'DIFFER'} across the "
          f"{len(runs)} settings; HDF5 writer {1000 * base['write']:.1f} ms per attempt")
    _predict(runs, base)
    w2 = next(r for r in runs if r["name"] == "processes" and r["workers"] == 2)
    eff = w2["steady_aps"] / (2 * base["steady_aps"])
    print(f"RESULT w1_aps={base['steady_aps']:.4f} w2_aps={w2['steady_aps']:.4f} efficiency={eff:.3f} "
          f"steps_per_s={w2['steps'] / w2['wall']:.1f}")


def _predict(runs: list[dict], base: dict) -> None:
    """``aps(N) ~= min(N e / (t_attempt + t_overhead), 1 / t_driver)`` per backend, from its 1- and 2-worker rows.

    Here: e and t from this run's wall clock (what this loaded machine gave). N machines: e = 1 and the
    attempt's CPU seconds (a core of its own per worker), the same overhead and driver cost.
    """
    t_att = base["steady"]
    for name in ("processes", "ray local"):
        rows = {r["workers"]: r for r in runs if r["name"] == name}
        if 1 not in rows or 2 not in rows:
            continue
        one, two = rows[1], rows[2]
        t_over = one["steady"] - t_att
        e = one["steady"] / (2 * two["steady"])  # the 2-worker steady rate over twice the 1-worker one
        t_drv = max(two["driver_cpu"], base["driver_cpu"], 1e-6)
        t_cpu = base["cpu"] + max(t_over, 0.0)
        print(f"{name}: here aps(N) ~= N * {e:.2f} / ({t_att:.2f} + {t_over:.3f}) s -> N=2: "
              f"{2 * e / (t_att + t_over):.2f} (measured {two['steady_aps']:.2f}); N machines ~= "
              f"min(N / ({base['cpu']:.2f} + {max(t_over, 0.0):.3f}) s, 1 / {t_drv:.4f} s) + {two['startup']:.1f} s "
              f"start-up once -> " + ", ".join(f"N={n}: {min(n / t_cpu, 1 / t_drv):.1f}" for n in (8, 32, 128))
              + " att/s")


if __name__ == "__main__":
    sys.exit(main())
