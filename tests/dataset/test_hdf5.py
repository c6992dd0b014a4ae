"""HDF5 round trip, journaled writes surviving a kill, and the validator's errors."""

import re

import h5py
import numpy as np
import pytest

from hybridgen.dataset.hdf5 import DatasetWriter, count_demos, load_sources, write_dataset
from hybridgen.dataset.record import Episode
from hybridgen.dataset.validate import validate
from hybridgen.errors import DatasetError

ENV_ARGS = {"env_name": "NutAssemblySquare", "env_kwargs": {"robots": ["Panda"]}, "type": 1}


def make_episode(n: int, seed: int = 0) -> Episode:
    rng = np.random.default_rng(seed)
    ep = Episode(model_xml="<mujoco/>")
    for t in range(n):
        ep.states.append(rng.normal(size=45))
        ep.actions.append(np.clip(rng.normal(size=7), -1, 1))
        ep.rewards.append(float(t == n - 1))
        pose = np.eye(4)
        pose[:3, 3] = rng.normal(size=3)
        ep.eef_pose.append(pose)
        ep.target_pose.append(pose + 0.01)
        ep.gripper_action.append(float(ep.actions[-1][-1]))
        ep.object_poses.setdefault("square_nut", []).append(pose)
        ep.signals.setdefault("grasp", []).append(int(t > n // 2))
        for k, d in (("robot0_eef_pos", 3), ("robot0_eef_quat", 4), ("robot0_gripper_qpos", 2), ("object", 14)):
            ep.obs.setdefault(k, []).append(rng.normal(size=d))
    ep.success = True
    ep.src_demo_inds = [1, 2]
    return ep


def test_round_trip_preserves_arrays(tmp_path):
    eps = [make_episode(12, 0), make_episode(7, 1)]
    path = tmp_path / "d.hdf5"
    write_dataset(path, eps, ENV_ARGS)
    src = load_sources(path)
    assert [len(s) for s in src] == [12, 7]
    np.testing.assert_array_equal(src[1].states, np.asarray(eps[1].states))
    np.testing.assert_array_equal(src[0].target_pose, np.asarray(eps[0].target_pose))
    np.testing.assert_array_equal(src[0].signals["grasp"], eps[0].signals["grasp"])
    s = validate(path)
    assert s.num_demos == 2 and s.lengths == [12, 7] and s.successes == 2
    assert s.masks == {"train": 1, "valid": 1}
    with h5py.File(path) as f:
        assert f["data"].attrs["total"] == 19
        np.testing.assert_array_equal(f["data/demo_0/src_demo_inds"][()], [1, 2])
        assert f["data/demo_1"].attrs["num_samples"] == 7


def test_writer_commits_each_demo_and_reopens(tmp_path):
    path = tmp_path / "g.hdf5"
    w = DatasetWriter(path, ENV_ARGS)
    assert validate(path).num_demos == 0  # a valid file from the first moment
    for i in range(5):
        w.add(make_episode(5, i))
    # no close(), as after a kill: every add is already in the file
    assert validate(path).num_demos == 5
    w2 = DatasetWriter(path, ENV_ARGS)
    assert w2.total == 5 and count_demos(path) == 5
    w2.add(make_episode(6, 9))
    w2.close()
    s = validate(path)
    assert s.lengths == [5, 5, 5, 5, 5, 6] and s.masks == {"train": 5, "valid": 1}


def test_writer_makes_missing_parent_folders(tmp_path):
    path = tmp_path / "new" / "deeper" / "g.hdf5"
    w = DatasetWriter(path, ENV_ARGS)
    w.add(make_episode(4, 0))
    w.close()
    assert validate(path).lengths == [4]


def test_old_journal_is_folded_in(tmp_path):
    path = tmp_path / "g.hdf5"
    DatasetWriter(path, ENV_ARGS).add(make_episode(5))
    parts = tmp_path / "g.hdf5.parts"
    parts.mkdir()
    with h5py.File(parts / "demo_1.h5", "w") as f:  # what the previous writer journaled
        from hybridgen.dataset.hdf5 import write_episode

        write_episode(f.create_group("demo_1"), make_episode(4, 3))
    (parts / ".tmp_demo_2.h5").write_bytes(b"garbage from a killed write")
    DatasetWriter(path, ENV_ARGS).close()
    assert validate(path).lengths == [5, 4] and not parts.exists()


@pytest.mark.parametrize(
    "breakage, message",
    [
        (lambda f: f["data/demo_1/obs"].__delitem__("robot0_eef_pos"), "data/demo_1/obs/robot0_eef_pos: missing"),
        (lambda f: f["data"].attrs.__setitem__("total", 3), "data.attrs['total']: is 3"),
        (lambda f: f["data/demo_0"].attrs.__setitem__("num_samples", 99), "data/demo_0/actions: has 12 rows; num_samples is 99"),
        (lambda f: f["data"].attrs.__setitem__("env_args", "{not json"), "env_args']: is not JSON"),
        (lambda f: f["data/demo_0/datagen_info"].__delitem__("target_pose"), "data/demo_0/datagen_info/target_pose: missing"),
        (lambda f: (f["mask"].__delitem__("valid"), f["mask"].create_dataset("valid", data=np.array([b"demo_7"]))), "mask/valid: names 'demo_7'"),
    ],
)
def test_validator_names_demo_key_and_problem(tmp_path, breakage, message):
    path = tmp_path / "b.hdf5"
    write_dataset(path, [make_episode(12, 0), make_episode(7, 1)], ENV_ARGS)
    with h5py.File(path, "a") as f:
        breakage(f)
    with pytest.raises(DatasetError, match=re.escape(message)):
        validate(path)


def test_not_hdf5_is_a_clear_error(tmp_path):
    p = tmp_path / "x.hdf5"
    p.write_text("hello")
    with pytest.raises(DatasetError, match="not a readable HDF5 file"):
        validate(p)


def test_write_dataset_refuses_to_overwrite(tmp_path):
    path = tmp_path / "d.hdf5"
    write_dataset(path, [make_episode(3)], ENV_ARGS)
    with pytest.raises(DatasetError, match="refusing to overwrite"):
        write_dataset(path, [make_episode(3)], ENV_ARGS)
    assert count_demos(path) == 1
