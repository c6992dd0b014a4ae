"""Attempts are pure functions of (config, index): worker processes give the same demos."""

import h5py
import numpy as np
import pytest

from hybridgen.config import GenerationConfig
from hybridgen.dataset.hdf5 import load_sources
from hybridgen.generation.generate import generate
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect
from hybridgen.dataset.hdf5 import write_dataset

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_two_workers_reproduce_serial_run(tmp_path):
    env = make_env("square_d0")
    demos, _ = collect(env, 2, seed=3)
    src = tmp_path / "src.hdf5"
    write_dataset(src, demos, env.env_args())
    sources = load_sources(src)
    cfg = GenerationConfig(task="square_d0", num=100, max_attempts=4, seed=2)
    serial = generate(env, sources, cfg, tmp_path / "a.hdf5", progress=False)
    parallel = generate(env, sources, cfg, tmp_path / "b.hdf5", progress=False, workers=2)
    assert serial.attempts == parallel.attempts == 4
    assert serial.successes == parallel.successes
    with h5py.File(tmp_path / "a.hdf5") as fa, h5py.File(tmp_path / "b.hdf5") as fb:
        assert sorted(fa["data"]) == sorted(fb["data"])
        for k in fa["data"]:
            np.testing.assert_array_equal(fa["data"][k]["actions"][()], fb["data"][k]["actions"][()])
