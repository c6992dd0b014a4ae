"""Where attempts run: in this process, in worker processes, or as Ray actors on a cluster.

Every backend takes the same picklable ``runner`` (attempt index -> outcome, building its
simulator once per worker) and yields outcomes in attempt order from a bounded window of
``2 * workers`` in-flight attempts, so memory stays flat however long the run and the single
writer in :func:`~hybridgen.generation.generate.generate` sees the same sequence whatever the
backend. Attempts are pure functions of (config, index), so a retried or reordered attempt
gives the same demo: Ray may restart a lost worker and rerun its attempts without changing
the output.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import socket
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol, TypeVar

from ..errors import ConfigError, GenerationError, require_package
from ..options import option

T = TypeVar("T")
H = TypeVar("H")

RAY_RESTARTS = 3  # a lost worker is restarted (and its attempts rerun) this many times before the run fails
_GL_VARS = ("MUJOCO_GL", "PYOPENGL_PLATFORM")  # rendering backend: set in a Ray worker before robosuite loads


@dataclass(frozen=True)
class ParallelConfig:
    """How attempts are spread: ``hybridgen generate``'s ``--workers`` and ``--ray``."""

    workers: int = option(1, "attempt workers: processes here, or Ray actors with --ray (0 with --ray: one per "
                             "cluster CPU)")
    ray: str | None = option(None, "run the attempts as Ray actor tasks on this existing cluster: ADDRESS "
                                   "(host:port of `ray start --head`) or auto (the one on this machine); "
                                   "needs the [ray] extra and hybridgen installed on every node")

    def __post_init__(self) -> None:
        if self.workers < (0 if self.ray else 1):
            raise ConfigError(f"workers={self.workers}: expected >= 1 (0, one per cluster CPU, only with --ray)")


class Runner(Protocol):
    """A picklable attempt function; each worker gets one copy and keeps its simulator between calls."""

    def __call__(self, index: int) -> Any: ...


class AttemptBackend(Protocol):
    """Outcomes of attempts ``start, start + 1, ...`` in that order; closing the iterator frees the workers."""

    def outcomes(self, start: int) -> Iterator[Any]: ...


def ordered(submit: Callable[[int], H], resolve: Callable[[H], T], start: int, window: int,
            cancel: Callable[[H], Any] = lambda h: None) -> Iterator[T]:
    """The reorder buffer: keep ``window`` attempts in flight, hand results back in index order, and
    ``cancel`` what is still in flight when the consumer stops (closing the iterator)."""
    pending: deque[H] = deque()
    nxt = start
    try:
        while True:
            while len(pending) < window:
                pending.append(submit(nxt))
                nxt += 1
            yield resolve(pending.popleft())
    finally:
        for h in pending:
            cancel(h)


class LocalBackend:
    """In this process, on the caller's simulator: the reference every other backend must match."""

    def __init__(self, runner: Runner):
        self.runner = runner

    def outcomes(self, start: int) -> Iterator[Any]:
        i = start
        while True:
            yield self.runner(i)
            i += 1


_WORKER: dict = {}


def _pool_init(runner: Runner) -> None:
    _WORKER["runner"] = runner


def _pool_run(index: int) -> Any:
    return _WORKER["runner"](index)


class ProcessBackend:
    """``workers`` spawned processes on this machine, each with its own simulator."""

    def __init__(self, runner: Runner, workers: int):
        self.runner, self.workers = runner, workers

    def outcomes(self, start: int) -> Iterator[Any]:
        pool = ProcessPoolExecutor(self.workers, mp.get_context("spawn"), _pool_init, (self.runner,))
        try:
            yield from ordered(lambda i: pool.submit(_pool_run, i), lambda f: f.result(), start, 2 * self.workers,
                               cancel=lambda f: f.cancel())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


class _RayWorker:
    """The body of one Ray actor: the runner fetched once from the object store, its simulator kept."""

    def __init__(self, boxed_runner: list, gl_env: dict[str, str]):
        for k, v in gl_env.items():  # before the runner's unpickling imports robosuite
            os.environ.setdefault(k, v)
        import ray

        self.runner = ray.get(boxed_runner[0])  # boxed: Ray would resolve a bare ref before the env is set

    def run(self, index: int) -> Any:
        return self.runner(index)

    def pid(self) -> int:
        return os.getpid()


class RayBackend:
    """``workers`` Ray actors (one CPU each) on an existing cluster; Ray places them, restarts lost ones
    (``max_restarts``) and reruns their attempts (``max_task_retries``), and ships the results back."""

    def __init__(self, runner: Runner, address: str, workers: int = 0):
        """Checks that Ray is installed and the address answers (before the caller writes any file);
        connecting and starting the actors waits for the first outcome (or :meth:`start`)."""
        self.runner, self.address, self.workers = runner, address, workers
        self.actors: list = []
        self._load: list[int] = []  # per actor: attempts submitted and not yet handed back
        self._ray = require_package("ray", "ray")
        self._owns_connection = False
        if not self._ray.is_initialized():  # else: a driver that called ray.init itself
            check_reachable(address)

    def start(self) -> None:
        """Connect (unless this process already is) and start the actors; idempotent."""
        if self.actors:
            return
        ray = self._ray
        if not ray.is_initialized():
            try:
                ray.init(address=self.address, log_to_driver=False, logging_level=logging.WARNING)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ConfigError(f"--ray {self.address}: cannot connect to a Ray cluster there: {exc}") from exc
            self._owns_connection = True
        self._start_actors(ray, self._worker_count(ray))

    def outcomes(self, start: int) -> Iterator[Any]:
        try:
            self.start()
            # cancelled, not "retried" when their actor is killed by close()
            yield from ordered(self._submit, self._resolve, start, 2 * len(self.actors),
                               cancel=lambda h: self._ray.cancel(h[1]))
        finally:
            self.close()

    def worker_pids(self) -> list[int]:
        """The actors' process ids (what a test kills to lose a worker); waits for their queued attempts."""
        return self._ray.get([a.pid.remote() for a in self.actors])

    def close(self) -> None:
        """Stop the actors, and disconnect if :meth:`start` connected."""
        for a in self.actors:
            self._ray.kill(a, no_restart=True)
        self.actors, self._load = [], []
        if self._owns_connection:
            self._ray.shutdown()
            self._owns_connection = False

    def _worker_count(self, ray) -> int:  # noqa: ANN001
        cpus = int(ray.cluster_resources().get("CPU", 0))
        n = self.workers or cpus
        if n < 1 or n > cpus:
            raise ConfigError(f"--ray {self.address}: {n} workers wanted but the cluster has {cpus} CPUs "
                              "(one actor per CPU; pass --workers <= that)")
        return n

    def _start_actors(self, ray, n: int) -> None:  # noqa: ANN001
        actor = ray.remote(num_cpus=1, max_restarts=RAY_RESTARTS, max_task_retries=RAY_RESTARTS)(_RayWorker)
        boxed = [ray.put(self.runner)]  # sent once: every actor reads the same object
        gl_env = {k: os.environ[k] for k in _GL_VARS if k in os.environ}
        self.actors = [actor.remote(boxed, gl_env) for _ in range(n)]
        self._load = [0] * n

    def _submit(self, index: int) -> tuple[int, Any]:
        k = min(range(len(self.actors)), key=self._load.__getitem__)
        self._load[k] += 1
        return k, self.actors[k].run.remote(index)

    def _resolve(self, handle: tuple[int, Any]) -> Any:
        k, ref = handle
        try:
            out = self._ray.get(ref)
        except self._ray.exceptions.RayActorError as exc:
            raise GenerationError(f"--ray {self.address}: a worker died and was not brought back ({RAY_RESTARTS} "
                                  f"restarts allowed); what was written is kept, rerun with --resume: {exc}") from exc
        self._load[k] -= 1
        return out


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast, naming the address, where ``ray.init`` would wait minutes on a dead or stale cluster."""
    host_port = _bootstrap_address(address)
    if host_port is None:  # "local": ray.init starts one
        return
    host, _, port = host_port.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except (OSError, ValueError) as exc:
        where = address if host_port == address else f"{address} ({host_port})"
        raise ConfigError(f"--ray {where}: no Ray cluster answers there ({exc}); start one with "
                          "`ray start --head` or pass its ADDRESS") from exc


def _bootstrap_address(address: str) -> str | None:
    """``auto`` -> the running cluster's host:port (RAY_ADDRESS, else the one `ray start` recorded)."""
    try:
        from ray._private import services  # noqa: PLC0415 - private, so a moved helper falls back below
    except ImportError:
        return None if address in ("auto", "local") else address.removeprefix("ray://")
    try:
        return services.canonicalize_bootstrap_address(address.removeprefix("ray://"))
    except (ConnectionError, ValueError) as exc:
        raise ConfigError(f"--ray {address}: {exc}") from exc


def open_backend(runner: Runner, workers: int = 1, ray: str | None = None) -> AttemptBackend:
    """The backend ``workers`` and ``ray`` ask for: Ray when an address is given, else processes when
    ``workers`` > 1, else this process."""
    if ray:
        return RayBackend(runner, ray, workers)
    if workers > 1:
        return ProcessBackend(runner, workers)
    return LocalBackend(runner)
