"""`collect --workers N`: the same demos, in the same order, for any N; written one by one as they come."""

from __future__ import annotations

import argparse

import h5py
import numpy as np
import pytest

from hybridgen import options
from hybridgen.cli import build_parser, main
from hybridgen.dataset.hdf5 import DatasetWriter
from hybridgen.errors import ConfigError
from hybridgen.sim import make_env
from hybridgen.sources.collect import CollectConfig, collect

pytestmark = pytest.mark.sim

N, SEED = 3, 5


def _collect_sub() -> argparse.ArgumentParser:
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices["collect"]


def test_every_collect_config_field_has_a_flag_and_bad_values_are_refused(tmp_path, capsys) -> None:
    assert options.require_fields(CollectConfig, _collect_sub(), {}) == []
    args = _collect_sub().parse_args(["--task", "square_d0", "--out", "o", "--workers", "3", "--seed", "4"])
    assert options.build(CollectConfig, args) == CollectConfig(seed=4, workers=3)
    out = tmp_path / "x.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "1", "--out", str(out), "--workers", "0"]) == 2
    assert "workers=0: expected >= 1" in capsys.readouterr().err and not out.exists()
    with pytest.raises(ConfigError, match="max_attempts=0"):
        CollectConfig(max_attempts=0)


def test_two_workers_give_the_serial_demos_written_in_order(tmp_path) -> None:
    env = make_env("square_d0")
    try:
        serial, s_stats = collect(env, N, seed=SEED, workers=1)
        path = tmp_path / "w2.hdf5"
        writer = DatasetWriter(path, env.env_args())
        on_disk: list[int] = []

        def add(ep) -> None:  # noqa: ANN001 - an Episode
            writer.add(ep)
            with h5py.File(path, "r") as f:  # committed before the next demo arrives
                on_disk.append(len(f["data"]))

        pooled, p_stats = collect(env, N, seed=SEED, workers=2, on_demo=add)
        writer.close()
    finally:
        env.close()
    assert s_stats.as_dict() == p_stats.as_dict() and p_stats.successes == N
    assert on_disk == [1, 2, 3]
    assert [e.attrs["seed"] for e in pooled] == [e.attrs["seed"] for e in serial] == [
        SEED * 100003 + k for k in range(N)]
    for a, b in zip(serial, pooled):
        assert np.array_equal(np.asarray(a.actions), np.asarray(b.actions))
        assert np.array_equal(np.asarray(a.states), np.asarray(b.states))
    with h5py.File(path, "r") as f:
        for i, ep in enumerate(serial):
            assert np.array_equal(f[f"data/demo_{i}/actions"][()], np.asarray(ep.actions))
