"""Every attempt backend writes the same demos: in-process, 2 worker processes, and Ray actors on a local cluster.

The cluster is a real ``ray start --head`` (2 CPUs) in a subprocess this module starts and stops by its
process id, reached by address like any existing cluster. Also: a resume on Ray writes exactly the missing
attempts, a killed Ray worker is restarted and its attempts rerun to the same demos, and a missing Ray or
an address where nothing answers is a typed error naming it, before any file is written.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from hybridgen import options
from hybridgen.cli import build_parser, main
from hybridgen.config import GenerationConfig, ParallelConfig, RunConfig
from hybridgen.dataset.hdf5 import load_sources, write_dataset
from hybridgen.errors import ConfigError
from hybridgen.generation.backends import LocalBackend, ProcessBackend, RayBackend, open_backend, ordered
from hybridgen.generation.generate import _Runner, attempts_path, generate
from hybridgen.sim import make_env
from hybridgen.sources.collect import collect

CFG = GenerationConfig(task="square_d0", num=100, max_attempts=4, seed=2)


def _demos(path) -> list[tuple[int, np.ndarray]]:
    """(attempt index, actions) of every demo, in file order."""
    with h5py.File(path, "r") as f:
        names = sorted(f["data"], key=lambda k: int(k.split("_")[1]))
        return [(int(f["data"][k].attrs["attempt"]), f["data"][k]["actions"][()]) for k in names]


def _same(a, b) -> bool:
    return [i for i, _ in a] == [i for i, _ in b] and all(np.array_equal(x, y) for (_, x), (_, y) in zip(a, b))


def _logged(out) -> list[int]:
    return [json.loads(line)["attempt"] for line in attempts_path(out).read_text().splitlines()]


@pytest.fixture(scope="module")
def sim_sources(tmp_path_factory):
    env = make_env("square_d0")
    demos, _ = collect(env, 2, seed=3)
    src = tmp_path_factory.mktemp("backends") / "src.hdf5"
    write_dataset(src, demos, env.env_args())
    return env, src, load_sources(src)


@pytest.fixture(scope="module")
def reference(sim_sources, tmp_path_factory):
    env, _, sources = sim_sources
    out = tmp_path_factory.mktemp("ref") / "serial.hdf5"
    stats = generate(env, sources, CFG, out, progress=False)
    assert stats.attempts == 4 and stats.successes >= 1  # a comparison needs at least one demo
    return stats, _demos(out)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """ADDRESS of a 2-CPU Ray head started here (its own temp dir and session; stopped by pid).

    Ray 2.61 turned token authentication on by default: head and driver share a fresh token through
    RAY_AUTH_TOKEN (older Rays ignore it).
    """
    pytest.importorskip("ray")
    port, tmp = _free_port(), tempfile.mkdtemp(prefix="ray")
    ray_bin = Path(sys.executable).with_name("ray")
    token_before = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    proc = subprocess.Popen([str(ray_bin), "start", "--head", "--block", "--num-cpus=2", f"--port={port}",
                             "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={tmp}"],
                            stdout=subprocess.DEVNULL, stderr=open(Path(tmp) / "start.log", "wb"),
                            start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    err = (Path(tmp) / "start.log").read_text(errors="replace")[-1500:]
                    raise RuntimeError(f"ray start --head on {address} did not come up (exit {proc.poll()}): {err}")
                time.sleep(0.5)
        yield address
    finally:
        proc.send_signal(signal.SIGTERM)  # --block: stops the processes it started
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the session start_new_session made for it
            proc.wait()
        if token_before is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = token_before


@pytest.mark.sim
@pytest.mark.slow
def test_processes_and_ray_write_the_serial_demos(sim_sources, reference, cluster, tmp_path):
    env, _, sources = sim_sources
    ref_stats, ref = reference
    for name, kw in (("workers2", {"workers": 2}), ("ray2", {"workers": 2, "ray": cluster})):
        out = tmp_path / f"{name}.hdf5"
        stats = generate(env, sources, CFG, out, progress=False, **kw)
        assert (stats.attempts, stats.successes, stats.env_steps) == (4, ref_stats.successes, ref_stats.env_steps), name
        assert _same(_demos(out), ref), name
        assert _logged(out) == [0, 1, 2, 3], name


@pytest.mark.sim
@pytest.mark.slow
def test_a_ray_resume_writes_exactly_the_missing_demos(sim_sources, reference, cluster, tmp_path, monkeypatch):
    env, _, sources = sim_sources
    out = tmp_path / "resumed.hdf5"
    first = generate(env, sources, GenerationConfig(**{**CFG.__dict__, "max_attempts": 2}), out, progress=False,
                     ray=cluster, workers=1)
    assert first.attempts == 2 and _logged(out) == [0, 1]
    monkeypatch.setenv("RAY_ADDRESS", cluster)  # "auto" finds the cluster the way `ray` itself does
    again = generate(env, sources, CFG, out, resume=True, progress=False, ray="auto", workers=2)
    demos = _demos(out)
    assert again.attempts == 4 and again.successes == reference[0].successes
    assert _same(demos, reference[1])
    assert len({i for i, _ in demos}) == len(demos)  # every attempt attr once: no demo written twice
    assert _logged(out) == [0, 1, 2, 3]


@pytest.mark.sim
@pytest.mark.slow
def test_a_killed_ray_worker_is_restarted_and_its_attempts_rerun(sim_sources, reference, cluster):
    env, _, sources = sim_sources
    backend = RayBackend(_Runner("square_d0", sources, CFG, (), None), cluster, workers=2)
    backend.start()
    before = backend.worker_pids()
    stream = backend.outcomes(0)
    outs = [next(stream)]  # attempt 0 is back; attempts 1 and 3 are queued on actor 1
    os.kill(before[1], signal.SIGKILL)
    outs += [next(stream) for _ in range(3)]
    after = backend.worker_pids()
    stream.close()
    assert [o.index for o in outs] == [0, 1, 2, 3]
    assert after[0] == before[0] and after[1] != before[1]  # only the killed actor was restarted
    got = [(o.index, np.asarray(o.result.episode.actions)) for o in outs if o.result is not None and o.result.success]
    assert _same(got, reference[1])


def test_the_reorder_window_is_bounded_in_order_and_cancels_what_is_left():
    submitted, cancelled = [], []
    stream = ordered(lambda i: submitted.append(i) or i, lambda h: 10 * h, start=5, window=4, cancel=cancelled.append)
    got = [next(stream) for _ in range(3)]
    assert got == [50, 60, 70] and submitted == [5, 6, 7, 8, 9, 10]  # never more than 4 in flight
    stream.close()
    assert cancelled == [8, 9, 10]  # submitted, never handed back


def test_open_backend_picks_by_workers_and_ray(monkeypatch):
    assert isinstance(open_backend(None, 1), LocalBackend)
    assert isinstance(open_backend(None, 2), ProcessBackend)
    monkeypatch.setitem(sys.modules, "ray", None)  # an interpreter without the [ray] extra
    with pytest.raises(ConfigError, match=r"hybridgen\[ray\]"):
        open_backend(None, 2, ray="auto")


def test_an_address_where_no_cluster_answers_fails_fast_naming_it():
    pytest.importorskip("ray")
    address = f"127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=f"--ray {address}.*: no Ray cluster answers there"):
        open_backend(None, 2, ray=address)
    assert time.perf_counter() - t0 < 10.0  # ray.init itself would wait minutes


@pytest.mark.sim
def test_generate_with_an_unreachable_ray_writes_nothing(sim_sources, tmp_path, capsys):
    pytest.importorskip("ray")
    _, src, _ = sim_sources
    address, out = f"127.0.0.1:{_free_port()}", tmp_path / "out.hdf5"
    rc = main(["generate", "--source", str(src), "--out", str(out), "--task", "square_d0", "--num", "1",
               "--ray", address, "--quiet"])
    assert rc == 2 and address in capsys.readouterr().err
    assert not out.exists() and not attempts_path(out).exists()


def test_workers_and_ray_are_config_fields_with_flags():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert options.require_fields(ParallelConfig, sub["generate"], {}) == []
    par = options.build(ParallelConfig, sub["generate"].parse_args(["--source", "s", "--out", "o", "--workers", "0",
                                                                     "--ray", "auto"]))
    assert par == ParallelConfig(workers=0, ray="auto")
    run = options.build(RunConfig, sub["run"].parse_args(["--out", "d", "--ray", "10.0.0.1:6379", "--workers", "3"]))
    assert (run.ray, run.workers) == ("10.0.0.1:6379", 3)
    with pytest.raises(ConfigError, match="workers=0"):
        ParallelConfig(workers=0)  # 0 (one per cluster CPU) means something only with --ray
    with pytest.raises(ConfigError, match="workers=0"):
        RunConfig(workers=0)
