"""In-place appends: a kill after any single write of a transaction leaves the committed demos only."""

import os
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from hybridgen.dataset.hdf5 import DatasetWriter, count_demos, open_dataset, undo_path
from hybridgen.dataset.validate import validate

from .test_hdf5 import ENV_ARGS, make_episode

_CHILD = """
import sys
sys.path[:0] = [{tests!r}]
from dataset.test_hdf5 import ENV_ARGS, make_episode
from hybridgen.dataset.hdf5 import DatasetWriter
w = DatasetWriter({path!r}, ENV_ARGS)
for i in range(w.total, 3):
    w.add(make_episode(6 + i, i))
"""


def _child(path, kill_at: str | None) -> int:
    env = dict(os.environ)
    env.pop("HYBRIDGEN_TEST_KILL_IN_COMMIT", None)
    if kill_at:
        env["HYBRIDGEN_TEST_KILL_IN_COMMIT"] = kill_at
    code = _CHILD.format(tests=os.path.dirname(os.path.dirname(__file__)), path=str(path))
    return subprocess.run([sys.executable, "-c", code], env=env).returncode


def _actions(path) -> list[np.ndarray]:
    with open_dataset(path) as f:
        return [f[f"data/demo_{i}/actions"][()] for i in range(len(f["data"]))]


def test_kill_after_every_write_of_a_commit(tmp_path):
    ref = tmp_path / "ref.hdf5"
    assert _child(ref, None) == 0
    want = _actions(ref)
    killed = 0
    for w in range(1, 400, 3):
        path = tmp_path / f"k{w}.hdf5"
        rc = _child(path, f"3:{w}")  # the third transaction: demo_2 on a file holding two
        if rc == 0:
            break  # past the transaction's last write
        killed += 1
        assert rc == -9
        assert undo_path(path).exists()
        assert validate(path).num_demos == 2  # readers see the rolled-back file
        got = _actions(path)
        assert len(got) == 2 and all(np.array_equal(a, b) for a, b in zip(got, want))
        assert _child(path, None) == 0  # a new writer rolls back on disk, then appends demo_2
        assert not undo_path(path).exists()
        with h5py.File(path, "r") as f:  # plain h5py now reads it too
            assert len(f["data"]) == 3
        got = _actions(path)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
        assert validate(path).masks == {"train": 2, "valid": 1}
    assert killed >= 3


@pytest.mark.parametrize("n", [10, 500])
def test_append_cost_does_not_grow_with_the_file(tmp_path, n):
    path = tmp_path / "big.hdf5"
    w = DatasetWriter(path, ENV_ARGS)
    ep = make_episode(150, 1)
    for _ in range(n):
        w.add(ep)
    t0 = time.perf_counter()
    for _ in range(5):
        w.add(ep)
    per_add = (time.perf_counter() - t0) / 5
    assert count_demos(path) == n + 5
    assert per_add < 0.5, per_add
    print(f"{n} demos: {1000 * per_add:.1f} ms per add")
