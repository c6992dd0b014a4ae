"""The `paper` preset is the HybridGen appendix, number by number (robomimic config as built)."""

from __future__ import annotations

import pytest

from hybridgen.errors import ConfigError
from hybridgen.training.config import build_config
from hybridgen.training.presets import get_preset, obs_spec, with_epochs

pytest.importorskip("robomimic", reason="needs the [train] extra")


def _config(algo: str, obs: str = "low_dim", tmp_path=None):
    return build_config(get_preset("paper", algo), obs_spec(obs), "data.hdf5", str(tmp_path or "run"), seed=3)


def test_bc_rnn_paper_values():
    c = _config("bc_rnn")
    a, p = c.algo, c.algo.optim_params.policy
    assert c.algo_name == "bc"
    assert p.optimizer_type == "adam" and p.learning_rate.initial == 1e-4
    assert p.learning_rate.scheduler_type == "multistep" and p.learning_rate.decay_factor == 0.1
    assert p.regularization.L2 == 0.0
    assert a.loss.l2_weight == 1.0 and a.loss.l1_weight == 0.0 and a.loss.cos_weight == 0.0
    assert a.gmm.enabled and a.gmm.num_modes == 5 and a.gmm.min_std == 1e-4
    assert a.gmm.std_activation == "softplus" and a.gmm.low_noise_eval is True
    assert a.rnn.enabled and a.rnn.rnn_type == "LSTM" and a.rnn.num_layers == 2 and a.rnn.hidden_dim == 1000
    assert a.rnn.horizon == 10 and c.train.seq_length == 10
    assert a.rnn.open_loop is False  # MimicGen's value of robomimic's rnn.open_loop (see presets doc)
    assert not a.transformer.enabled
    assert c.train.batch_size == 16 and c.train.num_epochs == 1000
    assert c.train.seed == 3


def test_bc_transformer_paper_values():
    c = _config("bc_transformer")
    a, p = c.algo, c.algo.optim_params.policy
    assert c.algo_name == "bc"
    assert p.optimizer_type == "adamw" and p.learning_rate.initial == 1e-4
    assert p.learning_rate.scheduler_type == "linear" and p.learning_rate.decay_factor == 0.1
    assert list(p.learning_rate.epoch_schedule) == [100]
    assert p.regularization.L2 == 0.01
    assert a.loss.l2_weight == 1.0
    assert a.gmm.enabled and a.gmm.num_modes == 5 and a.gmm.min_std == 1e-4
    assert a.gmm.std_activation == "softplus" and a.gmm.low_noise_eval is True
    assert a.transformer.enabled and not a.rnn.enabled
    assert a.transformer.num_layers == 6 and a.transformer.embed_dim == 512 and a.transformer.num_heads == 8
    assert c.train.frame_stack == a.transformer.context_length == 10 and c.train.seq_length == 1
    assert c.train.batch_size == 100 and c.train.num_epochs == 1000


def test_diffusion_policy_paper_values():
    c = _config("diffusion_policy")
    a, p = c.algo, c.algo.optim_params.policy
    assert c.algo_name == "diffusion_policy"
    assert p.optimizer_type == "adamw" and p.learning_rate.initial == 1e-4
    # constant LR: robomimic's multistep schedule with no milestones builds no scheduler
    assert p.learning_rate.scheduler_type == "multistep" and list(p.learning_rate.epoch_schedule) == []
    assert p.regularization.L2 == 0.0
    h = a.horizon
    assert h.observation_horizon == 2 and h.action_horizon == 8 and h.prediction_horizon == 8
    assert c.train.frame_stack == 2 and c.train.seq_length == 8
    u = a.unet
    assert u.enabled and u.diffusion_step_embed_dim == 256 and list(u.down_dims) == [256, 512, 1024]
    assert u.kernel_size == 5 and u.n_groups == 8
    assert a.ema.enabled and a.ema.power == 0.75
    d = a.ddpm
    assert d.enabled and not a.ddim.enabled
    assert d.num_train_timesteps == 100 and d.num_inference_timesteps == 100
    assert d.beta_schedule == "squaredcos_cap_v2" and d.clip_sample is True and d.prediction_type == "epsilon"
    assert c.train.batch_size == 256 and c.train.num_epochs == 1000


def test_low_dim_observation_keys():
    c = _config("bc_rnn")
    assert list(c.observation.modalities.obs.low_dim) == ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos",
                                                          "object"]
    assert list(c.observation.modalities.obs.rgb) == []
    assert c.train.hdf5_cache_mode == "all"


@pytest.mark.parametrize("algo", ["bc_rnn", "bc_transformer", "diffusion_policy"])
def test_image_observations_two_cameras_84px_shift_10_percent(algo):
    c = _config(algo, "image")
    mods = c.observation.modalities.obs
    assert list(mods.rgb) == ["agentview_image", "robot0_eye_in_hand_image"]
    assert list(mods.low_dim) == ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos"]
    rgb = c.observation.encoder.rgb
    assert rgb.obs_randomizer_class == "CropRandomizer"
    assert rgb.obs_randomizer_kwargs.crop_height == rgb.obs_randomizer_kwargs.crop_width == 76  # 84 - 10 %
    assert rgb.core_kwargs.backbone_kwargs.pretrained is False  # nothing downloads
    assert c.train.hdf5_cache_mode == "low_dim"  # frames read from disk


def test_cpu_preset_is_a_smaller_bc_rnn():
    cpu, paper = get_preset("cpu", "bc_rnn"), get_preset("paper", "bc_rnn")
    assert cpu.rnn_hidden == 256 and cpu.batch_size == 100 and cpu.epochs == 100 < paper.epochs
    assert (cpu.gmm, cpu.horizon, cpu.rnn_layers) == (paper.gmm, paper.horizon, paper.rnn_layers)
    # a ten times larger constant learning rate, with the gradient clipped; the paper's run is unclipped
    assert (cpu.optim.optimizer, cpu.optim.lr, cpu.optim.epoch_schedule) == ("adam", 1e-3, ())
    assert cpu.max_grad_norm == 1.0 and paper.max_grad_norm is None and paper.optim.lr == 1e-4


def test_max_grad_norm_reaches_robomimic_config():
    for name, want in (("cpu", 1.0), ("paper", None)):
        c = build_config(get_preset(name, "bc_rnn"), obs_spec("low_dim"), "d.hdf5", "out", 0)
        assert c.train.max_grad_norm == want


def test_unknown_names_and_epochs_are_config_errors():
    with pytest.raises(ConfigError, match="unknown algorithm 'bc'"):
        get_preset("paper", "bc")
    with pytest.raises(ConfigError, match="unknown preset 'fast'"):
        get_preset("fast", "bc_rnn")
    with pytest.raises(ConfigError, match="--epochs"):
        with_epochs(get_preset("paper", "bc_rnn"), 0)
    assert with_epochs(get_preset("paper", "bc_rnn"), 7).epochs == 7
