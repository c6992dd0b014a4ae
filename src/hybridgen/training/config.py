"""The robomimic config of a training run: robomimic's ``config_factory`` + a preset + our overrides."""

from __future__ import annotations

import json
import os
from typing import Any

from ..errors import TrainingError
from .backend import robomimic_modules
from .presets import ObsSpec, Preset


def build_config(
    preset: Preset,
    obs: ObsSpec,
    dataset: str | os.PathLike,
    out_dir: str | os.PathLike,
    seed: int,
    overrides: dict[str, Any] | None = None,
) -> Any:
    """A locked robomimic config for ``preset`` on ``dataset`` (robomimic defaults elsewhere).

    ``overrides`` maps dotted config keys (``"algo.rnn.hidden_dim"``) to values, applied last; an
    unknown key raises :class:`TrainingError`. robomimic's own rollouts, logging and saving stay
    off: :mod:`hybridgen.training.trainer` runs the loop and evaluates in our simulator.
    """
    rm = robomimic_modules()
    config = rm.config_factory(preset.robomimic_algo)
    with config.unlocked():
        preset.apply(config)
        obs.apply(config)
        config.experiment.name = os.path.basename(os.path.abspath(out_dir))
        config.experiment.validate = False
        config.experiment.logging.terminal_output_to_txt = False
        config.experiment.logging.log_tb = False
        config.experiment.logging.log_wandb = False
        config.experiment.save.enabled = False
        config.experiment.rollout.enabled = False  # our simulator layer evaluates (hybridgen.training.evaluate)
        config.experiment.render_video = False
        config.train.output_dir = os.path.abspath(out_dir)
        # "lang": None keeps robomimic from loading a CLIP text model for env metadata
        config.train.data = [{"path": os.path.abspath(dataset), "lang": None}]
        config.train.hdf5_filter_key = None  # all demos, as MimicGen trains
        config.train.hdf5_validation_filter_key = None
        config.train.num_data_workers = 0
        config.train.seed = int(seed)
        for key, value in (overrides or {}).items():
            _set_path(config, key, value)
    config.lock()
    return config


def _set_path(config: Any, dotted: str, value: Any) -> None:
    node = config
    parts = dotted.split(".")
    for part in parts[:-1]:
        if part not in node:
            raise TrainingError(f"config override {dotted!r}: robomimic config has no key {part!r}")
        node = node[part]
    if parts[-1] not in node:
        raise TrainingError(f"config override {dotted!r}: robomimic config has no key {parts[-1]!r}")
    node[parts[-1]] = value


def write_config_json(config: Any, path: str | os.PathLike) -> None:
    """The config exactly as used (robomimic's ``config.dump()``), loadable by robomimic's train.py."""
    with open(path, "w") as f:
        f.write(config.dump())


def read_config_json(path: str | os.PathLike) -> dict:
    with open(path) as f:
        return json.load(f)
