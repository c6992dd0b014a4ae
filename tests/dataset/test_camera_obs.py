"""`--camera-obs SIZE` records robomimic's two image keys beside the low-dim record, one frame per step."""

import h5py
import numpy as np
import pytest

from hybridgen.cli import main

pytestmark = pytest.mark.sim


def test_collect_with_camera_obs_writes_both_cameras_per_step(tmp_path):
    out = tmp_path / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(out), "--camera-obs", "32"]) == 0
    with h5py.File(out, "r") as f:
        g = f["data/demo_0"]
        n = g["actions"].shape[0]
        for key in ("agentview_image", "robot0_eye_in_hand_image"):
            img = g[f"obs/{key}"]
            assert img.shape == (n, 32, 32, 3) and img.dtype == np.uint8
            assert float(np.asarray(img[()]).std()) > 1.0  # a rendered scene, not a blank buffer


def test_a_negative_size_is_refused(tmp_path, capsys):
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(tmp_path / "x.hdf5"), "--camera-obs", "-4"]) == 2
    assert "--camera-obs -4" in capsys.readouterr().err
    assert not (tmp_path / "x.hdf5").exists()  # refused before anything is written
