"""What robomimic requires vs what each command needs: files from elsewhere are reported, not rejected."""

import json
import re

import h5py
import numpy as np
import pytest

from hybridgen.dataset.hdf5 import load_sources, write_dataset
from hybridgen.dataset.validate import inspect, require, robosuite_version, validate
from hybridgen.errors import DatasetError

from .test_hdf5 import ENV_ARGS, make_episode


@pytest.fixture
def ours(tmp_path):
    path = tmp_path / "ours.hdf5"
    write_dataset(path, [make_episode(12, 0), make_episode(7, 1)], {**ENV_ARGS, "env_version": "1.5.2"})
    return path


def _strip(path, *keys):
    with h5py.File(path, "a") as f:
        for name in f["data"]:
            for key in keys:
                if key in f["data"][name]:
                    del f["data"][name][key]


def test_our_files_are_ready_for_every_command(ours):
    s = validate(ours)
    assert s.robosuite == "1.5.2" and s.missing == {} and all(v == [] for v in s.needs.values())
    assert "ready for: prepare, replay, generate, analyze, train" in s.text()


def test_missing_rewards_and_dones_are_reported_not_errors(ours):
    _strip(ours, "rewards", "dones")
    for s in (validate(ours), inspect(ours)):
        assert s.missing == {"rewards": 2, "dones": 2}
        assert s.needs["generate"] == [] and s.needs["train"] == ["rewards", "dones"]
    assert "robomimic optional keys missing (reported, not errors): rewards (2 demos), dones (2 demos)" in inspect(ours).text()
    assert len(load_sources(ours)) == 2  # generation does not read them


def test_a_raw_robomimic_file_says_which_command_needs_what(ours):
    _strip(ours, "datagen_info", "obs")
    with pytest.raises(DatasetError, match=re.escape("data/demo_0/obs: missing group (run `hybridgen prepare`")):
        validate(ours)  # the whole contract, as for files this tool writes
    s = inspect(ours)
    assert s.needs["prepare"] == [] and s.needs["replay"] == []
    assert s.needs["generate"][0] == "datagen_info/eef_pose"
    text = s.text()
    assert "hybridgen generate needs datagen_info; `hybridgen prepare` adds the per-step record" in text
    assert "hybridgen train needs obs" in text
    with pytest.raises(DatasetError, match=re.escape("data/demo_0/datagen_info/eef_pose: missing; `hybridgen generate` needs it")):
        require(ours, "generate")
    with pytest.raises(DatasetError, match=re.escape("data/demo_0/datagen_info: missing; `hybridgen generate` and `analyze` read it")):
        load_sources(ours)
    assert require(ours, "replay").num_demos == 2


def test_what_robomimic_requires_stays_an_error(ours):
    with h5py.File(ours, "a") as f:
        del f["data/demo_1/actions"]
    with pytest.raises(DatasetError, match=re.escape("data/demo_1/actions: missing dataset")):
        inspect(ours)


def test_present_but_malformed_keys_stay_errors_when_reported_leniently(ours):
    with h5py.File(ours, "a") as f:
        del f["data/demo_0/datagen_info/eef_pose"]
        f["data/demo_0/datagen_info/eef_pose"] = np.zeros((3, 4, 4))
    with pytest.raises(DatasetError, match=re.escape("data/demo_0/datagen_info/eef_pose: shape (3, 4, 4); expected (12, 4, 4)")):
        inspect(ours)


def test_robosuite_version_from_env_args_or_repository_version(ours):
    with h5py.File(ours, "a") as f:
        assert robosuite_version(f) == "1.5.2"
        f["data"].attrs["env_args"] = json.dumps(ENV_ARGS)
        assert robosuite_version(f) is None
        f["data"].attrs["repository_version"] = "1.4.1"
        assert robosuite_version(f) == "1.4.1"
    assert "robosuite: 1.4.1" in inspect(ours).text()


def test_mimicgen_signal_and_gripper_shapes_read_as_ours(ours):
    with h5py.File(ours, "a") as f:
        g = f["data/demo_0/datagen_info"]
        sig = g["subtask_term_signals/grasp"][()]
        del g["subtask_term_signals/grasp"], g["gripper_action"]
        g["subtask_term_signals/grasp"] = sig.astype(float).reshape(-1, 1)  # (T, 1) floats
        g["gripper_action"] = np.zeros(12, dtype=np.float32)  # (T,)
    src = load_sources(ours)[0]
    assert src.signals["grasp"].dtype == np.int64 and src.signals["grasp"].shape == (12,)
    np.testing.assert_array_equal(src.signals["grasp"], sig)
    assert src.gripper_action.shape == (12, 1) and src.gripper_action.dtype == np.float64
