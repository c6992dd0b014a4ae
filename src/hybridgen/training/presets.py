"""Training presets as values: the paper's appendix, and a small CPU budget.

A preset is a frozen dataclass that writes its numbers into a robomimic config made by robomimic's
own ``config_factory`` (so every key we do not set keeps robomimic v0.5's default). The numbers of
``paper`` are the HybridGen appendix ("Training Hyperparameters"); where the appendix is silent we
keep MimicGen's robomimic values (the paper trains "consistent with those used in MimicGen"):
BC-RNN's actor MLP is empty and its LR schedule is ``multistep`` with no milestones, as in MimicGen's
generated configs; the BC-Transformer's context is robomimic's 10 frames. Note: the appendix says the
BC-RNN "operated in an open-loop fashion"; robomimic's ``rnn.open_loop`` (a one-observation RNN)
is ``False`` in MimicGen's configs, and so it is here.

``cpu`` presets are budgets for a 2-core machine, not the paper's numbers. The BC-RNN one aims at
about 30 minutes of training beside a second run on the other core: robomimic's low-dim BC-RNN
(LSTM 2 x 400, Adam 1e-4, batch 100) at 300 epochs took 90 minutes there and scored 5-8/50 on 200
generated square_d0 demos, its first insertions after 22k steps: it was step-bound. So this one takes
more steps per minute and more progress per step: LSTM 2 x 256 (1.85x the steps/s of 400), Adam at a
constant 1e-3 with the gradient norm clipped to 1 (a guard against the GMM likelihood's spikes at the
larger rate), 100 epochs of 100 steps: on 200 square_d0 demos generated the same way as those above, 100
epochs (about 20 minutes) scored 16/50 (HybridGen data) and 25/50 (MimicGen data), and another 100
epochs did not improve either (15/50, 20/50). The README ("Training") has the runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Protocol

from ..errors import ConfigError

ALGOS = ("bc_rnn", "bc_transformer", "diffusion_policy")
OBS_KINDS = ("low_dim", "image")
PRESET_NAMES = ("paper", "cpu")

LOW_DIM_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object")
PROPRIO_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos")
IMAGE_KEYS = ("agentview_image", "robot0_eye_in_hand_image")


# ----------------------------------------------------------------------------- building blocks
@dataclass(frozen=True)
class Optim:
    """robomimic ``algo.optim_params.policy``: optimizer, LR schedule and weight decay.

    A ``multistep`` schedule with no milestones is robomimic's constant learning rate.
    """

    optimizer: str
    lr: float = 1e-4
    scheduler: str = "multistep"
    decay_factor: float = 0.1
    epoch_schedule: tuple[int, ...] = ()
    l2: float = 0.0

    def apply(self, algo: Any) -> None:
        p = algo.optim_params.policy
        p.optimizer_type = self.optimizer
        p.learning_rate.initial = self.lr
        p.learning_rate.scheduler_type = self.scheduler
        p.learning_rate.decay_factor = self.decay_factor
        p.learning_rate.epoch_schedule = list(self.epoch_schedule)
        p.regularization.L2 = self.l2


@dataclass(frozen=True)
class GMM:
    """robomimic's GMM action head (``algo.gmm``)."""

    num_modes: int = 5
    min_std: float = 1e-4
    std_activation: str = "softplus"
    low_noise_eval: bool = True

    def apply(self, algo: Any) -> None:
        algo.gmm.enabled = True
        algo.gmm.num_modes = self.num_modes
        algo.gmm.min_std = self.min_std
        algo.gmm.std_activation = self.std_activation
        algo.gmm.low_noise_eval = self.low_noise_eval
        algo.gaussian.enabled = False
        algo.vae.enabled = False


@dataclass(frozen=True)
class ImageEncoder:
    """Image observations: robomimic's ResNet-18 + spatial-softmax core, random shifts by cropping.

    ``CropRandomizer`` takes a random (1 - shift) crop of each frame in training and the centre
    crop at test time: with 84 px and 10 % that is a 76 px crop, shifts of up to 8 px (robomimic's
    and MimicGen's image setting). No pretrained weights (nothing downloads).
    """

    size: int = 84
    shift: float = 0.1
    feature_dimension: int = 64
    num_kp: int = 32
    backbone: str = "ResNet18Conv"

    @property
    def crop(self) -> int:
        return self.size - int(round(self.size * self.shift))

    def apply(self, encoder: Any) -> None:
        rgb = encoder.rgb
        rgb.core_class = "VisualCore"
        rgb.core_kwargs.feature_dimension = self.feature_dimension
        rgb.core_kwargs.backbone_class = self.backbone
        for node, values in (
            (rgb.core_kwargs.backbone_kwargs, {"pretrained": False, "input_coord_conv": False}),
            (rgb.core_kwargs.pool_kwargs, {"num_kp": self.num_kp, "learnable_temperature": False,
                                           "temperature": 1.0, "noise_std": 0.0}),
            (rgb.obs_randomizer_kwargs, {"crop_height": self.crop, "crop_width": self.crop, "num_crops": 1,
                                         "pos_enc": False}),
        ):
            for k, v in values.items():
                node[k] = v
        rgb.core_kwargs.pool_class = "SpatialSoftmax"
        rgb.obs_randomizer_class = "CropRandomizer"


class Preset(Protocol):
    name: str
    algo: str
    robomimic_algo: str
    batch_size: int
    epochs: int

    def apply(self, config: Any) -> None: ...


# ----------------------------------------------------------------------------- algorithms
def _apply_bc_gmm(config: Any, optim: Optim, gmm: GMM, l2_weight: float, actor_dims: tuple[int, ...]) -> Any:
    """The part BC-RNN and BC-Transformer share: optimiser, GMM head, pure L2 loss, actor MLP; returns ``config.algo``."""
    a = config.algo
    optim.apply(a)
    gmm.apply(a)
    a.loss.l2_weight, a.loss.l1_weight, a.loss.cos_weight = l2_weight, 0.0, 0.0
    a.actor_layer_dims = list(actor_dims)
    return a


@dataclass(frozen=True)
class BCRNNPreset:
    """BC-RNN with a GMM head (robomimic ``bc`` with ``algo.rnn``)."""

    name: str
    optim: Optim = Optim("adam", 1e-4, "multistep", 0.1, (), 0.0)
    gmm: GMM = GMM()
    l2_loss_weight: float = 1.0
    rnn_type: str = "LSTM"
    rnn_layers: int = 2
    rnn_hidden: int = 1000
    horizon: int = 10
    open_loop: bool = False
    actor_layer_dims: tuple[int, ...] = ()
    batch_size: int = 16
    epochs: int = 1000
    max_grad_norm: float | None = None  # robomimic ``train.max_grad_norm``; None: no clipping (the paper's)
    algo: str = "bc_rnn"
    robomimic_algo: str = "bc"

    def apply(self, config: Any) -> None:
        a = _apply_bc_gmm(config, self.optim, self.gmm, self.l2_loss_weight, self.actor_layer_dims)
        config.train.max_grad_norm = self.max_grad_norm
        a.rnn.enabled = True
        a.rnn.rnn_type = self.rnn_type
        a.rnn.num_layers = self.rnn_layers
        a.rnn.hidden_dim = self.rnn_hidden
        a.rnn.horizon = self.horizon
        a.rnn.open_loop = self.open_loop
        a.transformer.enabled = False
        config.train.seq_length = self.horizon
        config.train.frame_stack = 1
        config.train.batch_size = self.batch_size
        config.train.num_epochs = self.epochs


@dataclass(frozen=True)
class BCTransformerPreset:
    """BC-Transformer with a GMM head (robomimic ``bc`` with ``algo.transformer``)."""

    name: str
    optim: Optim = Optim("adamw", 1e-4, "linear", 0.1, (100,), 0.01)
    gmm: GMM = GMM()
    l2_loss_weight: float = 1.0
    layers: int = 6
    embed_dim: int = 512
    heads: int = 8
    context_length: int = 10
    actor_layer_dims: tuple[int, ...] = ()
    batch_size: int = 100
    epochs: int = 1000
    algo: str = "bc_transformer"
    robomimic_algo: str = "bc"

    def apply(self, config: Any) -> None:
        a = _apply_bc_gmm(config, self.optim, self.gmm, self.l2_loss_weight, self.actor_layer_dims)
        a.rnn.enabled = False
        a.transformer.enabled = True
        a.transformer.num_layers = self.layers
        a.transformer.embed_dim = self.embed_dim
        a.transformer.num_heads = self.heads
        a.transformer.context_length = self.context_length
        a.transformer.supervise_all_steps = False
        config.train.seq_length = 1
        config.train.frame_stack = self.context_length
        config.train.batch_size = self.batch_size
        config.train.num_epochs = self.epochs


@dataclass(frozen=True)
class DiffusionPolicyPreset:
    """Diffusion Policy, UNet variant (robomimic ``diffusion_policy``; UNet sizes honoured, see backend)."""

    name: str
    optim: Optim = Optim("adamw", 1e-4, "multistep", 0.1, (), 0.0)
    obs_horizon: int = 2
    action_horizon: int = 8
    prediction_horizon: int = 8
    step_embed_dim: int = 256
    down_dims: tuple[int, ...] = (256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    ema_power: float = 0.75
    scheduler: str = "ddpm"  # or "ddim" (fewer inference steps)
    train_steps: int = 100
    inference_steps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    clip_sample: bool = True
    prediction_type: str = "epsilon"
    batch_size: int = 256
    epochs: int = 1000
    algo: str = "diffusion_policy"
    robomimic_algo: str = "diffusion_policy"

    def apply(self, config: Any) -> None:
        a = config.algo
        self.optim.apply(a)
        a.horizon.observation_horizon = self.obs_horizon
        a.horizon.action_horizon = self.action_horizon
        a.horizon.prediction_horizon = self.prediction_horizon
        a.unet.enabled = True
        a.unet.diffusion_step_embed_dim = self.step_embed_dim
        a.unet.down_dims = list(self.down_dims)
        a.unet.kernel_size = self.kernel_size
        a.unet.n_groups = self.n_groups
        a.ema.enabled = True
        a.ema.power = self.ema_power
        use_ddim = self.scheduler == "ddim"
        a.ddpm.enabled, a.ddim.enabled = not use_ddim, use_ddim
        for sched in (a.ddpm, a.ddim):
            sched.num_train_timesteps = self.train_steps
            sched.num_inference_timesteps = self.inference_steps
            sched.beta_schedule = self.beta_schedule
            sched.clip_sample = self.clip_sample
            sched.prediction_type = self.prediction_type
        config.train.seq_length = self.prediction_horizon
        config.train.frame_stack = self.obs_horizon
        config.train.batch_size = self.batch_size
        config.train.num_epochs = self.epochs


# ----------------------------------------------------------------------------- the table
_PRESETS: dict[tuple[str, str], Preset] = {
    ("paper", "bc_rnn"): BCRNNPreset("paper"),
    ("paper", "bc_transformer"): BCTransformerPreset("paper"),
    ("paper", "diffusion_policy"): DiffusionPolicyPreset("paper"),
    # CPU budgets: same algorithms and heads, smaller networks and fewer epochs
    # 30 minutes of 2 cores: LSTM 2 x 256, batch 100, GMM 5, Adam at 1e-3 with clipping (module docstring)
    ("cpu", "bc_rnn"): BCRNNPreset("cpu", optim=Optim("adam", 1e-3), rnn_hidden=256, batch_size=100, epochs=100,
                                   max_grad_norm=1.0),
    ("cpu", "bc_transformer"): BCTransformerPreset("cpu", layers=4, embed_dim=256, heads=4, batch_size=64, epochs=200),
    ("cpu", "diffusion_policy"): DiffusionPolicyPreset(
        "cpu", step_embed_dim=128, down_dims=(64, 128, 256), batch_size=64, epochs=200, scheduler="ddim",
        inference_steps=10,
    ),
}


def get_preset(name: str, algo: str) -> Preset:
    """The preset ``name`` (``paper`` / ``cpu``) of algorithm ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    if name not in PRESET_NAMES:
        raise ConfigError(f"unknown preset {name!r}; choose one of {', '.join(PRESET_NAMES)}")
    return _PRESETS[(name, algo)]


def with_epochs(preset: Preset, epochs: int | None) -> Preset:
    """The preset with another epoch count (``--epochs``)."""
    if epochs is None:
        return preset
    if epochs < 1:
        raise ConfigError(f"--epochs must be at least 1 (got {epochs})")
    return dataclasses.replace(preset, epochs=epochs)  # type: ignore[type-var]


@dataclass(frozen=True)
class ObsSpec:
    """Which observation keys a policy reads, and how images are encoded."""

    kind: str
    low_dim: tuple[str, ...]
    rgb: tuple[str, ...] = ()
    image: ImageEncoder = field(default_factory=ImageEncoder)

    def apply(self, config: Any) -> None:
        obs = config.observation
        obs.modalities.obs.low_dim = list(self.low_dim)
        obs.modalities.obs.rgb = list(self.rgb)
        if self.rgb:
            self.image.apply(obs.encoder)
        # images stay on disk (a 1000-demo image file does not fit in memory); low-dim is cached
        config.train.hdf5_cache_mode = "low_dim" if self.rgb else "all"


def obs_spec(kind: str, image_size: int = 84) -> ObsSpec:
    """``low_dim``: eef pose, gripper, object state; ``image``: both cameras + proprioception."""
    if kind == "low_dim":
        return ObsSpec("low_dim", LOW_DIM_KEYS)
    if kind == "image":
        return ObsSpec("image", PROPRIO_KEYS, IMAGE_KEYS, ImageEncoder(size=image_size))
    raise ConfigError(f"unknown observation space {kind!r}; choose one of {', '.join(OBS_KINDS)}")
