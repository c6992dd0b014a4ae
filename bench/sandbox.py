"""Constraint-sandbox overhead: microseconds per cost-function call, in-process vs the sandbox process.

Every program a run uses lives in its own sandbox process (``hybridgen.constraints.isolation``)
and each call is a round trip over a pipe. This measures what that costs next to running the
same checked code in the calling process (``SandboxModule``, the interpreter-level guards
alone) and next to plain numpy, for a trivial function and a realistic one (the bundled
Square program's "nut stays on the peg axis" path constraint), per call and batched (a
planner's whole candidate path of ``--samples`` samples x all path constraints of a stage in
one round trip, ``ConstraintProgram.evaluate``). Also: loading a program (check + compile +
sample calls in a new worker; the first load in a process starts the zygote).

    .venv/bin/python bench/sandbox.py [--calls 2000] [--repeats 5] [--samples 60]

Timings are the median over the repeats. Last line:
``RESULT inprocess_us=<x> worker_us=<x> overhead_us=<x> batch_us=<x> trivial_inprocess_us=<x>
trivial_worker_us=<x> path_percall_ms=<x> path_batch_ms=<x> load_ms=<x> first_load_ms=<x>``
(the realistic function unless named trivial; ``overhead`` = worker - in-process per call).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from hybridgen.constraints import bundled_program_text, parse_program
from hybridgen.constraints.analysis import analyze
from hybridgen.constraints.sandbox import SandboxModule

TRIVIAL = ("num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"
           "def stage1_path_constraint1(end_effector, keypoints):\n    return keypoints[0][0]\n")
REAL = "stage3_path_constraint2"  # bundled square: the nut centre stays within 1 cm of the peg axis


def plain_axis(end_effector: np.ndarray, keypoints: np.ndarray) -> float:
    """The same cost as the bundled stage3_path_constraint2, as plain numpy (no sandbox)."""
    axis = keypoints[3] - keypoints[4]
    axis = axis / np.linalg.norm(axis)
    rel = keypoints[2] - keypoints[4]
    off_axis = rel - np.dot(rel, axis) * axis
    return float(np.linalg.norm(off_axis) - 0.01)


def per_call_us(fn, calls: int, repeats: int) -> float:
    fn()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        runs.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--samples", type=int, default=60, help="samples of a candidate path (batched evaluation)")
    args = ap.parse_args()

    text = bundled_program_text("square")
    t0 = time.perf_counter()
    prog = parse_program(text, "bundled:square")
    first_load_ms = (time.perf_counter() - t0) * 1e3
    loads = []
    for _ in range(max(3, args.repeats)):
        t0 = time.perf_counter()
        parse_program(text, "bundled:square")
        loads.append((time.perf_counter() - t0) * 1e3)
    load_ms = statistics.median(loads)

    rng = np.random.default_rng(0)
    ee, kp = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, (6, 3))
    real = next(c for c in prog.constraints if c.name == REAL)
    _, funcs = analyze(prog.source_text)
    local = SandboxModule(funcs, "bench")
    triv_prog = parse_program(TRIVIAL, "bench:trivial")
    triv = triv_prog.constraints[0]
    _, tfuncs = analyze(TRIVIAL)
    tlocal = SandboxModule(tfuncs, "bench")
    grasp = lambda i: 0.0 if i == 1 else 1.0  # noqa: E731 - what the planner binds while the nut is held

    n, r = args.calls, args.repeats
    rows = {
        "plain numpy": (per_call_us(lambda: 0.0, n, r), per_call_us(lambda: plain_axis(ee, kp), n, r)),
        "in-process sandbox": (per_call_us(lambda: tlocal.call(triv.name, ee, kp, grasp_cost=grasp), n, r),
                               per_call_us(lambda: local.call(REAL, ee, kp, grasp_cost=grasp), n, r)),
        "worker, one call per round trip": (per_call_us(lambda: triv(ee, kp, grasp_cost=grasp), n, r),
                                            per_call_us(lambda: real(ee, kp, grasp_cost=grasp), n, r)),
    }
    s = args.samples
    pos, kps = rng.uniform(-0.3, 0.3, (s, 3)), rng.uniform(-0.3, 0.3, (s, 6, 3))
    paths = prog.stages[2].paths  # the grasp check + the axis constraint, as the planner sees stage 3
    bn = max(1, n // (s * len(paths)))
    batch_triv = per_call_us(lambda: triv_prog.evaluate([triv], pos, kps, grasp_cost=grasp), bn, r) / s
    batch_real = per_call_us(lambda: prog.evaluate([real], pos, kps, grasp_cost=grasp), bn, r) / s
    rows[f"worker, batched ({s} samples per round trip)"] = (batch_triv, batch_real)
    path_percall_ms = per_call_us(lambda: [[c(pos[i], kps[i], grasp_cost=grasp) for c in paths] for i in range(s)],
                                  bn, r) / 1e3
    path_batch_ms = per_call_us(lambda: prog.evaluate(paths, pos, kps, grasp_cost=grasp), bn, r) / 1e3
    path_local_ms = per_call_us(lambda: [[local.call(c.name, pos[i], kps[i], grasp_cost=grasp) for c in paths]
                                         for i in range(s)], bn, r) / 1e3

    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; "
          f"median of {r} repeats x {n} calls")
    print(f"{'mode':<44} {'trivial us/call':>16} {'axis us/call':>14}")
    for name, (a, b) in rows.items():
        print(f"{name:<44} {a:>16.1f} {b:>14.1f}")
    print(f"\none candidate path ({s} samples x {len(paths)} stage-3 path constraints):")
    print(f"  in-process {path_local_ms:.2f} ms, worker call by call {path_percall_ms:.2f} ms, "
          f"worker batched {path_batch_ms:.2f} ms")
    print(f"loading a program (check + compile + {prog.sample_report.get('calls')} sample calls in a new worker): "
          f"{load_ms:.1f} ms; the first in this process (zygote start) {first_load_ms:.0f} ms")
    inproc, worker = rows["in-process sandbox"][1], rows["worker, one call per round trip"][1]
    print(f"RESULT inprocess_us={inproc:.1f} worker_us={worker:.1f} overhead_us={worker - inproc:.1f} "
          f"batch_us={batch_real:.1f} trivial_inprocess_us={rows['in-process sandbox'][0]:.1f} "
          f"trivial_worker_us={rows['worker, one call per round trip'][0]:.1f} path_percall_ms={path_percall_ms:.2f} "
          f"path_batch_ms={path_batch_ms:.2f} load_ms={load_ms:.1f} first_load_ms={first_load_ms:.0f}")


if __name__ == "__main__":
    main()
