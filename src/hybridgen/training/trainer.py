"""``hybridgen train``: robomimic's algorithms and data loading, driven from here.

The loop is robomimic's ``TrainUtils.run_epoch`` step for step (``process_batch_for_training``,
``postprocess_batch_for_training``, ``train_on_batch``, ``on_gradient_step``, ``on_epoch_end``),
with a progress bar showing the loss, and without robomimic's script traps: no overwrite prompt
(an existing run is refused or resumed), no env built from the dataset (``env_meta["lang"]`` stays
``None``, so no CLIP download), and evaluation in our simulator layer (paper protocol: ``E``
rollouts every ``N`` epochs, the best checkpoint kept as ``best.pth``).

Output folder::

    config.json      robomimic config as used (loadable by robomimic's own train.py)
    train.json       request, per-epoch loss, evaluations, best checkpoint, speed
    last.pth         latest checkpoint (robomimic format, with the epoch for --resume)
    best.pth         checkpoint with the highest success rate so far (with --eval-every)
    eval_epoch_N.json per-episode outcomes of each evaluation
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HybridGenError, TrainingError
from .backend import robomimic_modules
from .config import build_config, write_config_json
from .evaluate import LoadedPolicy, PolicyInputs, check_task, evaluate_policy, make_eval_env
from .presets import get_preset, obs_spec, with_epochs


@dataclass(frozen=True)
class TrainRequest:
    """Everything ``hybridgen train`` takes."""

    dataset: str
    out: str
    algo: str = "bc_rnn"
    obs: str = "low_dim"
    seed: int = 0
    preset: str = "paper"
    epochs: int | None = None
    eval_every: int | None = None
    eval_episodes: int = 50
    eval_task: str | None = None  # default: the dataset's env_args['hybridgen_task']
    save_every: int | None = None  # last.pth cadence (default: eval_every, else 50 epochs)
    steps_per_epoch: int | None = None  # default: robomimic's 100 gradient steps
    overrides: dict[str, Any] = field(default_factory=dict)  # dotted robomimic config keys (tests: tiny nets)
    resume: bool = False
    progress: bool = True
    threads: int | None = 1  # torch threads; 2 on a busy 2-core machine ran BC-RNN at 2 steps/s vs 17 with 1


@dataclass
class EvalRecord:
    epoch: int
    successes: int
    episodes: int
    success_rate: float
    outcomes: str  # eval_epoch_N.json


@dataclass
class TrainResult:
    """What a run produced (also ``train.json``)."""

    out: str
    config: str
    last: str
    epochs_done: int
    epoch_loss: list[float] = field(default_factory=list)
    evals: list[EvalRecord] = field(default_factory=list)
    best: EvalRecord | None = None
    steps_per_second: float = 0.0
    train_seconds: float = 0.0

    @property
    def best_checkpoint(self) -> str | None:
        return str(Path(self.out) / "best.pth") if self.best else None


# ----------------------------------------------------------------------------- checks
def _check_dataset(path: str, keys: tuple[str, ...]) -> dict:
    """Obs keys present (image keys: a hint to run add-images); returns the image (H, W) if any."""
    import h5py

    if not os.path.isfile(path):
        raise TrainingError(f"{path}: no such dataset file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise TrainingError(f"{path}: not a readable HDF5 file ({exc})") from None
    with f:
        demos = sorted(f["data"].keys()) if "data" in f else []
        if not demos:
            raise TrainingError(f"{path}: holds no demos under 'data'")
        obs = f["data"][demos[0]].get("obs")
        present = set(obs.keys()) if obs is not None else set()
        for k in keys:
            if k not in present:
                hint = "; run `hybridgen add-images` on it first" if k.endswith("_image") else ""
                raise TrainingError(f"{path}: data/{demos[0]}/obs has no {k!r}{hint}")
        sizes = {tuple(obs[k].shape[1:3]) for k in keys if k.endswith("_image")}
    if len(sizes) > 1:
        raise TrainingError(f"{path}: camera images differ in size ({sorted(sizes)})")
    return {"image_hw": next(iter(sizes)) if sizes else None}


def _prepare_out(out: Path, resume: bool) -> None:
    marker = out / "train.json"
    if marker.exists() and not resume:
        raise TrainingError(f"{out}: already holds a training run ({marker.name}); pass --resume or choose another --out")
    if resume and not (out / "last.pth").exists():
        raise TrainingError(f"{out}: --resume needs {out / 'last.pth'}, which does not exist")
    out.mkdir(parents=True, exist_ok=True)


# ----------------------------------------------------------------------------- the run
class Trainer:
    """One training run; :meth:`run` trains, evaluates and writes the output folder."""

    def __init__(self, req: TrainRequest):
        self.req = req
        self.rm = robomimic_modules()
        self.out = Path(req.out)
        self.preset = with_epochs(get_preset(req.preset, req.algo), req.epochs)
        probe = obs_spec(req.obs)
        info = _check_dataset(req.dataset, probe.low_dim + probe.rgb)
        self.obs = obs_spec(req.obs, image_size=info["image_hw"][0]) if info["image_hw"] else probe
        _prepare_out(self.out, req.resume)
        overrides = dict(req.overrides)
        if req.steps_per_epoch is not None:
            overrides["experiment.epoch_every_n_steps"] = int(req.steps_per_epoch)
        self.config = build_config(self.preset, self.obs, req.dataset, self.out, req.seed, overrides)
        self.eval_task = self._eval_task()
        self._env = None

    def _eval_task(self) -> str | None:
        if not self.req.eval_every:
            return None
        env_meta = self.rm.file_utils.get_env_metadata_from_dataset(dataset_path=self.req.dataset)
        task = self.req.eval_task or env_meta.get("hybridgen_task")
        if not task:
            raise TrainingError(f"{self.req.dataset}: env_args has no 'hybridgen_task'; give the evaluation task")
        check_task(env_meta, task, self.req.dataset)
        return task

    # ------------------------------------------------------------------ setup
    def _setup(self) -> None:
        rm, cfg = self.rm, self.config
        np.random.seed(cfg.train.seed)
        rm.torch.manual_seed(cfg.train.seed)
        if self.req.threads:
            rm.torch.set_num_threads(self.req.threads)
        with contextlib.redirect_stdout(io.StringIO()):  # robomimic narrates every load
            rm.obs_utils.initialize_obs_utils_with_config(cfg)
            env_meta = rm.file_utils.get_env_metadata_from_dataset(dataset_path=self.req.dataset)
            env_meta["lang"] = None
            shape_meta = rm.file_utils.get_shape_metadata_from_dataset(
                dataset_config=cfg.train.data[0], action_keys=cfg.train.action_keys, all_obs_keys=cfg.all_obs_keys
            )
            trainset, _ = rm.train_utils.load_data_for_training(cfg, obs_keys=list(shape_meta["all_obs_keys"]))
        if len(trainset) < cfg.train.batch_size:
            raise TrainingError(
                f"{self.req.dataset}: {len(trainset)} training samples, fewer than batch size {cfg.train.batch_size}"
            )
        steps = cfg.experiment.epoch_every_n_steps or len(trainset) // cfg.train.batch_size
        with cfg.values_unlocked():  # as robomimic's train.py: schedulers need these
            for k in cfg.algo.optim_params:
                cfg.algo.optim_params[k]["num_train_batches"] = int(steps)
                cfg.algo.optim_params[k]["num_epochs"] = int(cfg.train.num_epochs)
        self.env_meta, self.shape_meta, self.trainset, self.steps = env_meta, shape_meta, trainset, int(steps)
        self.action_stats = trainset.get_action_normalization_stats()
        sampler = trainset.get_dataset_sampler()
        self.loader = rm.torch.utils.data.DataLoader(
            trainset, sampler=sampler, batch_size=cfg.train.batch_size, shuffle=sampler is None,
            num_workers=cfg.train.num_data_workers, drop_last=True,
        )
        device = rm.torch.device("cuda" if rm.torch.cuda.is_available() else "cpu")
        with contextlib.redirect_stdout(io.StringIO()):
            self.model = rm.algo_factory(
                cfg.algo_name, cfg, obs_key_shapes=shape_meta["all_shapes"], ac_dim=shape_meta["ac_dim"], device=device
            )
        write_config_json(cfg, self.out / "config.json")

    # ------------------------------------------------------------------ loop
    def run(self) -> TrainResult:
        self._setup()
        result, start = self._initial_state()
        epochs = int(self.config.train.num_epochs)
        bar = _bar((epochs - start + 1) * self.steps, f"train {self.req.algo}", self.req.progress)
        batches = iter(self.loader)
        t_train, n_steps = 0.0, 0
        for epoch in range(start, epochs + 1):
            t0 = time.perf_counter()
            losses, batches = self._epoch(epoch, batches, bar, result)
            t_train += time.perf_counter() - t0
            n_steps += len(losses)
            result.epoch_loss.append(float(np.mean(losses)))
            result.epochs_done = epoch
            result.steps_per_second = n_steps / max(t_train, 1e-9)
            result.train_seconds += time.perf_counter() - t0
            if self._eval_due(epoch, epochs):
                self._evaluate(epoch, result)
            if self._save_due(epoch, epochs):
                self._save(self.out / "last.pth", epoch)
                self._write(result)
        bar.close()
        self._write(result)
        if self._env is not None:
            self._env.close()
        return result

    def _epoch(self, epoch: int, batches, bar, result: TrainResult) -> tuple[list[float], Any]:
        """One robomimic epoch (``run_epoch``'s calls), the loss on the bar."""
        model = self.model
        model.set_train()
        losses: list[float] = []
        for _ in range(self.steps):
            try:
                batch = next(batches)
            except StopIteration:
                batches = iter(self.loader)
                batch = next(batches)
            batch = model.process_batch_for_training(batch)
            batch = model.postprocess_batch_for_training(batch, obs_normalization_stats=None)
            info = model.train_on_batch(batch, epoch, validate=False)
            model.on_gradient_step()
            loss = float(model.log_info(info)["Loss"])
            if not np.isfinite(loss):
                raise TrainingError(f"{self.req.dataset}: {self.req.algo} loss became {loss} at epoch {epoch}")
            losses.append(loss)
            bar.update(1)
            best = f"{result.best.success_rate:.2f}" if result.best else "-"
            bar.set_postfix(epoch=epoch, loss=f"{loss:.4f}", best=best, refresh=False)
        model.on_epoch_end(epoch)
        return losses, batches

    def _eval_due(self, epoch: int, epochs: int) -> bool:
        n = self.req.eval_every
        return bool(n) and (epoch % n == 0 or epoch == epochs)

    def _save_due(self, epoch: int, epochs: int) -> bool:
        n = self.req.save_every or self.req.eval_every or 50
        return epoch % n == 0 or epoch == epochs

    # ------------------------------------------------------------------ checkpoints
    def _save(self, path: Path, epoch: int) -> None:
        tmp = path.with_name(path.name + ".tmp")
        with contextlib.redirect_stdout(io.StringIO()):
            self.rm.train_utils.save_model(
                model=self.model, config=self.config, env_meta=self.env_meta, shape_meta=self.shape_meta,
                ckpt_path=str(tmp), variable_state={"epoch": epoch},
                action_normalization_stats=self.action_stats,
            )
        os.replace(tmp, path)

    def _initial_state(self) -> tuple[TrainResult, int]:
        result = TrainResult(out=str(self.out), config=str(self.out / "config.json"), last=str(self.out / "last.pth"),
                             epochs_done=0)
        if not self.req.resume:
            return result, 1
        ckpt = self.rm.torch.load(str(self.out / "last.pth"), map_location="cpu", weights_only=False)
        self.model.deserialize(ckpt["model"], load_optimizers=True)
        epoch = int((ckpt.get("variable_state") or {}).get("epoch", 0))
        prev = json.loads((self.out / "train.json").read_text()) if (self.out / "train.json").exists() else {}
        result.epoch_loss = list(prev.get("epoch_loss", []))[:epoch]
        result.evals = [EvalRecord(**e) for e in prev.get("evals", []) if e["epoch"] <= epoch]
        result.best = max(result.evals, key=lambda e: e.success_rate, default=None)
        result.epochs_done = epoch
        result.train_seconds = float(prev.get("train_seconds", 0.0))  # the whole run's, not this resume's
        return result, epoch + 1

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, epoch: int, result: TrainResult) -> None:
        rm = self.rm
        if self._env is None:
            self._env = make_eval_env(self.env_meta, self.eval_task)
        policy = LoadedPolicy(
            policy=rm.RolloutPolicy(self.model, obs_normalization_stats=None,
                                    action_normalization_stats=self.action_stats),
            inputs=PolicyInputs.from_config(self.config, self.shape_meta),
            env_meta=self.env_meta, algo_name=self.config.algo_name, path=f"{self.out / 'last.pth'}@epoch{epoch}",
        )
        ev = evaluate_policy(policy, self._env, self.eval_task, self.req.eval_episodes, seed=self.req.seed,
                             progress=self.req.progress)
        self.model.set_train()
        path = self.out / f"eval_epoch_{epoch}.json"
        ev.write(path)
        rec = EvalRecord(epoch, ev.successes, ev.episodes, ev.success_rate, path.name)
        result.evals.append(rec)
        if result.best is None or rec.success_rate > result.best.success_rate:
            result.best = rec
            self._save(self.out / "best.pth", epoch)
        _log(f"epoch {epoch}: success {ev.successes}/{ev.episodes} (best {result.best.success_rate:.2f} "
             f"at epoch {result.best.epoch})", self.req.progress)

    def _write(self, result: TrainResult) -> None:
        d = {"request": asdict(self.req), "preset": asdict(self.preset), "robomimic": _robomimic_version(),
             **asdict(result), "best_checkpoint": result.best_checkpoint}
        tmp = self.out / "train.json.tmp"
        tmp.write_text(json.dumps(d, indent=2, default=str))
        os.replace(tmp, self.out / "train.json")


def train(req: TrainRequest) -> TrainResult:
    """Train one policy (see :class:`TrainRequest`); returns what was written."""
    try:
        return Trainer(req).run()
    except HybridGenError:
        raise
    except (KeyError, ValueError, AssertionError) as exc:  # robomimic's checks on data and config
        raise TrainingError(f"{req.dataset}: robomimic rejected the run ({type(exc).__name__}: {exc})") from exc


def _robomimic_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"praxis-robomimic {version('praxis-robomimic')}"
    except PackageNotFoundError:  # pragma: no cover
        return "robomimic (unknown version)"


def _bar(total: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, dynamic_ncols=True, smoothing=0.05)


def _log(msg: str, enabled: bool) -> None:
    if enabled:
        from tqdm import tqdm

        tqdm.write(msg)


__all__ = ["EvalRecord", "TrainRequest", "TrainResult", "Trainer", "train"]
