"""HybridGen against MimicGen with the same sources, attempt seeds, pool sizes and execution extras.

Two modes, one cell machinery (a cell = one task x one row; its files and result live in
``OUT/<task>/<row>/`` and a finished cell is never rerun, so a killed run resumes):

    python bench/compare.py --mode ablation [--tasks square_d1 square_d2] [--attempts 100] [--jobs 2]
    python bench/compare.py --mode table    [--cells square_d0:hg_paper ...] [--attempts 100] [--jobs 2]

Sources: 10 scripted demos per family, collected once on the family's D0 (``--source-seed``) and
analysed offline (physics D/R labels, the family's bundled program); every row of a family uses
that file. HybridGen rows run stage 1 (the planner) to a pool of ``--pool`` demos (at most 3
attempts per wanted demo; a row whose stage 1 falls short is marked ``short``), then stage 2 from
that pool; MimicGen rows generate from the 10 sources. Stage 2 of every row uses the same
``--attempts`` attempt seeds. Rates come with their binomial standard errors; a margin smaller
than two standard errors of the difference is a tie. Diversity (mean pairwise end-effector path
distance, m, and 2 cm voxels visited per demo) is computed on the first ``--div-n`` successes of
every row of a task (the same number per row), with jackknife standard errors.

Last line (table mode): RESULT mean_hybridgen=<x> mean_mimicgen=<x> hardest_hybridgen=<x> hardest_mimicgen=<x>
Last line (ablation mode): RESULT <task>_<row>=<rate> ...
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import h5py
import numpy as np

from hybridgen.config import ExecutionConfig, GenerationConfig, RunConfig
from hybridgen.planning.config import PlannerConfig
from hybridgen.dataset.hdf5 import DatasetWriter, load_sources
from hybridgen.generation.generate import generate
from hybridgen.generation.pipeline import analyze_run_sources, hybrid_generation, keypoint_context
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect
from hybridgen.tasks import all_tasks, get_task

sys.path.insert(0, str(Path(__file__).parent))
from generation import PUBLISHED  # noqa: E402  (MimicGen paper's rates, human sources)

PAPER = ExecutionConfig.preset("paper")


@dataclass(frozen=True)
class Row:
    """One generator setting: method, execution extras, selection and what stage 1 does with R runs."""

    name: str
    method: str  # hybridgen | mimicgen
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    selection: str = "grt"
    replan: str = "planner"
    symmetry: bool = False  # --symmetry: the reference object's symmetric frames (neither paper)
    snap: bool = False  # --snap-boundaries: a boundary inside a D run moves to its end (neither paper)
    ties: str = "first"  # --selection-ties: all = draw among every source tied at the k-th nearest (neither paper)
    planner: PlannerConfig = field(default_factory=PlannerConfig)  # stage 1's planner (HybridGen rows)


def _extra(**kw) -> ExecutionConfig:  # noqa: ANN003
    return replace(PAPER, **kw)


ROWS = {r.name: r for r in [
    Row("hg_paper", "hybridgen"),
    Row("mg_paper", "mimicgen"),
    Row("hg_enhanced", "hybridgen", ExecutionConfig.preset("enhanced")),
    Row("mg_enhanced", "mimicgen", ExecutionConfig.preset("enhanced")),
    Row("hg_no_planner", "hybridgen", replan="linear"),  # ablation (b): R runs by linear interpolation
    Row("hg_random", "hybridgen", selection="random"),  # ablation (c)
    *[Row(f"{m}_{name}", method, ex) for name, ex in [
        ("catch_up", _extra(catch_up=60)), ("servo", _extra(servo=2.0)), ("rigid", _extra(max_grasp_drift=0.02))]
      for m, method in (("hg", "hybridgen"), ("mg", "mimicgen"))],
    Row("hg_place", "hybridgen", _extra(grt_place_weight=1.0)),  # GRT's term: MimicGen's nearest_object has none
    Row("hg_symmetry", "hybridgen", symmetry=True),  # a method change both sides can take: measured on both
    Row("mg_symmetry", "mimicgen", symmetry=True),
    Row("hg_snap", "hybridgen", snap=True),  # the same: measured on both sides
    Row("mg_snap", "mimicgen", snap=True),
    Row("hg_ties", "hybridgen", ties="all"),  # GRT's nearest-object fallback on a fixed reference (the drawer)
    Row("hg_ease", "hybridgen", planner=PlannerConfig(ease=0.1)),  # replanned runs start and stop at rest
]}
ABLATION_ROWS = list(ROWS)
TABLE_ROWS = ["hg_paper", "mg_paper"]
HEADLINE = ("hg_paper", "mg_paper")


def hardest(tasks: list[str]) -> list[str]:
    """The highest-numbered variant of each task family among ``tasks``."""
    best: dict[str, str] = {}
    for t in tasks:
        fam = get_task(t).family
        if fam not in best or t > best[fam]:
            best[fam] = t
    return sorted(best.values())


def family_sources(out: Path, family: str, seed: int, n: int = 10) -> Path:
    """OUT/sources/<family>.hdf5: ``n`` scripted demos on the family's D0, analysed offline (made once)."""
    path = out / "sources" / f"{family}.hdf5"
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.hdf5")
    tmp.unlink(missing_ok=True)
    env = make_env(f"{family}_d0")
    writer = DatasetWriter(tmp, env.env_args())
    collect(env, n, seed=seed, on_demo=writer.add)
    writer.close()
    env.close()
    analyze_run_sources(RunConfig(task=f"{family}_d0"), tmp)
    os.replace(tmp, path)
    return path


def run_cell(task: str, row: Row, src: Path, cell: Path, attempts: int, pool: int, seed: int) -> dict:
    """One (task, row) cell, resumable: stage 1 (HybridGen) and stage 2 each write their own file."""
    done = cell / "cell.json"
    if done.exists():
        return json.loads(done.read_text())
    cell.mkdir(parents=True, exist_ok=True)
    env = make_env(task)
    base = GenerationConfig(task=task, seed=seed, execution=row.execution, symmetry=row.symmetry,
                            snap_boundaries=row.snap, selection_ties=row.ties)
    t0 = time.perf_counter()
    res: dict = {"task": task, "row": row.name, "method": row.method, "execution": asdict(row.execution)}
    sources = load_sources(src)
    if row.method == "hybridgen":
        ctx = keypoint_context(RunConfig(task=task, seed=seed, no_vlm=row.replan == "linear", planner=row.planner), cell, src)
        s1 = replace(hybrid_generation(base, row.selection, row.execution), num=pool, max_attempts=3 * pool,
                     replan=row.replan, seed=seed + 1000)
        st1 = generate(env, sources, s1, cell / "stage1.hdf5", resume=True, progress=False, ctx=ctx)
        res.update(stage1_successes=st1.successes, stage1_attempts=st1.attempts, pool_short=st1.successes < pool,
                   planner_calls=st1.planner_calls, planner_failures=st1.planner_failures)
        sources = load_sources(cell / "stage1.hdf5")
        gen = replace(s1, replan="none", seed=seed)
    else:
        gen = base
    st2 = generate(env, sources, replace(gen, num=attempts, max_attempts=attempts), cell / "stage2.hdf5",
                   resume=True, progress=False)
    env.close()
    res.update(successes=st2.successes, attempts=st2.attempts, rate=st2.rate, s_per_attempt=st2.seconds / max(st2.attempts, 1),
               failure_reasons=st2.failure_reasons, seconds=time.perf_counter() - t0)
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(res, indent=2))
    os.replace(tmp, done)
    return res


def _cell_job(args: tuple) -> dict:
    return run_cell(*args)


# ---- statistics ---------------------------------------------------------------------------------

def rate_se(p: float, n: int) -> float:
    return float(np.sqrt(max(p * (1 - p), 0.0) / max(n, 1)))


def eef_paths(path: Path, n: int) -> list[np.ndarray]:
    """End-effector positions of the first ``n`` demos (attempt order) of a generated file."""
    if not path.exists():
        return []
    with h5py.File(path, "r") as f:
        names = sorted(f["data"], key=lambda k: int(f["data"][k].attrs.get("attempt", k.split("_")[1])))[:n]
        return [np.asarray(f["data"][k]["datagen_info/eef_pose"][()])[:, :3, 3] for k in names]


def _resample(p: np.ndarray, n: int = 50) -> np.ndarray:
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def path_diversity(paths: list[np.ndarray]) -> float:
    """Mean pairwise distance of arc-length-resampled paths (m)."""
    if len(paths) < 2:
        return float("nan")
    r = np.stack([_resample(p) for p in paths])
    d = np.linalg.norm(r[:, None] - r[None], axis=-1).mean(-1)
    return float(d[np.triu_indices(len(r), 1)].mean())


def coverage_per_demo(paths: list[np.ndarray], voxel: float = 0.02) -> float:
    """Distinct voxels visited by the set, per demo (comparable only at equal set sizes)."""
    if not paths:
        return float("nan")
    return len({tuple(v) for p in paths for v in np.floor(p / voxel).astype(int)}) / len(paths)


def jackknife(stat, items: list) -> tuple[float, float]:  # noqa: ANN001
    """The statistic and its jackknife standard error over ``items``."""
    full = stat(items)
    n = len(items)
    if n < 3:
        return full, float("nan")
    loo = np.array([stat(items[:i] + items[i + 1:]) for i in range(n)])
    return full, float(np.sqrt((n - 1) / n * ((loo - loo.mean()) ** 2).sum()))


# ---- report -------------------------------------------------------------------------------------

def _fmt(p: float, se: float) -> str:
    return f"{100 * p:5.1f} ± {100 * se:4.1f}"


def diversity(out: Path, task: str, rows: dict[str, dict], div_n: int | None) -> tuple[int, dict[str, tuple]]:
    """Demos per row used, and per row (path diversity, se, voxels per demo, se) on that many demos."""
    succ = [r["successes"] for r in rows.values()]
    n = min([div_n or 50, *succ]) if succ else 0
    stats = {}
    for name in rows:
        paths = eef_paths(out / task / name / "stage2.hdf5", n)
        stats[name] = (*jackknife(path_diversity, paths), *jackknife(coverage_per_demo, paths))
    return n, stats


def markdown_row(task: str, rows: dict[str, dict], out: Path, div_n: int | None) -> str:
    """The README's whole-table row: HybridGen-paper vs MimicGen-paper with margin, stage 1, diversity."""
    hg, mg = rows["hg_paper"], rows["mg_paper"]
    _, st = diversity(out, task, {"hg_paper": hg, "mg_paper": mg}, div_n)
    d, se, verdict = margin(hg, mg)
    call = "tie" if verdict.startswith("tie") else f"**{verdict}**"
    s1 = f"{hg['stage1_successes']}/{hg['stage1_attempts']}"
    (dh, dhs, ch, chs), (dm, dms, cm, cms) = st["hg_paper"], st["mg_paper"]
    pct = lambda r: f"{100 * r['rate']:.1f} ± {100 * rate_se(r['rate'], r['attempts']):.1f} %"  # noqa: E731
    return (f"| {task} | {pct(hg)} | {pct(mg)} | {100 * d:+.1f} ({100 * se:.1f}): {call} | {s1} | "
            f"{dh:.3f} ± {dhs:.3f} vs {dm:.3f} ± {dms:.3f} | {ch:.1f} ± {chs:.1f} vs {cm:.1f} ± {cms:.1f} | "
            f"{PUBLISHED.get(task, float('nan')):.1f} % |")


def report_task(task: str, rows: dict[str, dict], out: Path, div_n: int | None) -> list[str]:
    n, stats = diversity(out, task, rows, div_n)
    lines = [f"\n{task} (MimicGen paper {PUBLISHED.get(task, float('nan')):.1f} %; diversity on {n} demos per row)",
             f"{'row':<14} {'gen % ± se':>13} {'stage 1':>11} {'pool':>6} {'path div m ± se':>17} {'voxels/demo ± se':>17} {'s/att':>6}"]
    for name, r in rows.items():
        div, div_se, cov, cov_se = stats[name]
        s1 = f"{r['stage1_successes']}/{r['stage1_attempts']}" if "stage1_attempts" in r else "-"
        pool = "short" if r.get("pool_short") else ("ok" if "pool_short" in r else "-")
        lines.append(f"{name:<14} {_fmt(r['rate'], rate_se(r['rate'], r['attempts'])):>13} {s1:>11} {pool:>6} "
                     f"{div:8.3f} ± {div_se:6.3f} {cov:8.2f} ± {cov_se:6.2f} {r['s_per_attempt']:6.2f}")
    for a, b in [("hg_paper", "mg_paper"), ("hg_enhanced", "mg_enhanced"),
                 *[(f"hg_{x}", f"mg_{x}") for x in ("catch_up", "servo", "rigid", "symmetry", "snap")],
                 ("hg_symmetry", "mg_paper"), ("hg_snap", "hg_paper"), ("mg_snap", "mg_paper"), ("hg_ties", "hg_paper")]:
        if a in rows and b in rows:
            lines.append("  " + margin_line(a, b, rows[a], rows[b]) + agreement(out / task / a, out / task / b))
    return lines


def outcomes(cell: Path) -> dict[int, bool]:
    """Stage-2 outcome per attempt index, from the cell's attempt log."""
    log = cell / "stage2.hdf5.attempts.jsonl"
    if not log.exists():
        return {}
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    return {int(r["attempt"]): r["result"] == "success" for r in rows}


def agreement(cell_a: Path, cell_b: Path) -> str:
    """'; same outcome on k of n attempt seeds (both failed m)': are failures the scenes' or each method's?"""
    a, b = outcomes(cell_a), outcomes(cell_b)
    common = sorted(set(a) & set(b))
    if not common:
        return ""
    same = sum(a[i] == b[i] for i in common)
    both_failed = sum(not a[i] and not b[i] for i in common)
    return f"; same outcome on {same} of {len(common)} seeds (both failed {both_failed})"


def margin(ra: dict, rb: dict, names: tuple[str, str] = ("HybridGen", "MimicGen")) -> tuple[float, float, str]:
    """Rate difference a - b, its standard error, and the 2-se verdict naming the row ahead."""
    d = ra["rate"] - rb["rate"]
    se = float(np.hypot(rate_se(ra["rate"], ra["attempts"]), rate_se(rb["rate"], rb["attempts"])))
    # equal rates are a tie even when both are 0 or 100 % (se 0)
    verdict = "tie (< 2 se)" if d == 0 or abs(d) < 2 * se else f"{names[0 if d > 0 else 1]} ahead"
    return d, se, verdict


def margin_line(a: str, b: str, ra: dict, rb: dict) -> str:
    d, se, verdict = margin(ra, rb, (a, b))
    return f"{a} - {b}: {100 * d:+.1f} points (se {100 * se:.1f}): {verdict}"


def mean_se(cells: list[dict]) -> tuple[float, float]:
    if not cells:
        return float("nan"), float("nan")
    p = np.array([c["rate"] for c in cells])
    se = np.array([rate_se(c["rate"], c["attempts"]) for c in cells])
    return float(p.mean()), float(np.sqrt((se ** 2).sum()) / len(cells))


# ---- main ---------------------------------------------------------------------------------------

def plan_cells(args: argparse.Namespace) -> list[tuple[str, str]]:
    if args.cells:
        cells = [tuple(c.split(":", 1)) for c in args.cells]
        bad = [c for c in cells if len(c) != 2 or c[1] not in ROWS]
        if bad:
            raise SystemExit(f"--cells {bad}: expected TASK:ROW with ROW one of {list(ROWS)}")
        return cells  # type: ignore[return-value]
    if args.mode == "table":
        tasks = args.tasks or [t.name for t in all_tasks()]
        return [(t, r) for t in tasks for r in TABLE_ROWS]
    tasks = args.tasks or ["square_d1", "square_d2"]
    return [(t, r) for t in tasks for r in (args.rows or ABLATION_ROWS)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mode", choices=("table", "ablation"), default="ablation")
    p.add_argument("--tasks", nargs="+", default=None)
    p.add_argument("--rows", nargs="+", default=None, choices=list(ROWS))
    p.add_argument("--cells", nargs="+", default=None, help="TASK:ROW cells to run (default: the mode's)")
    p.add_argument("--attempts", type=int, default=100, help="stage-2 attempts per cell")
    p.add_argument("--pool", type=int, default=50, help="stage-1 demos per HybridGen row (the paper's 50)")
    p.add_argument("--seed", type=int, default=0, help="stage-2 attempt seeds (stage 1 uses seed + 1000)")
    p.add_argument("--source-seed", type=int, default=0)
    p.add_argument("--div-n", type=int, default=None, help="demos per row for diversity (default: min successes, <= 50)")
    p.add_argument("--out", default="out/compare")
    p.add_argument("--jobs", type=int, default=1, help="cells run in this many processes")
    p.add_argument("--markdown", action="store_true", help="table mode: also print the README's rows")
    args = p.parse_args()
    out = Path(args.out)
    cells = plan_cells(args)
    for fam in sorted({get_task(t).family for t, _ in cells}):
        family_sources(out, fam, args.source_seed)
    jobs = [(t, ROWS[r], out / "sources" / f"{get_task(t).family}.hdf5", out / t / r, args.attempts, args.pool, args.seed)
            for t, r in cells]
    jobs.sort(key=lambda j: j[1].method != "hybridgen")  # long cells first
    print(f"{len(jobs)} cells, {args.attempts} stage-2 attempts each, pool {args.pool}, {args.jobs} processes -> {out}",
          flush=True)
    t0 = time.perf_counter()
    results: dict[str, dict[str, dict]] = {}
    if args.jobs > 1:
        with mp.get_context("fork").Pool(args.jobs, maxtasksperchild=1) as pool:
            stream = pool.imap_unordered(_cell_job, jobs)
            for r in stream:
                results.setdefault(r["task"], {})[r["row"]] = r
                print(f"done {r['task']}:{r['row']} {100 * r['rate']:.1f} % of {r['attempts']}", flush=True)
    else:
        for j in jobs:
            r = run_cell(*j)
            results.setdefault(r["task"], {})[r["row"]] = r
            print(f"done {r['task']}:{r['row']} {100 * r['rate']:.1f} % of {r['attempts']}", flush=True)
    order = [t for t, _ in cells]
    for task in sorted(results, key=order.index):
        rows = {r: results[task][r] for r in ROWS if r in results[task]}
        print("\n".join(report_task(task, rows, out, args.div_n)))
    print(f"\n{time.perf_counter() - t0:.0f} s wall")
    if args.mode == "table":
        tasks = sorted(results, key=order.index)
        out_kv = []
        for label, subset in (("mean", tasks), ("hardest", hardest(tasks))):
            for short, row in (("hybridgen", "hg_paper"), ("mimicgen", "mg_paper")):
                m, se = mean_se([results[t][row] for t in subset if row in results[t]])
                print(f"{label:<8} {short:<10} {_fmt(m, se)} over {len(subset)} variants")
                out_kv.append(f"{label}_{short}={m:.3f}")
        if args.markdown:
            print("\n" + "\n".join(markdown_row(t, results[t], out, args.div_n) for t in tasks
                                    if {"hg_paper", "mg_paper"} <= set(results[t])))
        print("RESULT " + " ".join(out_kv))
    else:
        print("RESULT " + " ".join(f"{t}_{r}={results[t][r]['rate']:.3f}" for t in results for r in results[t]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
