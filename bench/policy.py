"""Policies trained on HybridGen vs MimicGen data (the paper's Table 1 protocol, CPU budget).

From one file of 10 scripted square_d0 sources, each cell (task x method) generates ``--demos``
demos with ``hybridgen run --method hybridgen|mimicgen`` (the paper's execution mode), trains a
BC-RNN low-dim policy with the ``cpu`` preset (``hybridgen train``), and evaluates it for
``--episodes`` rollouts in our simulator (``hybridgen eval``). Tasks: square_d0 and square_d1.

    python bench/policy.py --out out/bench_policy [--jobs 2] [--cells square_d0:hybridgen ...]
                           [--demos 1000] [--epochs N] [--episodes 50] [--eval-every N]

Every step runs the ``hybridgen`` CLI in a subprocess (its log: ``OUT/<task>/<method>/<step>.log``)
and every step resumes: generation reruns resume, training resumes from ``last.pth``, and a cell
with ``result.json`` is done (so a killed bench reruns only what is missing). With
``--eval-every N`` the trainer evaluates every N epochs and the cell reports the best checkpoint
(the paper's max over checkpoints); otherwise the last checkpoint is evaluated once.

Last line: RESULT d0_hybridgen=<x> d0_mimicgen=<x> d1_hybridgen=<x> d1_mimicgen=<x>  (success %, nan if not run)
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import re
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

TASKS = ("square_d0", "square_d1")
METHODS = ("hybridgen", "mimicgen")
SOURCE_TASK = "square_d0"
PAPER_TEX = Path(__file__).resolve().parents[1].parent / "shared" / "paper" / "hybridgen_paper.tex"
_ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}


@dataclass(frozen=True)
class Options:
    out: str
    demos: int
    stage1: int
    epochs: int | None
    episodes: int
    eval_every: int | None
    horizon: int | None
    seed: int
    workers: int
    execution: str | None  # None: this `hybridgen run` has no --execution switch


@dataclass(frozen=True)
class Cell:
    task: str
    method: str

    @property
    def key(self) -> str:  # d0_hybridgen
        return f"{self.task.split('_')[-1]}_{self.method}"

    def dir(self, out: str) -> Path:
        return Path(out) / self.task / self.method


# ----------------------------------------------------------------------------- subprocess steps
def hybridgen(args: list[str], log: Path) -> None:
    """Run ``hybridgen ARGS`` (this interpreter), output to ``log``; a failure stops the cell."""
    cmd = [sys.executable, "-m", "hybridgen.cli", *args]
    with open(log, "a") as f:
        f.write(f"$ {' '.join(cmd)}\n")
        f.flush()
        rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, env=_ENV)
    if rc != 0:
        raise RuntimeError(f"`hybridgen {' '.join(args)}` failed (exit {rc}); see {log}")


def run_has_execution_switch() -> bool:
    """Whether ``hybridgen run`` takes ``--execution paper|enhanced``."""
    out = subprocess.run([sys.executable, "-m", "hybridgen.cli", "run", "--help"], capture_output=True, text=True,
                         env=_ENV).stdout
    return "--execution" in out


def sources(opt: Options) -> Path:
    """OUT/sources.hdf5: 10 scripted square_d0 demos, shared by every cell."""
    path = Path(opt.out) / "sources.hdf5"
    if not path.exists():
        tmp = Path(opt.out) / "sources.tmp.hdf5"
        tmp.unlink(missing_ok=True)
        hybridgen(["collect", "--task", SOURCE_TASK, "-n", "10", "--seed", str(opt.seed), "--out", str(tmp)],
                  Path(opt.out) / "sources.log")
        os.replace(tmp, path)
    return path


def generate(cell: Cell, src: Path, opt: Options) -> tuple[Path, dict]:
    d = cell.dir(opt.out) / "gen"
    args = ["run", "--task", cell.task, "--method", cell.method, "--source", str(src), "--source-task", SOURCE_TASK,
            "--num", str(opt.demos), "--stage1", str(opt.stage1), "--seed", str(opt.seed), "--out", str(d),
            "--workers", str(opt.workers), "--progress", "false"]
    if opt.execution:
        args += ["--execution", opt.execution]
    hybridgen(args, cell.dir(opt.out) / "generate.log")
    summary = json.loads((d / "run.json").read_text())
    stage = summary["mimicgen" if cell.method == "mimicgen" else "stage2"]
    return Path(stage["file"]), {"successes": stage["successes"], "attempts": stage["attempts"],
                                 "success_rate": stage["success_rate"]}


def train(cell: Cell, data: Path, opt: Options) -> dict:
    d = cell.dir(opt.out) / "train"
    done = d / "train.json"
    if done.exists():
        prev = json.loads(done.read_text())
        wanted = opt.epochs or prev["preset"]["epochs"]
        if prev["epochs_done"] >= wanted:
            return prev
    args = ["train", str(data), "--algo", "bc_rnn", "--obs", "low_dim", "--preset", "cpu", "--seed", str(opt.seed),
            "--out", str(d), "--task", cell.task, "--quiet"]
    if opt.epochs:
        args += ["--epochs", str(opt.epochs)]
    if opt.eval_every:
        args += ["--eval-every", str(opt.eval_every), "--eval-episodes", str(opt.episodes)]
    if (d / "last.pth").exists():
        args.append("--resume")
    hybridgen(args, cell.dir(opt.out) / "train.log")
    return json.loads(done.read_text())


def evaluate(cell: Cell, trained: dict, opt: Options) -> dict:
    if opt.eval_every and trained.get("best"):
        best = trained["best"]
        return {"successes": best["successes"], "episodes": best["episodes"], "success_rate": best["success_rate"],
                "checkpoint": trained["best_checkpoint"], "epoch": best["epoch"]}
    out = cell.dir(opt.out) / "eval.json"
    if not out.exists():
        args = ["eval", trained["last"], "--task", cell.task, "--episodes", str(opt.episodes), "--seed",
                str(opt.seed), "--json", str(out), "--quiet"]
        if opt.horizon:
            args += ["--horizon", str(opt.horizon)]
        hybridgen(args, cell.dir(opt.out) / "eval.log")
    d = json.loads(out.read_text())
    return {"successes": d["successes"], "episodes": d["episodes"], "success_rate": d["success_rate"],
            "checkpoint": trained["last"], "epoch": trained["epochs_done"]}


def run_cell(cell: Cell, opt: Options) -> dict:
    """Generate, train, evaluate one cell (each step resumes); writes and returns result.json."""
    path = cell.dir(opt.out) / "result.json"
    if path.exists():
        return json.loads(path.read_text())
    cell.dir(opt.out).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data, gen = generate(cell, Path(opt.out) / "sources.hdf5", opt)
    t1 = time.perf_counter()
    trained = train(cell, data, opt)
    t2 = time.perf_counter()
    ev = evaluate(cell, trained, opt)
    res = {"task": cell.task, "method": cell.method, "dataset": str(data), "generation": gen,
           "train": {"epochs": trained["epochs_done"], "steps_per_second": trained["steps_per_second"],
                     "train_seconds": trained["train_seconds"], "final_loss": (trained["epoch_loss"] or [None])[-1]},
           "eval": ev, "seconds": {"generate": t1 - t0, "train": t2 - t1, "eval": time.perf_counter() - t2},
           "options": asdict(opt)}
    tmp = path.with_name("result.json.tmp")
    tmp.write_text(json.dumps(res, indent=2))
    os.replace(tmp, path)
    return res


def _cell_job(job: tuple[Cell, Options]) -> dict:
    cell, opt = job
    try:
        return run_cell(cell, opt)
    except Exception as exc:  # noqa: BLE001 - report and let the other cells finish
        print(f"[{cell.task} {cell.method}] failed: {exc}", flush=True)
        return {"task": cell.task, "method": cell.method, "error": str(exc)}


# ----------------------------------------------------------------------------- the paper's numbers
def paper_table(path: Path) -> dict[str, tuple[float, float]]:
    """Table 1 of the paper (.tex): 'Square $D_k$' -> (MimicGen %, HybridGen %)."""
    if not path.exists():
        return {}
    num = r"\$(?:\\mathbf\{)?\s*([\d.]+)\s*\\pm"
    rows = {}
    for m in re.finditer(r"Square \$D_(\d)\$\s*&\s*" + num + r".*?&\s*" + num, path.read_text()):
        rows[f"square_d{m.group(1)}"] = (float(m.group(2)), float(m.group(3)))
    return rows


def report(results: list[dict], paper: dict[str, tuple[float, float]]) -> str:
    by = {(r["task"], r["method"]): r for r in results}
    lines = [f"{'task':<10} {'method':<10} {'demos':>6} {'gen %':>6} {'policy %':>9} {'paper %':>8} "
             f"{'steps/s':>8} {'train min':>9}"]
    for task in TASKS:
        for col, method in ((1, "hybridgen"), (0, "mimicgen")):
            r = by.get((task, method))
            ref = paper.get(task, (float("nan"),) * 2)[col]
            if r is None or "error" in r:
                lines.append(f"{task:<10} {method:<10} {'-':>6} {'-':>6} {'-':>9} {ref:>8.1f}  "
                             f"{r['error'] if r else '(not run)'}")
                continue
            g, e, t = r["generation"], r["eval"], r["train"]
            pol = f"{100 * e['success_rate']:.1f}"
            lines.append(f"{task:<10} {method:<10} {g['successes']:>6} {100 * g['success_rate']:>6.1f} "
                         f"{pol + ' (' + str(e['successes']) + '/' + str(e['episodes']) + ')':>9} {ref:>8.1f} "
                         f"{t['steps_per_second']:>8.1f} {t['train_seconds'] / 60:>9.1f}")
    return "\n".join(lines)


def result_line(results: list[dict]) -> str:
    by = {(r["task"], r["method"]): r for r in results if "error" not in r}
    parts = []
    for task in TASKS:
        for method in METHODS:
            r = by.get((task, method))
            x = f"{100 * r['eval']['success_rate']:.1f}" if r else "nan"
            parts.append(f"{Cell(task, method).key}={x}")
    return "RESULT " + " ".join(parts)


# ----------------------------------------------------------------------------- main
def parse_cells(names: list[str] | None) -> list[Cell]:
    if not names:
        return [Cell(t, m) for t in TASKS for m in METHODS]
    cells = []
    for name in names:
        task, _, method = name.partition(":")
        if task not in TASKS or method not in METHODS:
            raise SystemExit(f"--cells: {name!r} is not TASK:METHOD with TASK in {TASKS} and METHOD in {METHODS}")
        cells.append(Cell(task, method))
    return cells


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/bench_policy")
    p.add_argument("--cells", nargs="*", default=None, help="TASK:METHOD, e.g. square_d0:hybridgen (default: all 4)")
    p.add_argument("--demos", type=int, default=1000, help="generated demos per cell")
    p.add_argument("--stage1", type=int, default=50, help="HybridGen stage-1 demos")
    p.add_argument("--epochs", type=int, default=None, help="training epochs (default: the cpu preset's)")
    p.add_argument("--episodes", type=int, default=50, help="evaluation rollouts")
    p.add_argument("--eval-every", type=int, default=None, help="evaluate every N epochs; report the best")
    p.add_argument("--horizon", type=int, default=None, help="rollout steps (default: the task's horizon)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="attempt processes per generation")
    p.add_argument("--jobs", type=int, default=1, help="cells in parallel processes")
    p.add_argument("--execution", default="paper", help="`hybridgen run --execution` (passed when run has it)")
    p.add_argument("--paper", default=str(PAPER_TEX), help="the paper's .tex (Table 1)")
    a = p.parse_args(argv)
    execution = a.execution if run_has_execution_switch() else None
    if execution is None:
        print("note: `hybridgen run` has no --execution switch here; generating with its default execution")
    opt = Options(out=a.out, demos=a.demos, stage1=a.stage1, epochs=a.epochs, episodes=a.episodes,
                  eval_every=a.eval_every, horizon=a.horizon, seed=a.seed, workers=a.workers, execution=execution)
    cells = parse_cells(a.cells)
    Path(a.out).mkdir(parents=True, exist_ok=True)
    sources(opt)
    jobs = [(c, opt) for c in cells]
    if a.jobs > 1 and len(jobs) > 1:
        with mp.get_context("spawn").Pool(min(a.jobs, len(jobs))) as pool:
            results = pool.map(_cell_job, jobs)
    else:
        results = [_cell_job(j) for j in jobs]
    done = [json.loads((c.dir(a.out) / "result.json").read_text()) for c in parse_cells(None)
            if (c.dir(a.out) / "result.json").exists()]
    results = done + [r for r in results if "error" in r]
    print(report(results, paper_table(Path(a.paper))))
    print(result_line(results))
    return 0 if all("error" not in r for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
