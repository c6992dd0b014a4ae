"""Seconds per image of keypoint proposal, mask and CLIP sources, beside one rendered frame.

Run: ``MUJOCO_GL=egl python bench/keypoints.py [--task square_d0] [--size 256] [--reps 5]
[--clip ViT-B-32]``. The CLIP model is randomly initialised unless ``--clip`` names weights
(the timing does not depend on the weights). Times are medians over ``--reps``; the
frame time is one RGB + depth + segmentation render of the same camera. Last line:
``RESULT mask_s=<s> clip_s=<s> frame_s=<s>``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def _median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="square_d0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--clip", default="ViT-B-32", help="MODEL[:WEIGHTS] for the CLIP source")
    args = ap.parse_args()

    # build the CLIP encoder before any GL context: torchvision segfaults if imported after EGL init
    from hybridgen.keypoints.command import build_encoder
    from hybridgen.keypoints.extract import propose_keypoints, task_object_ids
    from hybridgen.keypoints.scene import observe_env

    t0 = time.perf_counter()
    encoder = build_encoder(args.clip)
    print(f"clip model {args.clip} built in {time.perf_counter() - t0:.2f} s")

    from hybridgen.sim import make_env

    env = make_env(args.task)
    env.reset(args.seed)
    size = args.size
    obs = observe_env(env, "agentview", size, size)  # warm the renderer
    objects = task_object_ids(env.mj_model, dict(env.task.objects))
    text = env.task.description

    frame_s = _median_time(lambda: observe_env(env, "agentview", size, size), args.reps)
    rgb_s = _median_time(lambda: env.render(camera="agentview", height=size, width=size), args.reps)
    mask_s = _median_time(lambda: propose_keypoints(obs, env.mj_model, env.mj_data, objects), args.reps)
    propose_keypoints(obs, env.mj_model, env.mj_data, objects, encoder=encoder, text=text)  # warm-up
    clip_s = _median_time(
        lambda: propose_keypoints(obs, env.mj_model, env.mj_data, objects, encoder=encoder, text=text), args.reps
    )
    heat_s = _median_time(lambda: encoder.encode_image(obs.rgb), args.reps)
    n_mask = len(propose_keypoints(obs, env.mj_model, env.mj_data, objects).keypoints)
    env.close()

    print(f"task {args.task} seed {args.seed}, agentview {size}x{size}, median of {args.reps}")
    print(f"frame (rgb+depth+seg): {frame_s:.4f} s   rgb only: {rgb_s:.4f} s")
    print(f"mask source: {mask_s:.4f} s/image ({n_mask} keypoints incl. end-effector)")
    print(f"clip source: {clip_s:.4f} s/image (of which dense image features {heat_s:.4f} s)")
    print(f"RESULT mask_s={mask_s:.4f} clip_s={clip_s:.4f} frame_s={frame_s:.4f}")


if __name__ == "__main__":
    main()
