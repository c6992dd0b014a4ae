"""Planner benchmark: solve time per replannable segment vs a ReKep-style dual-annealing baseline.

Segments: approach + transport in sampled Square scenes (hybridgen.planning.square_segments),
until source demos with labelled replannable segments exist. Both solvers see the same
segments in the same run and are judged by the same validation (constraint cost at every
target, analytic clearance on a 5 mm proxy, IK at every target).

    .venv/bin/python bench/planner.py [--scenes 10] [--baseline-segments 6] [--maxfun 5000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hybridgen.planning import PathPlanner, PlannerConfig
from hybridgen.planning.baseline import RekepStyleSolver
from hybridgen.planning.planner import _Problem
from hybridgen.planning.square_segments import make_square_env, square_segments


def _row(name: str, r) -> str:
    return (f"{name:<22} {r.solver:<14} {str(r.success):<5} {r.solve_time_s:8.3f} {r.n_evals:6d} "
            f"{r.min_clearance_interior * 100:7.1f} {r.max_constraint_cost:8.4f}  {r.reason[:60]}")


def sdf_backend_timing(seg, repeats: int = 30) -> dict[str, tuple[float, float]]:
    """(build s, one J_c evaluation ms) per backend on one segment's optimiser samples."""
    out = {}
    for be in ("analytic", "voxel", "mujoco"):
        cfg = PlannerConfig(sdf_backend=be)
        t = time.perf_counter()
        prob = _Problem(seg.start, seg.goal, seg.scene, [], None, [], cfg, None, None)
        build = time.perf_counter() - t
        kp, kr = prob.control_poses(np.zeros(prob.dim))
        pos, rots = prob.densify(kp, kr)
        t = time.perf_counter()
        for _ in range(repeats):
            prob.collision_terms(pos, rots)
        out[be] = (build, (time.perf_counter() - t) / repeats * 1e3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--baseline-segments", type=int, default=6, help="segments also solved by the baseline")
    ap.add_argument("--maxfun", type=int, default=5000, help="dual_annealing evaluations (ReKep: 5000)")
    args = ap.parse_args()
    env = make_square_env()
    segs = [s for seed in range(args.scenes) for s in square_segments(env, seed)]
    print(f"{len(segs)} segments from {args.scenes} sampled Square scenes")
    print("SDF backends on one transport segment (build s, J_c eval ms):")
    for be, (b, q) in sdf_backend_timing(next(s for s in segs if s.name == "transport")).items():
        print(f"  {be:<9} build {b:.4f} s  eval {q:.3f} ms")
    solvers = {"slsqp": PathPlanner(PlannerConfig(solver="slsqp")), "lbfgsb": PathPlanner(PlannerConfig(solver="lbfgsb"))}
    base = RekepStyleSolver(PlannerConfig(), maxfun=args.maxfun)
    times = {k: [] for k in solvers}
    ok = {k: [] for k in solvers}
    cmp_ours, cmp_base = [], []
    print(f"{'segment':<22} {'solver':<14} {'ok':<5} {'time_s':>8} {'evals':>6} {'clr_cm':>7} {'max_c':>8}  reason")
    for i, s in enumerate(segs):
        kw = dict(constraints=s.constraints, keypoints=s.keypoints, held_keypoints=s.held, gripper=s.gripper)
        for k, p in solvers.items():
            r = p.plan(s.start, s.goal, s.scene, **kw)
            times[k].append(r.solve_time_s)
            ok[k].append(r.success)
            print(_row(f"{i // 2}:{s.name}", r))
            if k == "slsqp" and i < args.baseline_segments:
                cmp_ours.append(r)
        if i < args.baseline_segments:
            rb = base.plan(s.start, s.goal, s.scene, **kw)
            cmp_base.append(rb)
            print(_row(f"{i // 2}:{s.name}", rb))
    print("\nsolver       n   success  median_s  p90_s   (all segments)")
    for k in solvers:
        t = np.array(times[k])
        print(f"{k:<10} {len(t):3d}   {np.mean(ok[k]) * 100:5.0f}%   {np.median(t):7.3f}  {np.percentile(t, 90):6.3f}")
    tb = np.array([r.solve_time_s for r in cmp_base])
    to = np.array([r.solve_time_s for r in cmp_ours])

    def summary(rs):
        return (np.mean([r.success for r in rs]) * 100, np.median([r.min_clearance_interior for r in rs]) * 100,
                max(r.max_constraint_cost for r in rs))

    so, sb = summary(cmp_ours), summary(cmp_base)
    print(f"\nsame {len(tb)} segments        success  median_clr_cm  worst_constraint  median_s")
    print(f"planner (slsqp)          {so[0]:5.0f}%   {so[1]:8.1f}      {so[2]:10.4f}     {np.median(to):8.3f}")
    print(f"ReKep-style baseline     {sb[0]:5.0f}%   {sb[1]:8.1f}      {sb[2]:10.4f}     {np.median(tb):8.3f}")
    t = np.array(times["slsqp"])
    speedup = float(np.median(tb) / np.median(to))
    print(f"RESULT median_s={np.median(t):.4f} p90_s={np.percentile(t, 90):.4f} "
          f"baseline_median_s={np.median(tb):.3f} speedup={speedup:.1f}")


if __name__ == "__main__":
    main()
