"""Sub-goal ends: a model's split that leaves the grasp inside a plannable run, with each ``subgoal_ends`` mode.

Stage-1 attempts on Square from 10 scripted square_d0 sources whose first subtask (approach and
grasp) is relabelled R, as a model told that grasping is a skill answers. Two programs:
``bundled`` (the hand-written program on its named keypoints: stage 1 aims at the nut handle)
and ``model`` (tests/data/square_three_stage_program.py.txt on the keypoints extracted in
source demo 0's scene, the way a chat model numbered from the image answers: its keypoint 1 is
whichever nut part got number 1). Same attempt seeds for every mode.

    .venv/bin/python bench/subgoal.py [--task square_d0] [--attempts 20] [--out DIR]

The sources are ``bench/compare.py``'s: DIR/sources/square.hdf5 (made once).

Ends with ``RESULT <program>_<mode>=<rate> ...``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from hybridgen.constraints.program import parse_program
from hybridgen.constraints.store import load_stored_program
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.generation.attempt import run_attempt
from hybridgen.generation.config import GenerationConfig
from hybridgen.generation.pipeline import hybrid_generation, hybrid_planner
from hybridgen.generation.replan import ReplanContext
from hybridgen.keypoints.command import source_scene
from hybridgen.keypoints.serialize import read_proposal
from hybridgen.planning import PlannerConfig
from hybridgen.segmentation.boundaries import subtask_segments
from hybridgen.sim import make_env

# a sibling in bench/ (running this file puts its folder on sys.path)
from compare import family_sources

MODEL_PROGRAM = Path(__file__).parents[1] / "tests" / "data" / "square_three_stage_program.py.txt"


def sources_with_grasp_in_r(src: Path, task: str) -> list:
    env = make_env(task)
    sources = load_sources(src)
    for s in sources:
        lab = np.asarray(s.extra["pose_labels"], dtype="S1").copy()
        lab[: subtask_segments(s, env.task)[0][1]] = b"R"
        s.extra["pose_labels"] = lab
    env.close()
    return sources


def programs(src: Path, sources: list) -> dict:
    bundled = ReplanContext.from_bundled("square", load_stored_program(src))
    tmp = Path(tempfile.mkdtemp())
    env = make_env("square_d0")
    source_scene(sources[0].states[0], sources[0].model_xml, env).write(tmp / "kp.png", tmp / "kp.json")
    env.close()
    model = parse_program(MODEL_PROGRAM.read_text(), "model-style answer")
    return {"bundled": (bundled.program, bundled.keypoints), "model": (model, list(read_proposal(tmp / "kp.json")))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="square_d0")
    p.add_argument("--attempts", type=int, default=20)
    p.add_argument("--out", default="out/bench_subgoal")
    p.add_argument("--seed", type=int, default=5000)
    args = p.parse_args()
    src = family_sources(Path(args.out), "square", seed=0)
    sources = sources_with_grasp_in_r(src, args.task)
    cfg = replace(hybrid_generation(GenerationConfig(task=args.task, num=1)), replan="planner")
    env = make_env(args.task)
    print(f"{'program':<8} {'mode':<6} {'success':>12} {'past grasp':>10}  sub-goal ends")
    out = []
    for name, (program, keypoints) in programs(src, sources).items():
        for mode in ("check", "move"):
            ctx = ReplanContext(program, keypoints, hybrid_planner(PlannerConfig(subgoal_ends=mode)))
            res = [run_attempt(env, sources, cfg, args.seed + i, ctx=ctx) for i in range(args.attempts)]
            k = sum(r.success for r in res)
            se = math.sqrt(k / args.attempts * (1 - k / args.attempts) / args.attempts)
            grasped = sum(r.failed_subtask != 0 for r in res)
            print(f"{name:<8} {mode:<6} {k:>3}/{args.attempts} ({100 * se:.0f} se) {grasped:>7}/{args.attempts}  {ctx.subgoals}",
                  flush=True)
            out.append(f"{name}_{mode}={k / args.attempts:.3f}")
    env.close()
    print("RESULT " + " ".join(out))


if __name__ == "__main__":
    main()
