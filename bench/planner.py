"""Planner benchmark: solve time per replannable segment vs a ReKep-style dual-annealing baseline.

Segments (default): the replannable (R) runs of 10 Square source demos placed in new
square_d1 scenes the way HybridGen's stage 1 meets them (planner_fixtures.py next to this file):
start where the robot is, goal = the next D run's first target transformed with the
subtask's reference object, the nut rigidly in the hand after the grasp, the stored program's
stage-1 / stage-2 path constraints, keypoints from the bundled key. Each segment is solved by
``plan_replannable`` (the call stage 1 makes) and, on an evenly spread subset, by the
baseline on exactly the same problem, in the same run; both are judged by the same
validation (constraint cost at every target, analytic clearance on a 5 mm proxy, IK at every
target). Segments whose start or goal the arm cannot reach in the new scene are listed but
left out of the timing (either solver only reports them unreachable).

    .venv/bin/python bench/planner.py [--src /tmp/p_src.hdf5] [--demos 10] [--scene-seed 0]
                                      [--baseline-segments 6] [--maxfun 5000]
    .venv/bin/python bench/planner.py --sampled [--scenes 10]   # the older sampled-scene segments

A missing ``--src`` file is made first with ``hybridgen collect --task square_d0`` and
``hybridgen analyze``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hybridgen.planning import PathPlanner, PathProblem, PlannerConfig
from hybridgen.planning.replan import plan_replannable, prepare_replannable
from hybridgen.sim import make_env

# siblings in bench/ (running this file puts its folder on sys.path)
from planner_fixtures import load_source_segments, make_square_env, square_segments
from rekep_baseline import RekepStyleSolver

UNREACHABLE = ("start pose unreachable", "goal pose unreachable")


def _row(name: str, r) -> str:
    return (f"{name:<22} {r.solver:<14} {str(r.success):<5} {r.solve_time_s:8.3f} {r.n_evals:6d} "
            f"{r.min_clearance_interior * 100:7.1f} {r.max_constraint_cost:8.4f}  {r.reason[:60]}")


def _summary(rs) -> tuple[float, float, float, float]:
    """success %, median interior clearance (cm), worst constraint cost, median solve time (s)."""
    return (np.mean([r.success for r in rs]) * 100, np.median([r.min_clearance_interior for r in rs]) * 100,
            max(r.max_constraint_cost for r in rs), float(np.median([r.solve_time_s for r in rs])))


def _compare(ours, base, times) -> None:
    so, sb = _summary(ours), _summary(base)
    print(f"\nsame {len(base)} segments        success  median_clr_cm  worst_constraint  median_s")
    print(f"planner (slsqp)          {so[0]:5.0f}%   {so[1]:8.1f}      {so[2]:10.4f}     {so[3]:8.3f}")
    print(f"ReKep-style baseline     {sb[0]:5.0f}%   {sb[1]:8.1f}      {sb[2]:10.4f}     {sb[3]:8.3f}")
    t = np.array(times)
    speedup = sb[3] / so[3]
    print(f"RESULT median_s={np.median(t):.4f} p90_s={np.percentile(t, 90):.4f} "
          f"baseline_median_s={sb[3]:.3f} speedup={speedup:.1f}")


def _per_stage(segs, results) -> None:
    """Per program stage: calls, how many carried path constraints, and how often the optimiser moved the path
    off the straight line (constraints shape a path only when that happens)."""
    print(f"\n{'stage':<6} {'calls':>5} {'with path constraints':>22} {'success':>8} {'optimised (not straight)':>25}")
    for stage in sorted({s.stage for s in segs}):
        idx = [i for i, s in enumerate(segs) if s.stage == stage]
        cons = sum(bool(segs[i].path_constraints) for i in idx)
        ok = sum(results[i].success for i in idx)
        bent = sum(not results[i].straight_line for i in idx)
        print(f"{stage:<6} {len(idx):>5} {cons:>22} {ok:>8} {bent:>25}")


def ensure_sources(path: str, n: int) -> None:
    """Collect and analyse ``n`` square_d0 source demos unless ``path`` exists."""
    if os.path.exists(path):
        return
    exe = str(Path(sys.executable).with_name("hybridgen"))
    print(f"{path} missing: collecting {n} square_d0 demos and labelling them", flush=True)
    subprocess.run([exe, "collect", "--task", "square_d0", "-n", str(n), "--out", path], check=True)
    subprocess.run([exe, "analyze", path, "--task", "square_d0"], check=True)


def source_main(args) -> None:
    ensure_sources(args.src, args.demos)
    env = make_env("square_d1")
    segs = load_source_segments(env, args.src, args.demos, scene_seed=args.scene_seed)
    print(f"{len(segs)} replannable segments from {args.demos} Square source demos ({args.src}) "
          f"in square_d1 scenes {args.scene_seed}..{args.scene_seed + args.demos - 1}")
    cfg = PlannerConfig()
    print(f"{'segment':<22} {'solver':<14} {'ok':<5} {'time_s':>8} {'evals':>6} {'clr_cm':>7} {'max_c':>8}  reason")
    ours, plannable = [], []
    for s in segs:
        s.apply(env)
        r = plan_replannable(env, **s.plan_kwargs(), cfg=cfg)
        print(_row(f"{s.name}", r) + (f" [{s.note}]" if s.note else ""))
        ours.append(r)
        if not r.reason.startswith(UNREACHABLE) and not s.note:
            plannable.append(len(ours) - 1)
    times = [ours[i].solve_time_s for i in plannable]
    walls = [ours[i].info["wall_s"] for i in plannable]
    n_ok = sum(ours[i].success for i in plannable)
    print(f"\nplannable segments: {len(plannable)} of {len(segs)} (the rest: start or goal out of the arm's reach)")
    print(f"planner: success {n_ok}/{len(plannable)}, solve median {np.median(times):.4f} s, p90 "
          f"{np.percentile(times, 90):.4f} s, max {max(times):.4f} s; whole call (scene read incl.) median "
          f"{np.median(walls):.4f} s")
    _per_stage(segs, ours)
    k = min(args.baseline_segments, len(plannable))
    pick = [plannable[int(i)] for i in np.linspace(0, len(plannable) - 1, k).round()] if k else []
    base = RekepStyleSolver(cfg, maxfun=args.maxfun)
    cmp_ours, cmp_base = [], []
    print(f"\nbaseline (dual_annealing, maxfun {args.maxfun}) on {k} of the plannable segments:")
    for i in pick:
        s = segs[i]
        s.apply(env)
        prob = prepare_replannable(env, **s.plan_kwargs())
        rb = base.plan(prob.start, prob.goal, prob.scene, q_start=prob.q_start, **prob.kwargs())
        print(_row(s.name, ours[i]))
        print(_row(s.name, rb), flush=True)
        cmp_ours.append(ours[i])
        cmp_base.append(rb)
    if cmp_base:
        _compare(cmp_ours, cmp_base, times)


def sdf_backend_timing(seg, repeats: int = 30) -> dict[str, tuple[float, float]]:
    """(build s, one J_c evaluation ms) per backend on one segment's optimiser samples."""
    out = {}
    for be in ("analytic", "voxel", "mujoco"):
        cfg = PlannerConfig(sdf_backend=be)
        t = time.perf_counter()
        prob = PathProblem(seg.start, seg.goal, seg.scene, [], None, [], cfg, None, None)
        build = time.perf_counter() - t
        kp, kr = prob.control_poses(np.zeros(prob.dim))
        pos, rots = prob.densify(kp, kr)
        t = time.perf_counter()
        for _ in range(repeats):
            prob.collision_terms(pos, rots)
        out[be] = (build, (time.perf_counter() - t) / repeats * 1e3)
    return out


def sampled_main(args) -> None:
    env = make_square_env()
    segs = [s for seed in range(args.scenes) for s in square_segments(env, seed)]
    print(f"{len(segs)} segments from {args.scenes} sampled Square scenes")
    print("SDF backends on one transport segment (build s, J_c eval ms):")
    for be, (b, q) in sdf_backend_timing(next(s for s in segs if s.name == "transport")).items():
        print(f"  {be:<9} build {b:.4f} s  eval {q:.3f} ms")
    planner = PathPlanner(PlannerConfig())
    base = RekepStyleSolver(PlannerConfig(), maxfun=args.maxfun)
    times, cmp_ours, cmp_base = [], [], []
    for i, s in enumerate(segs):
        kw = dict(constraints=s.constraints, keypoints=s.keypoints, held_keypoints=s.held, gripper=s.gripper)
        r = planner.plan(s.start, s.goal, s.scene, **kw)
        times.append(r.solve_time_s)
        print(_row(f"{i // 2}:{s.name}", r))
        if i < args.baseline_segments:
            rb = base.plan(s.start, s.goal, s.scene, **kw)
            cmp_ours.append(r)
            cmp_base.append(rb)
            print(_row(f"{i // 2}:{s.name}", rb))
    _compare(cmp_ours, cmp_base, times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--src", default="/tmp/p_src.hdf5", help="analysed square_d0 source file (made when missing)")
    ap.add_argument("--demos", type=int, default=10)
    ap.add_argument("--scene-seed", type=int, default=0, help="demo i is placed in square_d1 scene seed + i")
    ap.add_argument("--sampled", action="store_true", help="the older sampled-scene approach/transport segments")
    ap.add_argument("--scenes", type=int, default=10, help="--sampled: number of scenes")
    ap.add_argument("--baseline-segments", type=int, default=6, help="segments also solved by the baseline")
    ap.add_argument("--maxfun", type=int, default=5000, help="dual_annealing evaluations (ReKep: 5000)")
    args = ap.parse_args()
    (sampled_main if args.sampled else source_main)(args)


if __name__ == "__main__":
    main()
