"""One input check for every command: each bad file is a one-line error (exit 2) naming file, key and value."""

import json

import h5py
import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import write_dataset

from .test_hdf5 import ENV_ARGS, make_episode


def _good(path, env_args=None, objects=None):
    eps = [make_episode(8, 0), make_episode(6, 1)]
    if objects:
        for ep in eps:
            pose = ep.object_poses.pop("square_nut")
            ep.object_poses.update({o: pose for o in objects})
    write_dataset(path, eps, env_args or {**ENV_ARGS, "hybridgen_task": "square_d0"})
    return path


def _truncated(p):
    _good(p)
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])
    return "not a readable HDF5 file"


def _no_actions(p):
    _good(p)
    with h5py.File(p, "a") as f:
        del f["data/demo_1/actions"]
    return "data/demo_1/actions: missing"


def _nan_actions(p):
    _good(p)
    with h5py.File(p, "a") as f:
        a = f["data/demo_0/actions"][()]
        a[3, 2] = np.nan
        f["data/demo_0/actions"][...] = a
    return "data/demo_0/actions: step 3 dimension 2 is nan"


def _other_task(p):
    _good(p, {**ENV_ARGS, "hybridgen_task": "threading_d0"})
    return "data.attrs['env_args']['hybridgen_task']: is 'threading_d0'"


def _threading_poses(p):  # a threading source whose env_args say nothing of ours
    _good(p, ENV_ARGS, objects=("needle", "tripod"))
    return "data/demo_0/datagen_info/object_poses: holds ['needle', 'tripod']; task square_d0 needs square_nut"


BAD = {"truncated": _truncated, "no_actions": _no_actions, "nan_actions": _nan_actions,
       "other_task": _other_task, "threading_poses": _threading_poses}
NEEDS_TASK = {"other_task", "threading_poses"}  # only commands told a --task can tell


def _argv(cmd, f, tmp):
    return {
        "inspect": ["inspect", f],
        "replay": ["replay", f, "--task", "square_d0"],
        "prepare": ["prepare", f, "--task", "square_d0", "--out", str(tmp / "o.hdf5")],
        "analyze": ["analyze", f, "--task", "square_d0"],
        "generate": ["generate", "--source", f, "--task", "square_d0", "--out", str(tmp / "g.hdf5"), "--num", "1"],
        "run": ["run", "--source", f, "--task", "square_d0", "--out", str(tmp / "run")],
        "train": ["train", f, "--out", str(tmp / "train"), "--task", "square_d0"],
    }[cmd]


@pytest.mark.parametrize("bad", sorted(BAD))
@pytest.mark.parametrize("cmd", ["inspect", "replay", "prepare", "analyze", "generate", "run", "train"])
def test_bad_file_is_a_one_line_error(tmp_path, capsys, cmd, bad):
    if cmd == "inspect" and bad in NEEDS_TASK:
        pytest.skip("inspect has no --task")
    path = tmp_path / f"{bad}.hdf5"
    message = BAD[bad](path)
    rc = main(_argv(cmd, str(path), tmp_path))
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0] and message in lines[0], lines[0]
    assert not (tmp_path / "g.hdf5").exists() and not (tmp_path / "o.hdf5").exists()


def test_a_good_file_passes_with_its_task(tmp_path, capsys):
    path = _good(tmp_path / "ok.hdf5")
    assert main(["inspect", str(path), "--for", "generate"]) == 0
    with h5py.File(path) as f:
        assert json.loads(f["data"].attrs["env_args"])["hybridgen_task"] == "square_d0"
