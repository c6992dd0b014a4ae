"""Ablation benchmark (paper Table: full HybridGen vs no VLM/planner vs random selection vs MimicGen).

Same 10 square_d0 source demos (offline analysis: physics D/R labels + the bundled constraint
program) and the same attempt seeds for every cell. For the HybridGen variants, stage 1 first
expands the sources to ``--stage1`` demos, then stage 2 runs ``--attempts`` attempts from them;
the reported generation rate is stage 2's (the stage that produces the dataset). Diversity over
the successful demos: mean pairwise distance between end-effector paths (resampled to 50
points by arc length, metres) and workspace coverage (distinct 2 cm voxels visited).

    python bench/ablation.py --attempts 100 [--stage1 50] [--task square_d1 ...] [--jobs 2] [--extra]

Last line: RESULT d0_hybridgen=<rate> d0_mimicgen=<rate> d1_hybridgen=... d2_mimicgen=<rate>
"""

from __future__ import annotations

import argparse
import io
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hybridgen.config import GenerationConfig
from hybridgen.dataset.hdf5 import DatasetWriter, SourceDemo, load_sources
from hybridgen.generation.attempt import attempt_seed, run_attempt
from hybridgen.generation.pipeline import hybrid_generation, hybrid_planner
from hybridgen.generation.replan import ReplanContext
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect

PUBLISHED = {"square_d0": 73.7, "square_d1": 48.9, "square_d2": 31.8}
VARIANTS = {
    "a_hybridgen": dict(selection="grt", replan="planner"),
    "b_no_vlm": dict(selection="grt", replan="linear"),
    "c_random": dict(selection="random", replan="planner"),
}
# not in the paper (with --extra): stage 2 that keeps replanning R runs (stage 1's generator on the stage-1 pool)
EXTRA = {"e_replan_s2": "a_hybridgen"}
STAGE1_ATTEMPTS = 3  # stage 1 stops at --stage1 demos or this many attempts per wanted demo


def sources_with_analysis(path: str | None, seed: int) -> Path:
    from hybridgen.segmentation.analyze import analyze_command

    tmp = Path(tempfile.mkdtemp()) / "src.hdf5"
    if path:
        shutil.copyfile(path, tmp)
    else:
        env = make_env("square_d0")
        w = DatasetWriter(tmp, env.env_args())
        collect(env, 10, seed=seed, on_demo=w.add)
        w.close()
    if analyze_command(tmp, "square_d0", out=io.StringIO()) != 0:
        raise SystemExit("offline analysis failed")
    return tmp


def path_diversity(paths: list[np.ndarray]) -> float:
    """Mean pairwise distance of arc-length-resampled eef paths (m)."""
    if len(paths) < 2:
        return float("nan")
    res = np.stack([_resample(p, 50) for p in paths])
    d = [np.linalg.norm(res[i] - res[j], axis=1).mean() for i in range(len(res)) for j in range(i + 1, len(res))]
    return float(np.mean(d))


def _resample(p: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def coverage(paths: list[np.ndarray], voxel: float = 0.02) -> int:
    if not paths:
        return 0
    return len({tuple(v) for p in paths for v in np.floor(p / voxel).astype(int)})


def run_cell(env, sources, cfg, n: int, seed: int, ctx=None, stop_after: int | None = None) -> dict:
    ok, eps, t0, tried = 0, [], time.perf_counter(), 0
    for i in range(n):
        r = run_attempt(env, sources, cfg, attempt_seed(seed, i), ctx=ctx)
        tried += 1
        if r.success:
            ok += 1
            eps.append(r.episode)
            if stop_after is not None and ok >= stop_after:
                break
    paths = [np.asarray(e.eef_pose)[:, :3, 3] for e in eps]
    return {"rate": ok / max(tried, 1), "attempts": tried, "successes": ok, "episodes": eps,
            "diversity": path_diversity(paths), "coverage": coverage(paths), "s": time.perf_counter() - t0}


def run_method(task: str, method: str, src: Path, attempts: int, stage1: int, seed: int, extra: bool = False) -> dict[str, dict]:
    """One method's cell(s) on one task; for (a)-(c), stage 1 from the sources, then stage 2 from its demos."""
    from hybridgen.constraints.store import load_stored_program

    env = make_env(task)
    sources = load_sources(src)
    base = GenerationConfig(task=task, seed=seed)
    if method == "d_mimicgen":
        rows = {method: run_cell(env, sources, base, attempts, seed)}
    else:
        opts = VARIANTS[method]
        program = load_stored_program(src)
        ctx = ReplanContext.from_bundled("square", program, hybrid_planner() if opts["replan"] == "planner" else None)
        s1cfg = replace(hybrid_generation(base, opts["selection"]), replan=opts["replan"])
        s1 = run_cell(env, sources, s1cfg, STAGE1_ATTEMPTS * stage1, seed + 1000, ctx, stop_after=stage1)
        s1_sources = [SourceDemo.from_episode(e, f"demo_{i}") for i, e in enumerate(s1["episodes"])] or sources
        row = run_cell(env, s1_sources, replace(s1cfg, replan="none"), attempts, seed)
        row.update(stage1_rate=s1["rate"], stage1_s=s1["s"], planner=(ctx.calls, ctx.failures))
        rows = {method: row}
        for key, parent in EXTRA.items():
            if extra and parent == method:
                rows[key] = run_cell(env, s1_sources, s1cfg, attempts, seed, ctx)
                rows[key].update(stage1_rate=s1["rate"], planner=(ctx.calls, ctx.failures))
    env.close()
    for r in rows.values():
        r.pop("episodes", None)  # diversity is computed; keep what crosses process boundaries small
    return rows


def _unit(args: tuple) -> tuple[str, dict[str, dict]]:
    return args[0], run_method(*args)


def run_all(tasks: list[str], methods: list[str], src: Path, attempts: int, stage1: int, seed: int, extra: bool,
            jobs: int, on_row) -> dict[str, dict[str, dict]]:
    """Every (task, method) cell, ``jobs`` processes at a time; ``on_row`` sees each as it finishes."""
    # the two-stage cells are the long ones: start them first so the pool drains evenly
    units = [(t, m, src, attempts, stage1, seed, extra) for m in sorted(methods, key=lambda m: m == "d_mimicgen") for t in tasks]
    out: dict[str, dict[str, dict]] = {t: {} for t in tasks}
    if jobs <= 1:
        done = map(_unit, units)
    else:
        import multiprocessing as mp

        pool = mp.get_context("fork").Pool(jobs, maxtasksperchild=1)
        done = pool.imap_unordered(_unit, units)
    for task, rows in done:
        for name, r in rows.items():
            out[task][name] = r
            on_row(task, name, r)
    if jobs > 1:
        pool.close()
        pool.join()
    return out


def _row(task: str, name: str, r: dict) -> str:
    s1 = f"{100 * r['stage1_rate']:.1f}" if "stage1_rate" in r else "-"
    pl = f"{r['planner'][1]}/{r['planner'][0]}" if "planner" in r else "-"
    return (f"{task:<10} {name:<12} {100 * r['rate']:>6.1f} {PUBLISHED[task]:>10.1f} {s1:>8} {r['diversity']:>10.3f} "
            f"{r['coverage']:>8d} {r['s'] / r['attempts']:>6.2f} {pl:>12}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attempts", type=int, default=100)
    p.add_argument("--stage1", type=int, default=50, help="stage-1 demos (the paper's 50)")
    p.add_argument("--extra", action="store_true", help="also row (e): stage 2 that keeps replanning")
    p.add_argument("--methods", nargs="+", default=["d_mimicgen", *VARIANTS], choices=["d_mimicgen", *VARIANTS],
                   help="cells to run (default: all four)")
    p.add_argument("--task", action="append", default=None)
    p.add_argument("--sources", default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1, help="processes; cells (task x method) run in parallel")
    args = p.parse_args()
    tasks = args.task or ["square_d0", "square_d1", "square_d2"]
    src = sources_with_analysis(args.sources, args.seed)
    print(f"sources: {src} (10 square_d0 demos, offline analysis); {args.attempts} attempts per cell; stage 1: {args.stage1} demos")
    hdr = f"{'task':<10} {'method':<12} {'gen %':>6} {'MG paper %':>10} {'stage1 %':>8} {'path div m':>10} {'coverage':>8} {'s/att':>6} {'planner fail':>12}"
    print(hdr)
    print("-" * len(hdr), flush=True)
    t0 = time.perf_counter()
    out = run_all(tasks, args.methods, src, args.attempts, args.stage1, args.seed, args.extra, args.jobs,
                  lambda t, n, r: print(_row(t, n, r), flush=True))
    print(f"\nall cells, task order ({time.perf_counter() - t0:.0f} s wall, {args.jobs} processes):")
    print(hdr)
    print("-" * len(hdr))
    result = []
    for task in tasks:
        rows = out[task]
        for name in ("a_hybridgen", "b_no_vlm", "c_random", "d_mimicgen", *EXTRA):
            if name in rows:
                print(_row(task, name, rows[name]))
        key = task.replace("square_", "")
        result += [f"{key}_{m}={rows[c]['rate']:.3f}" for m, c in (("hybridgen", "a_hybridgen"), ("mimicgen", "d_mimicgen")) if c in rows]
        if "a_hybridgen" in rows and "d_mimicgen" in rows:
            a, d = rows["a_hybridgen"], rows["d_mimicgen"]
            print(f"{task:<10} (a)-(d): {100 * (a['rate'] - d['rate']):+.1f} points, coverage {100 * (a['coverage'] / max(d['coverage'], 1) - 1):+.0f} %, "
                  f"path diversity {100 * (a['diversity'] / d['diversity'] - 1):+.0f} %")
    print("RESULT " + " ".join(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
