"""Why generation attempts fail, per subtask and per cause: HybridGen-paper vs MimicGen-paper, same seeds.

Both sides run in the paper's execution from what ``bench/compare.py`` stored (``--compare-out``):
MimicGen from ``OUT/sources/<family>.hdf5`` (10 analysed sources), HybridGen's stage 2 from its
stage-1 pool ``OUT/<task>/hg_paper/stage1.hdf5``, on the same ``--attempts`` attempt seeds as
the compare cells. Every failed attempt gets one cause, read from its per-step record:

- ``grasp missed, hand lagged``: a grasp subtask's signal never fired and, when the fingers
  closed, the hand was more than ``--lag`` from its commanded target (it had not got there);
- ``grasp missed``: the same with the hand on its target;
- ``dropped, hand lagged at the close`` / ``dropped in the hand``: the held object moved more than
  3 cm away from the grip site during the first closing of the fingers in a carrying subtask, before
  they opened (a grasp that fired but did not hold, or a slip in transport), with or without the hand
  lagging its target when it closed; later closings (Coffee's lid sweep) hold nothing and are not read;
- ``placed off the source``: the last subtask ended with the held object more than ``--tol``
  from where the chosen source left it relative to the target object;
- ``placed like the source``: within ``--tol`` of it, yet no success (contact, settling);
- ``a middle subtask's signal never fired``: tasks with more than two subtasks (Coffee Preparation's
  mug placement, drawer pull), nothing dropped; ``failures by subtask`` says which.

Beside the causes it prints medians (successes / failures) of the hand's lag behind its target
when the fingers close on the object and when they first open in the last subtask (the release),
of how far the hand is at the release from where the chosen source's hand was at its release, both
seen from the target object (GRT moves the hand with today's grasp; MimicGen keeps the source's),
and the successes binned by how far the last subtask's reference object is turned from the chosen
source's (the transform that carries the source's path into the scene).

    python bench/failures.py --task square_d2 --attempts 100 --compare-out OUT [--out trace.json] [--sides mimicgen]
                             [--catch-up 60]

``--catch-up`` gives both sides the same execution extra (compare's ``*_catch_up`` rows), to see which
causes it removes.

Last line: RESULT hg_success=<x> mg_success=<x> hg_dropped=<n> mg_dropped=<n> hg_placed_off=<n> mg_placed_off=<n>
(only the keys of the sides run)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from hybridgen import geometry as G
from hybridgen.config import ExecutionConfig, GenerationConfig
from hybridgen.dataset.hdf5 import SourceDemo, load_sources
from hybridgen.generation.attempt import AttemptResult, attempt_seed, run_attempt
from hybridgen.generation.pipeline import hybrid_generation
from hybridgen.sim import Simulator, make_env
from hybridgen.tasks import TaskSpec

CAUSES = ("grasp missed, hand lagged", "grasp missed", "dropped, hand lagged at the close", "dropped in the hand",
          "placed off the source", "placed like the source", "a middle subtask's signal never fired")
TURN_BINS = ((0.0, 15.0), (15.0, 45.0), (45.0, 180.1))  # deg the reference object is turned from the chosen source
SIDES = ("hybridgen", "mimicgen")
DROP = 0.03  # m the held object may move away from the grip site before it counts as dropped


def _first_close(grip: np.ndarray, a: int, b: int) -> int | None:
    idx = np.flatnonzero(grip[a:b] > 0)
    return a + int(idx[0]) if len(idx) else None


def _first_closed_run(grip: np.ndarray, a: int, b: int) -> tuple[int, int] | None:
    """[start, end) of the first run of closed-gripper steps in [a, b): the hold that carries the object.

    Later closings (Coffee's expert shuts the fingers again to sweep the lid after the release) hold nothing.
    """
    start = _first_close(grip, a, b)
    if start is None:
        return None
    opened = np.flatnonzero(grip[start:b] <= 0)
    return start, start + int(opened[0]) if len(opened) else b


def _dropped(ep, task: TaskSpec, bounds: list[tuple[int, int]]) -> int | None:
    """First subtask in which the held object left the closed hand before the fingers opened, else None."""
    eef, grip = np.asarray(ep.eef_pose), np.asarray(ep.gripper_action).ravel()
    for k, (a, b) in enumerate(bounds):
        held = task.held_in(k)
        run = _first_closed_run(grip, a, b) if held and b > a else None
        if run is None:
            continue
        s, e = run
        d = np.linalg.norm(np.asarray(ep.object_poses[held])[s:e, :3, 3] - eef[s:e, :3, 3], axis=1)
        if (d - d[0]).max() > DROP:
            return k
    return None


def _release_step(grip: np.ndarray, start: int, end: int) -> int | None:
    """First step in [start, end) with the fingers open (the release of a carrying last subtask)."""
    opened = np.flatnonzero(grip[start:end] <= 0)
    return start + int(opened[0]) if len(opened) else None


def _lag_at_release(ep, task: TaskSpec, bounds: list[tuple[int, int]]) -> float:
    """Hand-to-target distance (m) when the fingers first open in the last subtask (nan if they never do)."""
    k = len(bounds) - 1
    a, b = bounds[k]
    t = _release_step(np.asarray(ep.gripper_action).ravel(), a, b) if task.held_in(k) and b > a else None
    if t is None:
        return float("nan")
    return float(np.linalg.norm(np.asarray(ep.target_pose)[t, :3, 3] - np.asarray(ep.eef_pose)[t, :3, 3]))


def _hand_vs_source(ep, task: TaskSpec, src: SourceDemo, bounds: list[tuple[int, int]]) -> float:
    """Distance (m) between the hand at the release and the source's hand at its release, both seen from the target object.

    GRT carries the held object's path, so a grasp unlike the source's puts the hand elsewhere around
    the target object (Coffee: against the lid); MimicGen carries the hand's path, so this stays small.
    The source's last subtask starts where its previous subtask's signal first fires. nan without a release.
    """
    k = len(bounds) - 1
    ref, prev = task.subtasks[k].object_ref, task.subtasks[k - 1].term_signal if k > 0 else None
    if not task.held_in(k) or prev is None or prev not in src.signals:
        return float("nan")
    t = _release_step(np.asarray(ep.gripper_action).ravel(), *bounds[k])
    fired = np.flatnonzero(np.asarray(src.signals[prev]).ravel() > 0)
    u = _release_step(np.asarray(src.gripper_action).ravel(), int(fired[0]), len(src.gripper_action)) if len(fired) else None
    if t is None or u is None:
        return float("nan")
    now = G.pose_inv(np.asarray(ep.object_poses[ref])[t]) @ np.asarray(ep.eef_pose)[t]
    was = G.pose_inv(np.asarray(src.object_poses[ref])[u]) @ np.asarray(src.eef_pose)[u]
    return float(np.linalg.norm(now[:3, 3] - was[:3, 3]))


def _placement_error(ep, task: TaskSpec, src: SourceDemo) -> float:
    """Distance (m) between where the held object ended, seen from the target object, and where the source left it."""
    k = len(task.subtasks) - 1
    held, ref = task.held_in(k), task.subtasks[k].object_ref
    if not held:
        return float("nan")
    now = G.pose_inv(np.asarray(ep.object_poses[ref])[-1]) @ np.asarray(ep.object_poses[held])[-1]
    want = G.pose_inv(src.object_poses[ref][-1]) @ src.object_poses[held][-1]
    return float(np.linalg.norm(now[:3, 3] - want[:3, 3]))


def _ref_change(ep, task: TaskSpec, src: SourceDemo, start: int) -> tuple[float, float]:
    """How far the last subtask's reference object is turned (deg) and moved (m) from the chosen source's.

    The source's pose is read at its first step: a subtask's reference is a fixture (peg, machine, tripod)
    that does not move in a demo. The bigger the change, the farther the transform carries the source's path.
    """
    ref = task.subtasks[-1].object_ref
    now, was = np.asarray(ep.object_poses[ref])[start], src.object_poses[ref][0]
    return float(np.degrees(G.rotation_angle(now[:3, :3], was[:3, :3]))), float(np.linalg.norm(now[:3, 3] - was[:3, 3]))


def classify(r: AttemptResult, task: TaskSpec, sources: list[SourceDemo], lag_tol: float, tol: float) -> dict:
    """Cause and measurements of one attempt (cause None for a success)."""
    ep = r.episode
    edges = np.concatenate([[0], np.cumsum(r.subtask_steps)]).astype(int)
    bounds = list(zip(edges[:-1], edges[1:]))
    grip = np.asarray(ep.gripper_action).ravel()
    out = {"success": bool(r.success), "sources": list(map(int, r.src_demo_inds)), "failed_subtask": r.failed_subtask}
    grasp_k = next((k for k in range(len(bounds)) if k + 1 < len(task.subtasks) and task.held_in(k + 1)), None)
    c = _first_close(grip, *bounds[grasp_k]) if grasp_k is not None else None
    lag = float(np.linalg.norm(np.asarray(ep.target_pose)[c, :3, 3] - np.asarray(ep.eef_pose)[c, :3, 3])) if c is not None else float("nan")
    out["lag_at_close_m"] = lag
    out["lag_at_release_m"] = _lag_at_release(ep, task, bounds)
    out["ref_turn_deg"], out["ref_shift_m"] = _ref_change(ep, task, sources[r.src_demo_inds[-1]], bounds[-1][0])
    out["placement_error_m"] = _placement_error(ep, task, sources[r.src_demo_inds[-1]])
    out["hand_vs_source_m"] = _hand_vs_source(ep, task, sources[r.src_demo_inds[-1]], bounds)
    if r.success:
        out["cause"] = None
    elif r.failed_subtask is not None and r.failed_subtask == grasp_k:
        out["cause"] = CAUSES[0] if lag > lag_tol else CAUSES[1]
    elif _dropped(ep, task, bounds) is not None:
        out["cause"] = CAUSES[2] if lag > lag_tol else CAUSES[3]
    elif r.failed_subtask is not None:
        out["cause"] = CAUSES[6]
    else:
        out["cause"] = CAUSES[4] if out["placement_error_m"] > tol else CAUSES[5]
    out["subtask"] = r.failed_subtask if r.failed_subtask is not None else len(task.subtasks) - 1
    return out


def trace(env: Simulator, sources: list[SourceDemo], cfg: GenerationConfig, n: int, lag: float, tol: float) -> list[dict]:
    rows = []
    for i in range(n):
        r = run_attempt(env, sources, cfg, attempt_seed(cfg.seed, i))
        rows.append({"attempt": i, **classify(r, env.task, sources, lag, tol)})
    return rows


def _median(rows: list[dict], key: str, ok: bool) -> float:
    v = [x[key] for x in rows if x["success"] == ok and np.isfinite(x[key])]
    return float(np.median(v)) if v else float("nan")


def report(task: str, res: dict[str, list[dict]], subtasks: int = 0) -> str:
    n = len(next(iter(res.values())))
    lines = [f"{task}: {n} attempts per side, same attempt seeds, paper execution",
             f"{'cause':<34}" + "".join(f"{m:>16}" for m in res)]
    lines.append(f"{'success':<34}" + "".join(f"{sum(x['success'] for x in r):>16}" for r in res.values()))
    for cause in CAUSES:
        lines.append(f"{cause:<34}" + "".join(f"{sum(x['cause'] == cause for x in r):>16}" for r in res.values()))
    for key, name in (("lag_at_close_m", "hand lag at the grasp, mm"), ("lag_at_release_m", "hand lag at the release, mm"),
                      ("placement_error_m", "placement vs source, mm"), ("hand_vs_source_m", "release hand vs source, mm")):
        for ok in (True, False):
            cells = "".join(f"{1000 * _median(r, key, ok):>16.1f}" for r in res.values())
            lines.append(f"{name + (' (ok)' if ok else ' (fail)'):<34}" + cells)
    if subtasks > 2:  # where the failures are, when a task has more than a grasp and a placement
        lines.append(f"{'failures by subtask':<34}")
        for k in range(subtasks):
            cells = "".join(f"{sum(1 for x in r if not x['success'] and x['subtask'] == k):>16}" for r in res.values())
            lines.append(f"{f'  subtask {k}':<34}" + cells)
    lines.append(f"{'success by reference turn vs source':<34}")
    for lo, hi in TURN_BINS:
        cells = ""
        for r in res.values():
            b = [x["success"] for x in r if lo <= x["ref_turn_deg"] < hi]
            cells += f"{f'{sum(b)}/{len(b)}':>16}"
        lines.append(f"{f'  {lo:.0f}-{hi:.0f} deg':<34}" + cells)
    return "\n".join(lines)


def side_configs(task: str, seed: int, catch_up: int = 0) -> dict[str, GenerationConfig]:
    """Both sides in the paper's execution (plus catch-up when asked); HybridGen replays its stage-1 pool unplanned."""
    base = GenerationConfig(task=task, seed=seed, execution=replace(ExecutionConfig.preset("paper"), catch_up=catch_up))
    return {"hybridgen": replace(hybrid_generation(base, "grt", base.execution), replan="none"), "mimicgen": base}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="square_d2")
    p.add_argument("--attempts", type=int, default=100)
    p.add_argument("--compare-out", required=True, help="bench/compare.py's OUT (sources and the hg_paper stage-1 pool)")
    p.add_argument("--seed", type=int, default=0, help="attempt seeds (compare's stage-2 seed)")
    p.add_argument("--lag", type=float, default=0.01, help="m: a hand further than this from its target at the close lagged")
    p.add_argument("--tol", type=float, default=0.01, help="m: placement error that counts as off the source")
    p.add_argument("--out", default=None, help="JSON with every attempt's cause and measurements")
    p.add_argument("--sides", nargs="+", choices=SIDES, default=list(SIDES),
                   help="methods to trace (mimicgen alone needs only OUT/sources, no stage-1 pool)")
    p.add_argument("--catch-up", type=int, default=0, metavar="STEPS",
                   help="give both sides the catch-up extra (at most STEPS repeats per carrying segment); 0 = the paper's execution")
    a = p.parse_args(argv)
    if a.catch_up < 0:
        p.error(f"--catch-up {a.catch_up}: expected >= 0")
    root = Path(a.compare_out)
    env = make_env(a.task)
    family = env.task.family
    files = {"hybridgen": root / a.task / "hg_paper" / "stage1.hdf5", "mimicgen": root / "sources" / f"{family}.hdf5"}
    for m in a.sides:
        if not files[m].exists():
            cell = f"{a.task}:hg_paper" if m == "hybridgen" else f"{a.task}:mg_paper"
            sys.exit(f"{files[m]}: missing; run bench/compare.py --cells {cell} --out {root} first")
    configs = side_configs(a.task, a.seed, a.catch_up)
    sides = {m: (configs[m], load_sources(files[m])) for m in a.sides}
    t0 = time.perf_counter()
    res = {m: trace(env, s, cfg, a.attempts, a.lag, a.tol) for m, (cfg, s) in sides.items()}
    n_sub = len(env.task.subtasks)
    env.close()
    print(report(a.task, res, n_sub))
    print(f"{time.perf_counter() - t0:.0f} s")
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1))
    print("RESULT " + result_line(res))
    return 0


def result_line(res: dict[str, list[dict]]) -> str:
    """``hg_success=... mg_success=... hg_dropped=... mg_dropped=... hg_placed_off=... mg_placed_off=...`` for the sides run."""
    short = {"hybridgen": "hg", "mimicgen": "mg"}
    parts: dict[str, list[str]] = {"success": [], "dropped": [], "placed_off": []}
    for m, r in res.items():
        cnt = Counter(x["cause"] for x in r)
        parts["success"].append(f"{short[m]}_success={np.mean([x['success'] for x in r]):.3f}")
        parts["dropped"].append(f"{short[m]}_dropped={cnt[CAUSES[2]] + cnt[CAUSES[3]]}")
        parts["placed_off"].append(f"{short[m]}_placed_off={cnt[CAUSES[4]]}")
    return " ".join(x for v in parts.values() for x in v)


if __name__ == "__main__":
    raise SystemExit(main())
