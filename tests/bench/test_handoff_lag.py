"""bench/handoff_lag.py reads the lag at R->D hand-offs from a file's per-step record."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from bench import handoff_lag


def _write(path, lags_at_handoff):
    with h5py.File(path, "w") as f:
        for k, lag in enumerate(lags_at_handoff):
            n = 20
            tgt = np.repeat(np.eye(4)[None], n, axis=0)
            tgt[:, 0, 3] = 0.01 * np.arange(n)  # 1 cm / step
            eef = tgt.copy()
            eef[10, 0, 3] -= lag  # the first D step trails its target by `lag`
            g = f.create_group(f"data/demo_{k}/datagen_info")
            g["pose_labels"] = np.array([b"R"] * 10 + [b"D"] * 10, dtype="S1")
            g["eef_pose"], g["target_pose"] = eef, tgt


def test_lag_and_speed_at_the_handoff(tmp_path):
    path = tmp_path / "gen.hdf5"
    _write(path, [0.03, 0.01, 0.02])
    r = handoff_lag.handoff_lags(path)
    np.testing.assert_allclose(sorted(r["lag_handoff"]), [0.01, 0.02, 0.03], atol=1e-12)
    np.testing.assert_allclose(r["speed_handoff"], 0.01, atol=1e-12)
    assert len(r["lag_d"]) == 30 and np.median(r["lag_d"]) == pytest.approx(0.0)


def test_a_file_without_labels_is_refused_by_name(tmp_path):
    path = tmp_path / "raw.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("data/demo_0/datagen_info")["eef_pose"] = np.zeros((2, 4, 4))
    with pytest.raises(SystemExit, match="demo_0 has no datagen_info/pose_labels"):
        handoff_lag.handoff_lags(path)
