"""A small dataset our tool wrote (collect + add-images), shortened so the module stays fast."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

pytest.importorskip("robomimic", reason="needs the [train] extra")

from hybridgen.cli import main  # noqa: E402

STEPS = 40  # steps kept per demo: enough for BC-RNN's 10-step sequences, cheap to render
IMAGE_SIZE = 32

# tiny networks through the config (not the presets): a few gradient steps each
TINY = {
    "bc_rnn": {"algo.rnn.hidden_dim": 16, "train.batch_size": 8},
    "bc_transformer": {"algo.transformer.num_layers": 1, "algo.transformer.embed_dim": 16,
                       "algo.transformer.num_heads": 2, "train.batch_size": 8},
    "diffusion_policy": {"algo.unet.down_dims": [16, 32], "algo.unet.diffusion_step_embed_dim": 16,
                         "algo.unet.n_groups": 4, "train.batch_size": 8},
}
TINY_IMAGE = {"observation.encoder.rgb.core_kwargs.feature_dimension": 8,
              "observation.encoder.rgb.core_kwargs.pool_kwargs.num_kp": 4}


def _trim(src, dst, steps: int) -> None:
    """Copy ``src`` keeping each demo's first ``steps`` steps (attrs, masks and env_args kept)."""
    with h5py.File(src, "r") as fi, h5py.File(dst, "w") as fo:
        for k, v in fi.attrs.items():
            fo.attrs[k] = v
        fi.copy(fi["mask"], fo, name="mask")
        data = fo.create_group("data")
        for k, v in fi["data"].attrs.items():
            data.attrs[k] = v
        total = 0
        for name, g in fi["data"].items():
            n = min(steps, int(g.attrs["num_samples"]))
            go = data.create_group(name)
            for k, v in g.attrs.items():
                go.attrs[k] = v
            go.attrs["num_samples"] = n
            total += n

            def visit(path, obj, go=go, n=n):
                if isinstance(obj, h5py.Dataset):
                    arr = obj[()]
                    go.create_dataset(path, data=arr[:n] if arr.ndim and arr.shape[0] >= n else arr)

            g.visititems(visit)
        data.attrs["total"] = total


@pytest.fixture(scope="session")
def collected(tmp_path_factory):
    """Two square_d0 demos written by `hybridgen collect`, shortened to STEPS steps."""
    d = tmp_path_factory.mktemp("training_data")
    full = d / "full.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "2", "--out", str(full), "--seed", "0"]) == 0
    short = d / "short.hdf5"
    _trim(full, short, STEPS)
    return short


@pytest.fixture(scope="session")
def image_dataset(collected, tmp_path_factory):
    """The short file with both cameras added by `hybridgen add-images --size 32`."""
    path = tmp_path_factory.mktemp("training_images") / "images.hdf5"
    path.write_bytes(collected.read_bytes())
    assert main(["add-images", str(path), "--size", str(IMAGE_SIZE), "--quiet"]) == 0
    return path


def train_tiny(dataset, out, algo: str, obs: str = "low_dim", epochs: int = 2, steps: int = 3, **kw):
    from hybridgen.training.trainer import TrainRequest, train

    overrides = dict(TINY[algo])
    if obs == "image":
        overrides.update(TINY_IMAGE)
    req = TrainRequest(dataset=str(dataset), out=str(out), algo=algo, obs=obs, preset="cpu", epochs=epochs,
                       steps_per_epoch=steps, overrides=overrides, progress=False, **kw)
    return train(req)


@pytest.fixture(scope="session")
def tiny_runs(collected, image_dataset, tmp_path_factory):
    """One tiny training run per algorithm (low-dim) plus a BC-RNN image run."""
    root = tmp_path_factory.mktemp("training_runs")
    runs = {algo: train_tiny(collected, root / algo, algo) for algo in TINY}
    runs["bc_rnn_image"] = train_tiny(image_dataset, root / "bc_rnn_image", "bc_rnn", obs="image")
    return runs


def finite(xs) -> bool:
    return bool(np.all(np.isfinite(xs)))
