"""``hybridgen`` command line: one thin function per subcommand.

Options of ``generate`` and ``run`` are built from the config dataclasses
(:mod:`hybridgen.config`, via :mod:`hybridgen.options`): each flag is a field, documented
where it is consumed, so the CLI and the Python API cannot drift apart. Library code raises
typed errors; only :func:`main` turns them into a message and an exit status.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from . import options
from .config import GenerationConfig, ParallelConfig, RunConfig
from .errors import HybridGenError
from .sources.collect import CollectConfig


def _cmd_tasks(args: argparse.Namespace) -> int:
    from .tasks import all_tasks

    for spec in all_tasks():
        print(spec.summary())
    return 0


def _write_video(path: str, env, demos) -> None:
    """MP4 of demos replayed from their stored states (agentview, control rate)."""
    import imageio
    import numpy as np

    from .segmentation.replay import render_demo_video

    frames = []
    for states, xml in demos:
        frames.append(render_demo_video(env, states, model_xml=xml, height=256, width=256).frames)
    imageio.mimwrite(path, np.concatenate(frames), fps=20, macro_block_size=1)


def _cmd_collect(args: argparse.Namespace) -> int:
    import numpy as np

    from .dataset.hdf5 import DatasetWriter
    from .sim import make_env
    from .sources.collect import collect

    cfg = options.build(CollectConfig, args)
    if os.path.exists(args.out):
        raise HybridGenError(f"{args.out} already exists; choose another --out")
    cameras = _cameras(args.camera_obs)
    env = make_env(args.task)
    writer = DatasetWriter(args.out, env.env_args())
    t0 = time.perf_counter()
    demos, stats = collect(env, args.n, seed=cfg.seed, max_attempts=cfg.max_attempts, on_demo=writer.add,
                           cameras=cameras, workers=cfg.workers)
    writer.close()
    d = stats.as_dict()
    print(
        f"collected {d['successes']} successful demos of {args.task} in {d['attempts']} attempts "
        f"({d['failed']} failed, {d['sim_errors']} simulator errors) in {time.perf_counter() - t0:.1f} s -> {args.out}"
    )
    if args.video:
        path = str(Path(args.out).with_suffix(".mp4"))
        _write_video(path, env, [(np.asarray(ep.states), ep.model_xml) for ep in demos[: args.video_demos]])
        print(f"video: {path}")
    return 0


def _cmd_prepare(args: argparse.Namespace) -> int:
    from .dataset.hdf5 import read_env_args
    from .sim import make_env
    from .dataset.validate import check_input
    from .sources.prepare import prepare, task_for

    check_input(args.input, "prepare", args.task)
    task = args.task or task_for(read_env_args(args.input))
    if not task:
        raise HybridGenError(f"{args.input}: cannot tell the task variant from its env_args; pass --task")
    print(prepare(args.input, args.out, make_env(task)).text())
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .dataset.validate import check_input

    print(check_input(args.file, args.for_command or "inspect").text())
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    import h5py
    import numpy as np

    from .dataset.hdf5 import _attr_str, demo_names, read_env_args
    from .dataset.validate import robosuite_version
    from .sim import SimState, make_env
    from .sim.legacy import model_origin
    from .dataset.validate import check_input
    from .sources.prepare import task_for

    check_input(args.file, "replay", args.task)
    task = args.task or task_for(read_env_args(args.file))
    if not task:
        raise HybridGenError(f"{args.file}: env_args has no 'hybridgen_task'; pass --task")
    env = make_env(task)
    with h5py.File(args.file, "r") as f:
        names, version = (demo_names(f) if args.all else [f"demo_{args.demo}"]), robosuite_version(f)
    frames, ok = [], {}
    for name in names:
        with h5py.File(args.file, "r") as f:
            if name not in f["data"]:
                raise HybridGenError(f"{args.file}: no data/{name}")
            g = f["data"][name]
            if "states" not in g:
                raise HybridGenError(f"{args.file}: data/{name}/states: missing; `hybridgen replay` starts from states[0]")
            states, actions, xml = g["states"][()], g["actions"][()], _attr_str(g.attrs.get("model_file", ""))
        try:
            env.set_state(SimState(flat=states[0], model_xml=xml))
        except HybridGenError as exc:
            raise HybridGenError(f"{args.file}: data/{name}: {exc}") from exc
        how = model_origin(xml, env.model_xml())
        success = False
        for a in actions:
            if args.video:
                frames.append(env.render("agentview", 256, 256).rgb)
            env.step(np.asarray(a))
            success |= env.is_success()
        ok[name] = success
        note = "" if how == "stored" else f" (robosuite {version or 'unknown'} file; model {how})"
        print(f"{args.file} {name}: replayed {len(actions)} actions: {'SUCCESS' if success else 'FAILURE'}{note}")
    if args.all:
        print(f"{sum(ok.values())}/{len(ok)} demos replay to success from their first stored state")
    if args.video:
        import imageio

        imageio.mimwrite(args.video, np.stack(frames), fps=20, macro_block_size=1)
        print(f"video: {args.video}")
    return 0 if all(ok.values()) else 1


def _cameras(size: int) -> tuple[tuple[str, int, int], ...]:
    """``--camera-obs SIZE``: record agentview + wrist images (robomimic's keys) at SIZE x SIZE; 0: none."""
    if size < 0:
        raise HybridGenError(f"--camera-obs {size}: expected a size in pixels (0: no images)")
    from .training.images import camera_obs

    return camera_obs(size) if size else ()


def _cmd_generate(args: argparse.Namespace) -> int:
    from .dataset.hdf5 import load_sources
    from .dataset.validate import check_input
    from .generation.generate import generate, stats_path
    from .sim import make_env

    cfg = options.build(GenerationConfig, args)
    par = options.build(ParallelConfig, args)
    cameras = _cameras(args.camera_obs)
    check_input(args.source, "generate", cfg.task)
    sources = load_sources(args.source)
    env = make_env(cfg.task)
    stats = generate(env, sources, cfg, args.out, resume=args.resume, progress=not args.quiet, workers=par.workers,
                     ray=par.ray, cameras=cameras)
    d = stats.as_dict()
    print(
        f"{cfg.task}: {d['successes']} successes in {d['attempts']} attempts "
        f"({100 * d['success_rate']:.1f}%), {d['seconds_per_attempt']:.2f} s/attempt -> {args.out} "
        f"(stats: {stats_path(args.out)})"
    )
    return 0


def _cmd_keypoints(args: argparse.Namespace) -> int:
    from .keypoints.command import run_keypoints

    rec = run_keypoints(args.task, args.seed, args.clip, args.out, args.json, bandwidth=args.bandwidth,
                        part_size=args.part_size)
    print(f"{len(rec['keypoints'])} keypoints ({rec['source']}) -> {args.out}" + (f", {args.json}" if args.json else ""))
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    from functools import partial

    from .dataset.hdf5 import load_sources
    from .keypoints.command import annotated_scene, source_scene
    from .dataset.validate import check_input
    from .segmentation.analyze import analyze_sources, write_prompts

    check_input(args.source, "analyze", args.task)
    first = load_sources(args.source)[0]
    scene = partial(annotated_scene, first.states[0], first.model_xml)
    if args.print_prompt:
        written, index = write_prompts(args.source, args.task, args.print_prompt,
                                       scene=partial(source_scene, first.states[0], first.model_xml))
        for w in written:
            print(f"{w.name}: {w.prompt} + {', '.join(m['file'] for m in w.media) or 'no media'}")
        print(f"prompts written to {args.print_prompt} (index: {index}); ask a model with them, then run\n"
              f"  hybridgen run --source {args.source} --task {args.task} --constraints ANSWER.py --labels LABELS.json "
              f"--keypoints {Path(args.print_prompt) / 'keypoints.json'}  (fill {Path(args.print_prompt) / 'labels.template.json'})")
        return 0
    result = analyze_sources(
        args.source, args.task, vlm=args.vlm, model=args.model, cache_dir=args.vlm_cache, base_url=args.base_url,
        contacts=args.contacts, program_out=args.program_out, keypoint_image=None if args.vlm == "offline" else scene,
        labels_file=args.labels, program_file=args.constraints,
    )
    print(result.report())
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .generation.pipeline import run_pipeline
    from .report import write_report

    from .dataset.validate import check_input

    cfg = options.build(RunConfig, args)
    if cfg.source:
        check_input(cfg.source, "inspect", cfg.source_task or cfg.task)
    summary = run_pipeline(cfg)
    report = write_report(cfg.out)
    for stage in ("stage1", "stage2", "mimicgen"):
        if stage in summary:
            s = summary[stage]
            print(f"{stage}: {s['successes']} successes in {s['attempts']} attempts ({100 * s['success_rate']:.1f}%) -> {s['file']}")
            if s.get("planner_calls"):
                print(f"  {_planner_line(s)}")
    print(f"run summary: {Path(cfg.out) / 'run.json'}\nreport: {report}")
    return 0


def _planner_line(s: dict) -> str:
    """Planner calls, fallbacks and the sub-goal outcomes at runs that end at a grasp or release."""
    out = f"planner: {s['planner_calls']} calls, {s['planner_failures']} fell back to the source path"
    ends = s.get("subgoal_ends") or {}
    if ends:
        out += "; sub-goals at grasp/release ends: " + ", ".join(f"{k} {v}" for k, v in sorted(ends.items()))
    return out


def _cmd_constraints(args: argparse.Namespace) -> int:
    from .constraints.check import check_file

    return check_file(args.file, num_keypoints=args.num_keypoints, time_limit=args.time_limit)


def _cmd_demo(args: argparse.Namespace) -> int:
    """The main job on the embedded default: ``hybridgen run`` on square_d0, offline VLM, small sizes."""
    import h5py
    import numpy as np

    from .dataset.validate import validate
    from .generation.pipeline import run_pipeline
    from .report import write_report
    from .sim import make_env

    cfg = RunConfig(task=args.task, out=args.out, sources=10, stage1=args.stage1, num=args.num, seed=args.seed,
                    max_attempts_factor=args.max_attempts_factor)
    summary = run_pipeline(cfg)
    final = Path(summary["stage2"]["file"])
    print(validate(final).text())
    with h5py.File(final, "r") as f:
        names = sorted(f["data"].keys(), key=lambda s: int(s.split("_")[1]))[:3]
        demos = [(np.asarray(f["data"][n]["states"][()]), str(f["data"][n].attrs["model_file"])) for n in names]
    video = final.with_suffix(".mp4")
    if demos:
        _write_video(str(video), make_env(args.task), demos)
    report = write_report(args.out)
    out = Path(args.out)
    for stage in ("stage1", "stage2"):
        s = summary[stage]
        print(f"{stage}: {s['successes']} demos in {s['attempts']} attempts ({100 * s['success_rate']:.1f}%) -> {s['file']}")
    print(f"dataset: {final}\nstats:   {out / 'run.json'} (and {final}.stats.json)\n"
          f"video:   {video if demos else '(no successes)'}\nkeypoints: {out / 'keypoints.png'}\nreport:  {report}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import write_report

    print(f"report: {write_report(args.dir, videos=args.videos, size=args.video_size)}")
    return 0


# ----------------------------------------------------------------------------- training (hybridgen.training)
def _cmd_train(args: argparse.Namespace) -> int:
    from .dataset.validate import check_input
    from .training.trainer import TrainRequest, train

    check_input(args.dataset, "train", args.task)
    req = TrainRequest(
        dataset=args.dataset, out=args.out, algo=args.algo, obs=args.obs, seed=args.seed, preset=args.preset,
        epochs=args.epochs, eval_every=args.eval_every, eval_episodes=args.eval_episodes, eval_task=args.task,
        save_every=args.save_every, resume=args.resume, progress=not args.quiet, threads=args.threads,
    )
    res = train(req)
    print(f"trained {args.algo} ({args.obs}, preset {args.preset}) for {res.epochs_done} epochs "
          f"({res.steps_per_second:.1f} steps/s, {res.train_seconds / 60:.1f} min) -> {res.last}")
    if res.best is not None:
        print(f"best checkpoint: epoch {res.best.epoch}, success {res.best.successes}/{res.best.episodes} "
              f"({100 * res.best.success_rate:.1f}%) -> {res.best_checkpoint}")
    print(f"config: {res.config}\nsummary: {Path(res.out) / 'train.json'}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from .training.evaluate import evaluate_checkpoint

    out_json = args.json or str(Path(args.checkpoint).with_name(f"eval_{args.task}_seed{args.seed}.json"))
    res = evaluate_checkpoint(args.checkpoint, args.task, episodes=args.episodes, seed=args.seed, video=args.video,
                              out_json=out_json, horizon=args.horizon, progress=not args.quiet)
    print(f"{args.checkpoint} on {args.task}: {res.successes}/{res.episodes} successes "
          f"({100 * res.success_rate:.1f}%), horizon {res.horizon}, {res.seconds:.0f} s -> {out_json}")
    if args.video:
        print(f"video: {args.video}")
    return 0


def _cmd_add_images(args: argparse.Namespace) -> int:
    from .training.images import add_images

    res = add_images(args.file, size=args.size, task=args.task, progress=not args.quiet)
    print(f"{args.file}: images ({res.size}x{res.size}) rendered for {res.rendered_demos} demos, "
          f"{res.skipped_demos} already had them; {res.frames} steps in {res.seconds:.1f} s "
          f"({1000 * res.seconds_per_frame:.1f} ms per camera image)")
    return 0


def _cmd_export_lerobot(args: argparse.Namespace) -> int:
    from .dataset.lerobot import export_lerobot

    print(export_lerobot(args.dataset, args.out, fps=args.fps, repo_id=args.repo_id, videos=args.videos,
                         overwrite=args.overwrite).text())
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .report.rerun_view import export_rerun

    print(export_rerun(args.file, args.demo, args.out, keypoints=args.keypoints, render=args.render,
                       task=args.task).text())
    return 0


def _add_training_commands(sub) -> None:  # noqa: ANN001 - argparse's private subparsers type
    from .training import ALGOS, OBS_KINDS, PRESET_NAMES

    t = sub.add_parser("train", help="train a robomimic policy (BC-RNN, BC-Transformer, Diffusion Policy) on a dataset")
    t.add_argument("dataset")
    t.add_argument("--algo", choices=ALGOS, default="bc_rnn")
    t.add_argument("--obs", choices=OBS_KINDS, default="low_dim")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help="run folder: checkpoints, config.json, train.json")
    t.add_argument("--preset", choices=PRESET_NAMES, default="paper",
                   help="paper: the appendix's hyperparameters; cpu: a budget for a 2-core machine")
    t.add_argument("--epochs", type=int, default=None, help="override the preset's epoch count")
    t.add_argument("--eval-every", dest="eval_every", type=int, default=None,
                   help="evaluate every N epochs in our simulator (best checkpoint -> best.pth)")
    t.add_argument("--eval-episodes", dest="eval_episodes", type=int, default=50)
    t.add_argument("--task", default=None, help="evaluation task (default: the dataset's env_args)")
    t.add_argument("--save-every", dest="save_every", type=int, default=None, help="write last.pth every N epochs")
    t.add_argument("--threads", type=int, default=1,
                   help="torch threads (default 1: on a shared 2-core CPU two threads were ~8x slower)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out from its last.pth")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(fn=_cmd_train)

    e = sub.add_parser("eval", help="roll out a trained checkpoint in our simulator: success rate + per-episode JSON")
    e.add_argument("checkpoint")
    e.add_argument("--task", required=True)
    e.add_argument("--episodes", type=int, default=50)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--horizon", type=int, default=None, help="steps per episode (default: the task's horizon)")
    e.add_argument("--video", default=None, help="MP4 of the first 3 episodes (agentview)")
    e.add_argument("--json", default=None, help="outcome file (default: eval_<task>_seed<S>.json beside CKPT)")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(fn=_cmd_eval)

    ai = sub.add_parser("add-images", help="render agentview + wrist camera observations from stored states")
    ai.add_argument("file")
    ai.add_argument("--size", type=int, default=84)
    ai.add_argument("--task", default=None, help="task variant (default: from the file's env_args)")
    ai.add_argument("--quiet", action="store_true")
    ai.set_defaults(fn=_cmd_add_images)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hybridgen", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    sub.add_parser("tasks", help="list task variants with objects, ranges and subtasks").set_defaults(fn=_cmd_tasks)

    c = sub.add_parser("collect", help="collect successful source demos with the scripted expert")
    c.add_argument("--task", required=True)
    c.add_argument("-n", type=int, default=10)
    c.add_argument("--out", required=True)
    options.add_options(c, CollectConfig)
    c.add_argument("--video", action="store_true", help="also write <out>.mp4 of the first demos")
    c.add_argument("--video-demos", type=int, default=3)
    c.add_argument("--camera-obs", type=int, default=0, metavar="SIZE",
                   help="also record obs/agentview_image and obs/robot0_eye_in_hand_image at SIZE px (0: none)")
    c.set_defaults(fn=_cmd_collect)

    pr = sub.add_parser("prepare", help="add the per-step record to a robomimic dataset by replaying its states "
                                        "(robosuite 1.2-1.4 files too)")
    pr.add_argument("input")
    pr.add_argument("--task", default=None, help="task variant (default: from the file's env_args, e.g. Square_D1)")
    pr.add_argument("--out", required=True)
    pr.set_defaults(fn=_cmd_prepare)

    i = sub.add_parser("inspect", help="check robomimic's required keys, summarise, and say what each command needs")
    i.add_argument("file")
    i.add_argument("--for", dest="for_command", default=None, choices=("prepare", "replay", "generate", "analyze", "train"),
                   help="fail (exit 2) naming the key this command needs that the file lacks")
    i.add_argument("--no-datagen", action="store_true", help="kept for old scripts: datagen_info is reported per command now")
    i.set_defaults(fn=_cmd_inspect)

    r = sub.add_parser("replay", help="replay a demo's actions from its initial state and report success")
    r.add_argument("file")
    r.add_argument("--demo", type=int, default=0)
    r.add_argument("--all", action="store_true", help="replay every demo and report how many reach success")
    r.add_argument("--task", default=None, help="task variant (default: from the file's env_args)")
    r.add_argument("--video", default=None)
    r.set_defaults(fn=_cmd_replay)

    g = sub.add_parser("generate", help="MimicGen generation from source demos (HybridGen's stage 2 with "
                                        "--transform grasp_relative --selection grt)")
    g.add_argument("--source", required=True)
    g.add_argument("--out", required=True)
    options.add_options(g, GenerationConfig)
    options.add_options(g, ParallelConfig)
    g.add_argument("--camera-obs", type=int, default=0, metavar="SIZE",
                   help="also record obs/agentview_image and obs/robot0_eye_in_hand_image at SIZE px (0: none)")
    g.add_argument("--resume", action="store_true")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(fn=_cmd_generate, required_fields=("task",))

    k = sub.add_parser("keypoints", help="propose task keypoints (simulator masks, or CLIP with --clip)")
    k.add_argument("--task", required=True)
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--clip", default=None, help="MODEL[:WEIGHTS] (pretrained tag or local checkpoint)")
    k.add_argument("--bandwidth", type=float, default=None, help="m: Mean Shift merge radius (default 0.015, as run)")
    k.add_argument("--part-size", type=float, default=None,
                   help="m of an object's extent per keypoint (default 0.04: a 12 cm nut gets 3)")
    k.add_argument("--out", default="kp.png")
    k.add_argument("--json", default="kp.json")
    k.set_defaults(fn=_cmd_keypoints)

    a = sub.add_parser("analyze", help="label D/R poses of source demos and store a constraint program")
    a.add_argument("source")
    a.add_argument("--task", required=True)
    a.add_argument("--vlm", default="offline", choices=("offline", "gemini", "openai"))
    a.add_argument("--vlm-model", "--model", dest="model", default=None, help="model name for --vlm gemini|openai")
    a.add_argument("--vlm-base-url", "--base-url", dest="base_url", default=None,
                   help="endpoint for --vlm openai (any OpenAI-compatible server) or gemini (default: OPENAI_BASE_URL)")
    a.add_argument("--vlm-cache", default=None)
    a.add_argument("--contacts", action="store_true", help="refine labels with MuJoCo contacts (replays states)")
    a.add_argument("--program-out", default=None)
    a.add_argument("--constraints", default=None, help="use this constraint program (a .py file or a pasted model "
                                                        "answer) instead of asking --vlm; checked like any answer")
    a.add_argument("--labels", default=None, help="use these D/R labels (JSON: demo -> answer / intervals / D/R string)")
    a.add_argument("--print-prompt", default=None, metavar="DIR",
                   help="write the exact prompts, keypoint image and videos to DIR (to ask a model by hand); "
                        "sends and stores nothing")
    a.set_defaults(fn=_cmd_analyze)

    rn = sub.add_parser("run", help="the HybridGen pipeline: sources, analysis, keypoints, stage 1, stage 2")
    options.add_options(rn, RunConfig)
    rn.set_defaults(fn=_cmd_run, required_fields=("out",))

    cc = sub.add_parser("constraints", help="check a constraint program (the sandbox's rules) and print its stages")
    cc.add_argument("action", choices=("check",))
    cc.add_argument("file")
    cc.add_argument("--num-keypoints", type=int, default=None)
    cc.add_argument("--time-limit", type=float, default=1.0)
    cc.set_defaults(fn=_cmd_constraints)

    d = sub.add_parser("demo", help="the main job on the embedded default (what `make demo` runs)")
    d.add_argument("--out", default="out/demo")
    d.add_argument("--task", default="square_d0")
    d.add_argument("--stage1", type=int, default=10)
    d.add_argument("--num", type=int, default=20)
    d.add_argument("--max-attempts-factor", type=float, default=4.0)
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(fn=_cmd_demo)

    rp = sub.add_parser("report", help="(re)build DIR/report.html from what a run wrote (finished or not)")
    rp.add_argument("dir")
    rp.add_argument("--videos", type=int, default=4, help="sample demo videos (0: none)")
    rp.add_argument("--video-size", type=int, default=128, help="video frame size in pixels")
    rp.set_defaults(fn=_cmd_report)

    lr = sub.add_parser("export-lerobot", help="write a robomimic file as a LeRobot dataset (format v3.0: parquet, "
                                               "mp4 with --videos) that LeRobot 0.4.x loads")
    lr.add_argument("dataset")
    lr.add_argument("--out", required=True, help="dataset folder (LeRobotDataset(REPO_ID, root=OUT))")
    lr.add_argument("--fps", type=int, default=None, help="frames per second (default: env_args control_freq, else 20)")
    lr.add_argument("--repo-id", dest="repo_id", default=None, help="OWNER/NAME for the card (default: hybridgen/<file stem>)")
    lr.add_argument("--videos", action="store_true",
                    help="encode obs/agentview_image and obs/robot0_eye_in_hand_image as h264 mp4 (observation.images.*)")
    lr.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    lr.set_defaults(fn=_cmd_export_lerobot)

    vw = sub.add_parser("view", help="log one demo to a rerun recording (.rrd): camera frames, eef path, object "
                                     "poses, keypoints, D/R labels, signals")
    vw.add_argument("file")
    vw.add_argument("--demo", type=int, required=True, help="demo index N (data/demo_N)")
    vw.add_argument("--out", required=True, help="the .rrd file to write (open it with `rerun OUT`)")
    vw.add_argument("--keypoints", default=None, help="a run's keypoints.json, placed per step on their bodies")
    vw.add_argument("--render", type=int, default=None, metavar="SIZE",
                    help="render both cameras at SIZE px from the stored states (default: the stored image obs, "
                         "else renders at 128)")
    vw.add_argument("--task", default=None, help="task variant to render with (default: from the file's env_args)")
    vw.set_defaults(fn=_cmd_view)
    _add_training_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in getattr(args, "required_fields", ()):
        if getattr(args, name, None) is None:
            parser.error(f"{args.command}: --{name.replace('_', '-')} is required")
    try:
        return int(args.fn(args) or 0)
    except HybridGenError as exc:
        print(f"hybridgen {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; what was written is kept (rerun with --resume where offered)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
