"""Ablation benchmark (paper Table: full HybridGen vs no VLM/planner vs random selection vs MimicGen).

Same 10 square_d0 source demos (offline analysis: physics D/R labels + the bundled constraint
program) and the same attempt seeds for every cell. For the HybridGen variants, stage 1 first
expands the sources to ``--stage1`` demos, then stage 2 runs ``--attempts`` attempts from them;
the reported generation rate is stage 2's (the stage that produces the dataset). Diversity over
the successful demos: mean pairwise distance between end-effector paths (resampled to 50
points by arc length, metres) and workspace coverage (distinct 2 cm voxels visited).

    python bench/ablation.py --attempts 100 [--stage1 50] [--task square_d1 ...] [--extra]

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
from hybridgen.generation.pipeline import hybrid_generation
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


def bench_task(task: str, src: Path, attempts: int, stage1: int, seed: int, extra: bool = False,
               methods: tuple[str, ...] = ("d_mimicgen", *VARIANTS)) -> dict:
    from hybridgen.constraints.store import load_stored_program
    from hybridgen.planning import PathPlanner

    env = make_env(task)
    sources = load_sources(src)
    program = load_stored_program(src)
    rows = {}
    base = GenerationConfig(task=task, seed=seed)
    if "d_mimicgen" in methods:
        rows["d_mimicgen"] = run_cell(env, sources, base, attempts, seed)
    for name, opts in VARIANTS.items():
        if name not in methods:
            continue
        ctx = ReplanContext.from_bundled("square", program, PathPlanner() if opts["replan"] == "planner" else None)
        s1cfg = replace(hybrid_generation(base, opts["selection"]), replan=opts["replan"])
        s1 = run_cell(env, sources, s1cfg, STAGE1_ATTEMPTS * stage1, seed + 1000, ctx, stop_after=stage1)
        s1_sources = [SourceDemo.from_episode(e, f"demo_{i}") for i, e in enumerate(s1["episodes"])] or sources
        s2cfg = replace(s1cfg, replan="none")
        row = run_cell(env, s1_sources, s2cfg, attempts, seed)
        row["stage1_rate"] = s1["rate"]
        row["stage1_s"] = s1["s"]
        row["planner"] = (ctx.calls, ctx.failures)
        rows[name] = row
        for key, parent in EXTRA.items():
            if extra and parent == name:
                rows[key] = run_cell(env, s1_sources, s1cfg, attempts, seed, ctx)
                rows[key]["stage1_rate"] = s1["rate"]
                rows[key]["planner"] = (ctx.calls, ctx.failures)
    env.close()
    return rows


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
    args = p.parse_args()
    tasks = args.task or ["square_d0", "square_d1", "square_d2"]
    src = sources_with_analysis(args.sources, args.seed)
    print(f"sources: {src} (10 square_d0 demos, offline analysis); {args.attempts} attempts per cell; stage 1: {args.stage1} demos")
    hdr = f"{'task':<10} {'method':<12} {'gen %':>6} {'MG paper %':>10} {'stage1 %':>8} {'path div m':>10} {'coverage':>8} {'s/att':>6} {'planner fail':>12}"
    print(hdr)
    print("-" * len(hdr))
    result = []
    for task in tasks:
        rows = bench_task(task, src, args.attempts, args.stage1, args.seed, args.extra, tuple(args.methods))
        for name, r in rows.items():
            s1 = f"{100 * r['stage1_rate']:.1f}" if "stage1_rate" in r else "-"
            pl = f"{r['planner'][1]}/{r['planner'][0]}" if "planner" in r else "-"
            print(f"{task:<10} {name:<12} {100 * r['rate']:>6.1f} {PUBLISHED[task]:>10.1f} {s1:>8} {r['diversity']:>10.3f} "
                  f"{r['coverage']:>8d} {r['s'] / r['attempts']:>6.2f} {pl:>12}", flush=True)
        key = task.replace("square_", "")
        result += [f"{key}_{m}={rows[c]['rate']:.3f}" for m, c in (("hybridgen", "a_hybridgen"), ("mimicgen", "d_mimicgen")) if c in rows]
    print("RESULT " + " ".join(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
