"""Training on files our tool wrote: robomimic's SequenceDataset, gradient steps, eval, errors."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.errors import TrainingError

from .conftest import IMAGE_SIZE, STEPS, finite, train_tiny

pytestmark = [pytest.mark.sim, pytest.mark.slow]

LOW_DIM = ["object", "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos"]
IMAGES = ["agentview_image", "robot0_eye_in_hand_image"]


# ----------------------------------------------------------------------------- data
def test_add_images_writes_uint8_frames_and_resumes(image_dataset, capsys):
    with h5py.File(image_dataset, "r") as f:
        for name in f["data"]:
            obs = f["data"][name]["obs"]
            n = f["data"][name]["actions"].shape[0]
            for k in IMAGES:
                assert obs[k].dtype == np.uint8 and obs[k].shape == (n, IMAGE_SIZE, IMAGE_SIZE, 3)
            assert not any(k.startswith(".tmp_") for k in obs)
            top, bottom = obs["agentview_image"][0, :4].mean(), obs["agentview_image"][0, -4:].mean()
            assert top != bottom  # a real picture, not a blank frame
    capsys.readouterr()
    assert main(["add-images", str(image_dataset), "--size", str(IMAGE_SIZE), "--quiet"]) == 0
    assert "rendered for 0 demos, 2 already had them" in capsys.readouterr().out


def test_add_images_matches_a_fresh_render_of_the_stored_state(image_dataset):
    from hybridgen.dataset.hdf5 import _attr_str
    from hybridgen.sim import SimState, make_env

    with h5py.File(image_dataset, "r") as f:
        g = f["data/demo_1"]
        t = STEPS // 2
        state, xml, stored = g["states"][t], _attr_str(g.attrs["model_file"]), g["obs/agentview_image"][t]
    env = make_env("square_d0")
    env.set_state(SimState(flat=state, model_xml=xml))
    fresh = env.render("agentview", IMAGE_SIZE, IMAGE_SIZE).rgb
    env.close()
    assert np.abs(fresh.astype(int) - stored.astype(int)).mean() < 1.0


def test_robomimic_sequence_dataset_opens_our_file(image_dataset):
    from hybridgen.training.backend import robomimic_modules

    rm = robomimic_modules()
    rm.obs_utils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": LOW_DIM, "rgb": IMAGES}})
    ds = rm.SequenceDataset(
        hdf5_path=str(image_dataset), obs_keys=LOW_DIM + IMAGES, dataset_keys=("actions", "rewards", "dones"),
        action_keys=["actions"], action_config={"actions": {"normalization": None}},
        seq_length=10, frame_stack=1, pad_seq_length=True, hdf5_cache_mode="low_dim", filter_by_attribute="train",
        load_next_obs=False,  # our files carry no next_obs (BC and Diffusion Policy do not read it)
    )
    assert len(ds) == STEPS  # mask/train holds one of the two demos
    item = ds[0]
    assert item["actions"].shape == (10, 7)
    assert item["obs"]["object"].shape[0] == 10 and item["obs"]["robot0_eef_pos"].shape == (10, 3)
    for k in IMAGES:  # v0.5 hands raw frames over; the algorithm's postprocess makes them CHW floats
        assert item["obs"][k].shape == (10, IMAGE_SIZE, IMAGE_SIZE, 3) and item["obs"][k].dtype == np.uint8


# ----------------------------------------------------------------------------- training
@pytest.mark.parametrize("algo", ["bc_rnn", "bc_transformer", "diffusion_policy", "bc_rnn_image"])
def test_a_few_gradient_steps_give_finite_changing_loss(tiny_runs, algo):
    res = tiny_runs[algo]
    assert res.epochs_done == 2 and len(res.epoch_loss) == 2
    assert finite(res.epoch_loss) and res.epoch_loss[0] != res.epoch_loss[1]
    cfg = json.loads(open(res.config).read())
    assert cfg["train"]["data"][0]["lang"] is None and cfg["experiment"]["rollout"]["enabled"] is False
    summary = json.loads(open(f"{res.out}/train.json").read())
    assert summary["epochs_done"] == 2 and summary["robomimic"].startswith("praxis-robomimic 0.5")


def test_diffusion_policy_uses_the_configured_unet(tiny_runs):
    from hybridgen.training.evaluate import load_policy

    policy = load_policy(tiny_runs["diffusion_policy"].last)
    net = policy.policy.policy.nets["policy"]["noise_pred_net"]
    assert len(net.down_modules) == 2  # down_dims [16, 32], not robomimic's [256, 512, 1024]
    first_conv = net.down_modules[0][0].blocks[0].block[0]
    assert first_conv.out_channels == 16 and first_conv.kernel_size == (5,)
    assert net.diffusion_step_encoder[1].in_features == 16
    assert sum(p.numel() for p in net.parameters()) < 200_000
    cfg = json.loads(open(tiny_runs["diffusion_policy"].config).read())
    assert cfg["algo"]["unet"]["down_dims"] == [16, 32]


def test_existing_run_is_refused_not_prompted(tiny_runs, collected):
    with pytest.raises(TrainingError, match="already holds a training run"):
        train_tiny(collected, tiny_runs["bc_rnn"].out, "bc_rnn")


def test_image_obs_without_images_names_add_images(collected, tmp_path):
    with pytest.raises(TrainingError, match="add-images"):
        train_tiny(collected, tmp_path / "run", "bc_rnn", obs="image")


def test_resume_continues_from_last_checkpoint(collected, tmp_path):
    out = tmp_path / "run"
    first = train_tiny(collected, out, "bc_rnn", epochs=1)
    res = train_tiny(collected, out, "bc_rnn", epochs=2, resume=True)
    assert res.epochs_done == 2 and len(res.epoch_loss) == 2
    assert res.train_seconds > first.train_seconds > 0  # the whole run's training time, not the resumed part's


# ----------------------------------------------------------------------------- evaluation
def test_eval_of_a_tiny_checkpoint_writes_outcomes(tiny_runs, tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = main(["eval", tiny_runs["bc_rnn"].last, "--task", "square_d0", "--episodes", "2", "--horizon", "15",
               "--json", str(out), "--quiet"])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["episodes"] == 2 and len(d["outcomes"]) == 2 and d["horizon"] == 15
    assert [o["index"] for o in d["outcomes"]] == [0, 1] and d["outcomes"][0]["seed"] != d["outcomes"][1]["seed"]
    assert all(o["steps"] == 15 and o["success"] is False for o in d["outcomes"])  # 15 steps cannot solve it
    assert d["success_rate"] == 0.0
    assert "0/2 successes" in capsys.readouterr().out


@pytest.mark.parametrize("algo", ["bc_transformer", "diffusion_policy", "bc_rnn_image"])
def test_eval_stacks_frames_and_renders_images(tiny_runs, algo):
    from hybridgen.training.evaluate import evaluate_checkpoint

    res = evaluate_checkpoint(tiny_runs[algo].last, "square_d0", episodes=1, horizon=4, progress=False)
    assert res.episodes == 1 and res.outcomes[0].steps == 4


def test_eval_during_training_keeps_the_best_checkpoint(collected, tmp_path):
    res = train_tiny(collected, tmp_path / "run", "bc_rnn", epochs=2, eval_every=1, eval_episodes=1)
    assert [e.epoch for e in res.evals] == [1, 2] and res.best is not None
    assert (tmp_path / "run" / "best.pth").exists() and (tmp_path / "run" / "eval_epoch_2.json").exists()


def test_bad_checkpoint_file_is_a_typed_error(tmp_path, capsys):
    from hybridgen.training.backend import robomimic_modules
    from hybridgen.training.evaluate import evaluate_checkpoint

    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(TrainingError, match="junk.pth: not a torch checkpoint"):
        evaluate_checkpoint(junk, "square_d0", episodes=1)
    with pytest.raises(TrainingError, match="no such checkpoint file"):
        evaluate_checkpoint(tmp_path / "missing.pth", "square_d0", episodes=1)
    other = tmp_path / "other.pth"
    robomimic_modules().torch.save({"model": {}}, other)
    with pytest.raises(TrainingError, match="missing key 'config'"):
        evaluate_checkpoint(other, "square_d0", episodes=1)
    assert main(["eval", str(junk), "--task", "square_d0", "--episodes", "1"]) == 2
    assert "hybridgen eval: error:" in capsys.readouterr().err


def test_task_that_does_not_match_the_checkpoint_is_refused(tiny_runs):
    from hybridgen.training.evaluate import evaluate_checkpoint

    with pytest.raises(TrainingError, match="trained on 'square_d0' data.*square_d1"):
        evaluate_checkpoint(tiny_runs["bc_rnn"].last, "square_d1", episodes=1)
    from hybridgen.training.evaluate import check_task

    check_task({"env_name": "NutAssemblySquare"}, "square_d1")  # a plain robomimic file: env name decides
    with pytest.raises(TrainingError, match="NutAssemblySquare"):
        check_task({"env_name": "NutAssemblySquare"}, "threading_d0")
