"""``hybridgen add-images``: camera observations for a dataset, rendered from its stored states.

Like robomimic's ``dataset_states_to_obs``: every ``states`` row of a demo is restored in the
demo's own model (``model_file``) and both cameras are rendered, rows the right way up, into
``obs/agentview_image`` and ``obs/robot0_eye_in_hand_image`` (uint8, (T, H, W, 3)). The file is
changed in place, one demo at a time: a demo's frames are written under temporary names and
renamed only when both cameras are complete, and the file is flushed, so a killed run leaves each
demo with both images or none; rerunning skips demos that already have them (resumable).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import TrainingError

CAMERAS = ("agentview", "robot0_eye_in_hand")
_TMP_PREFIX = ".tmp_"


def image_key(camera: str) -> str:
    return f"{camera}_image"


def camera_obs(size: int = 84) -> tuple[tuple[str, int, int], ...]:
    """The ``cameras=`` argument of ``collect`` / ``generate`` that records the same keys while
    generating (the recorder renders with the same ``SimEnv.render``), for a ``--camera-obs`` flag."""
    return tuple((c, size, size) for c in CAMERAS)


@dataclass
class AddImagesResult:
    file: str
    size: int
    rendered_demos: int
    skipped_demos: int
    frames: int  # rendered time steps (each has one image per camera)
    seconds: float

    @property
    def seconds_per_frame(self) -> float:
        """Wall time per rendered camera image (state restore included)."""
        return self.seconds / max(1, self.frames * len(CAMERAS))


def _has_images(g: Any, size: int) -> bool:
    obs = g.get("obs")
    if obs is None:
        return False
    n = int(g["actions"].shape[0])
    return all(image_key(c) in obs and obs[image_key(c)].shape == (n, size, size, 3) for c in CAMERAS)


def _render_demo(env: Any, states: np.ndarray, xml: str, size: int) -> dict[str, np.ndarray]:
    from ..sim import SimState

    out = {c: np.empty((len(states), size, size, 3), dtype=np.uint8) for c in CAMERAS}
    for t, flat in enumerate(states):
        env.set_state(SimState(flat=np.asarray(flat), model_xml=xml))
        for c in CAMERAS:
            out[c][t] = env.render(c, size, size).rgb
    return out


def _write_demo(f: Any, g: Any, frames: dict[str, np.ndarray]) -> None:
    obs = g.require_group("obs")
    for c, arr in frames.items():
        tmp = _TMP_PREFIX + image_key(c)
        if tmp in obs:
            del obs[tmp]
        obs.create_dataset(tmp, data=arr, chunks=(1, *arr.shape[1:]), compression="lzf")
    f.flush()
    for c in frames:
        if image_key(c) in obs:
            del obs[image_key(c)]
        obs.move(_TMP_PREFIX + image_key(c), image_key(c))
    f.flush()


def _clear_partial(g: Any) -> None:
    obs = g.get("obs")
    if obs is None:
        return
    for k in list(obs.keys()):
        if k.startswith(_TMP_PREFIX):
            del obs[k]


def add_images(path: str | os.PathLike, size: int = 84, task: str | None = None, progress: bool = True) -> AddImagesResult:
    """Render both cameras for every demo of ``path`` that lacks them (see the module doc)."""
    import h5py
    from tqdm import tqdm

    from ..dataset.hdf5 import _attr_str, demo_names, read_env_args
    from ..sim import make_env

    if size < 8:
        raise TrainingError(f"--size must be at least 8 pixels (got {size})")
    if not os.path.isfile(path):
        raise TrainingError(f"{path}: no such dataset file")
    env_args = read_env_args(path)
    task = task or env_args.get("hybridgen_task")
    if not task:
        raise TrainingError(f"{path}: env_args has no 'hybridgen_task'; pass --task")
    env = make_env(task, **dict(env_args.get("env_kwargs", {})))
    rendered = skipped = frames = 0
    t0 = time.perf_counter()
    try:
        with h5py.File(path, "a") as f:
            names = demo_names(f)
            bar = tqdm(names, desc=f"add-images {size}px", disable=not progress, dynamic_ncols=True)
            for name in bar:
                g = f["data"][name]
                if _has_images(g, size):
                    skipped += 1
                    continue
                _clear_partial(g)
                states = g["states"][()]
                imgs = _render_demo(env, states, _attr_str(g.attrs["model_file"]), size)
                _write_demo(f, g, imgs)
                rendered += 1
                frames += len(states)
                bar.set_postfix(ms_per_image=f"{1000 * (time.perf_counter() - t0) / (2 * frames):.0f}")
    finally:
        env.close()
    return AddImagesResult(str(path), size, rendered, skipped, frames, time.perf_counter() - t0)
