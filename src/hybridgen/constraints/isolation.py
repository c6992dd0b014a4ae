"""Run constraint programs in a separate process under OS-enforced limits (calling-process side).

Process model (see ``worker.py`` for the other side):

* one **zygote** per calling process, started on first use (``python -I -c ...`` with the
  caller's ``sys.path``, BLAS threads 1, its own session) with numpy and the sandbox
  imported; it forks workers on request and is the only process that signals or reaps
  them;
* one persistent **worker** per loaded program (``WorkerModule``): it checks the program
  text itself (the calling process never parses it), sends back the program's structure
  *before* any program code runs there, compiles it, makes the sample calls, then
  evaluates cost functions on request over a pipe. At most ``MAX_LIVE`` workers live at
  once; an idle one beyond that is closed and started again (program re-checked,
  re-compiled) when next needed;
* limits: the worker's rlimits (address space, CPU per request, no files, no processes);
  inside it the interpreter-level guards (``guards.py``: time checked at every guarded
  operation, sizes before allocation); here a **wall-clock watchdog** on every request:
  past ``limit + GRACE`` the zygote dumps the worker's traceback and kills it.

Every failure is a :class:`~hybridgen.errors.ConstraintError` naming the function and
line (a killed worker's line comes from its faulthandler traceback). A worker that dies
is started again for the next call; a program that used up ``MAX_STRIKES`` (its worker
killed, or a time / memory limit hit), or made ``MAX_SLOW_CALLS`` calls over
``SLOW_CALL_CPU`` of CPU each (within its limit, but a planner makes thousands), is
**quarantined**: every later call raises
:class:`ConstraintQuarantined` at once, so a planner that keeps calling it still finishes
quickly.
"""

from __future__ import annotations

import json
import math
import os
import re
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from collections import OrderedDict
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import ConstraintError
from . import guards as G
from .analysis import ProgramSpec
from .errors import ConstraintCallError, ConstraintQuarantined, ConstraintRuleError, ConstraintTimeout
from .sandbox import DEFAULT_MAX_EVENTS, DEFAULT_TIME_LIMIT, FILENAME
from .worker import CALL_HEADER, SLOW_CALL_CPU, ZYGOTE_MSG, index_bytes

GRACE = 0.5  # s the watchdog waits beyond a request's own limit
LOAD_WALL = 2.5  # s for the worker to check and describe a program
SAMPLE_BUDGET = 5.0  # s for all sample calls of one program together
START_TIMEOUT = 60.0  # s for the zygote to start (an interpreter + numpy on a busy machine)
MAX_LIVE = 16  # worker processes alive at once (per calling process)
MAX_STRIKES = 2  # kills / limit hits before a program is quarantined
MAX_SLOW_CALLS = 20  # calls over SLOW_CALL_CPU of CPU before a program is quarantined
MAX_REPLY = 8 * 2**20
MAX_KEYPOINTS = 4096  # keypoints one call may send
BATCH_CALLS_LIMIT = 5  # a batch may take this many per-call time limits in total
LIMIT_RULES = frozenset({"timeout", "memory", "cpu", "killed", "crash"})


class _Dead(Exception):
    pass


class _DeadBeforeSend(_Dead):
    """The worker was gone before it got the request (it died between calls)."""


class _Late(Exception):
    pass


class _Protocol(Exception):
    pass


# ----------------------------------------------------------------------------- zygote client
class _Zygote:
    def __init__(self) -> None:
        import hybridgen

        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        root = os.path.dirname(os.path.dirname(os.path.abspath(hybridgen.__file__)))
        path = [root] + [p for p in sys.path if p and p != root]
        code = ("import sys, json; sys.path[:] = json.loads(sys.argv[1]); "
                "from hybridgen.constraints.worker import zygote_main; zygote_main(int(sys.argv[2]))")
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "OPENBLAS_NUM_THREADS": "1",
               "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1", "LC_ALL": "C.UTF-8"}
        self._err = tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-I", "-c", code, json.dumps(path), str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=self._err, env=env, start_new_session=True, close_fds=True,
            )
        except OSError as exc:
            raise ConstraintError(f"cannot start the constraint sandbox process: {exc}") from None
        finally:
            theirs.close()
        self.sock, self.owner, self.lock = ours, os.getpid(), threading.Lock()
        self.sock.settimeout(START_TIMEOUT)
        try:
            reply = self.sock.recv(64)
        except OSError:
            reply = b""
        if len(reply) < ZYGOTE_MSG.size or ZYGOTE_MSG.unpack(reply[: ZYGOTE_MSG.size])[0] != b"Z":
            self.proc.kill()
            self.proc.wait()
            self._err.seek(0)
            tail = self._err.read()[-800:].decode(errors="replace")
            raise ConstraintError(f"the constraint sandbox process did not start: {tail.strip() or 'no output'}")
        self.sock.settimeout(20.0)

    def alive(self) -> bool:
        return self.owner == os.getpid() and self.proc.poll() is None

    def _ask(self, op: bytes, value: int = 0, fds: Sequence[int] = ()) -> int:
        with self.lock:
            try:
                if fds:
                    socket.send_fds(self.sock, [ZYGOTE_MSG.pack(op, value)], list(fds))
                else:
                    self.sock.send(ZYGOTE_MSG.pack(op, value))
                reply = self.sock.recv(64)
            except OSError as exc:
                raise ConstraintError(f"the constraint sandbox process is gone: {exc}") from None
        if len(reply) < ZYGOTE_MSG.size:
            raise ConstraintError("the constraint sandbox process is gone")
        return ZYGOTE_MSG.unpack(reply[: ZYGOTE_MSG.size])[1]

    def spawn(self, fds: Sequence[int]) -> int:
        return self._ask(b"S", 0, fds)

    def kill(self, pid: int) -> int:
        return self._ask(b"K", pid)

    def wait(self, pid: int) -> int:
        return self._ask(b"W", pid)

    def abandon(self) -> None:
        """In a forked child: drop the parent's zygote without talking to it."""
        try:
            self.sock.close()
        except OSError:
            pass
        self.proc.returncode = 0  # not our child: never wait for it


_ZYGOTE: _Zygote | None = None
_GLOBAL = threading.Lock()
_PID = os.getpid()  # this process (updated in a forked child)


def _zygote() -> _Zygote:
    global _ZYGOTE
    with _GLOBAL:
        if _ZYGOTE is None or not _ZYGOTE.alive():
            _ZYGOTE = _Zygote()
        return _ZYGOTE


# ----------------------------------------------------------------------------- one worker
class _Process:
    """One worker process: framed request / reply over pipes with a wall-clock deadline."""

    def __init__(self) -> None:
        zygote = _zygote()
        req_r, req_w = os.pipe()
        resp_r, resp_w = os.pipe()
        diag_r, diag_w = os.pipe()
        try:
            self.pid = zygote.spawn([req_r, resp_w, diag_w])
        except BaseException:
            for fd in (req_w, resp_r, diag_r):
                os.close(fd)
            raise
        finally:
            for fd in (req_r, resp_w, diag_w):
                os.close(fd)
        self.zygote, self.owner, self.dead = zygote, os.getpid(), False
        self.req, self.resp, self.diag = req_w, resp_r, diag_r
        for fd in (req_w, resp_r, diag_r):
            os.set_blocking(fd, False)
        self._in, self._out = select.poll(), select.poll()
        self._in.register(resp_r, select.POLLIN)
        self._out.register(req_w, select.POLLOUT)
        self._buf = bytearray()

    def usable(self) -> bool:
        return not self.dead and self.owner == _PID

    def send(self, payload: bytes, deadline: float) -> None:
        data = memoryview(struct.pack("<I", len(payload)) + payload)
        sent = False
        while data:
            try:
                data = data[os.write(self.req, data):]
                sent = True
                continue
            except BlockingIOError:
                pass
            except OSError:
                raise (_Dead if sent else _DeadBeforeSend) from None
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise _Late
            self._out.poll(math.ceil(remaining * 1000))

    def recv(self, deadline: float) -> bytes:
        buf = self._buf
        while True:
            if len(buf) >= 4:
                n = int.from_bytes(buf[:4], "little")
                if n > MAX_REPLY:
                    raise _Protocol
                if len(buf) >= 4 + n:
                    msg = bytes(buf[4: 4 + n])
                    del buf[: 4 + n]
                    return msg
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise _Late
            if not self._in.poll(math.ceil(remaining * 1000)):  # the reply is never there at once: wait first
                continue
            try:
                chunk = os.read(self.resp, 1 << 16)
            except BlockingIOError:
                continue
            except OSError:
                raise _Dead from None
            if not chunk:
                raise _Dead
            buf += chunk

    def request(self, payload: bytes, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        self.send(payload, deadline)
        return self.recv(deadline)

    def diagnostics(self) -> str:
        """What faulthandler wrote (a traceback), read without blocking."""
        out = bytearray()
        end = time.monotonic() + 0.05
        while len(out) < 65536:
            try:
                chunk = os.read(self.diag, 65536)
            except BlockingIOError:
                if time.monotonic() > end:
                    break
                time.sleep(0.005)
                continue
            except OSError:
                break
            if not chunk:
                break
            out += chunk
        return out.decode("ascii", errors="replace")

    def kill(self) -> int:
        """Stop the worker (its traceback goes to the diagnostics pipe first); its wait status."""
        self.dead = True
        try:
            return self.zygote.kill(self.pid)
        except ConstraintError:
            return -1

    def reap(self) -> int:
        self.dead = True
        try:
            return self.zygote.wait(self.pid)
        except ConstraintError:
            return -1

    def close(self) -> None:
        """Close the pipes: the worker reads end-of-file and exits; the zygote reaps it."""
        self.dead = True
        for fd in (self.req, self.resp, self.diag):
            try:
                os.close(fd)
            except OSError:
                pass
        self.req = self.resp = self.diag = -1

    abandon = close


def _close_holder(holder: list) -> None:
    proc = holder[0]
    holder[0] = None
    if proc is not None and proc.owner == os.getpid():
        proc.close()


_DUMP_RE = re.compile(r'File "' + re.escape(FILENAME) + r'", line (\d+) in (\w+)')


def _from_dump(text: str, names: dict[str, int]) -> tuple[str | None, int | None]:
    """Function and line of the innermost program frame in a faulthandler traceback."""
    m = _DUMP_RE.search(text)
    if m and m.group(2) in names:
        return m.group(2), int(m.group(1))
    return None, None


def _describe_status(status: int) -> tuple[str, str]:
    if status == -1:
        return "crash", "the sandbox process ended (status unknown)"
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        if sig == signal.SIGXCPU:
            return "cpu", "used up its CPU-time limit; the sandbox process was stopped"
        if sig == signal.SIGKILL:
            return "killed", "the sandbox process was killed (out of memory or killed from outside)"
        if sig == signal.SIGXFSZ:
            return "crash", "the sandbox process tried to write a file"
        name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else str(sig)
        return "crash", f"the sandbox process crashed ({name})"
    if os.WIFEXITED(status):
        return "crash", f"the sandbox process exited with status {os.WEXITSTATUS(status)}"
    return "crash", "the sandbox process ended"


def _decode_error(msg: bytes, source: str) -> ConstraintError:
    try:
        d = json.loads(msg[1:])
        if not isinstance(d, dict):
            raise ValueError
    except ValueError:
        return ConstraintCallError("<program>", None, "malformed error from the sandbox process", "sandbox")
    line = d.get("line") if type(d.get("line")) is int else None
    function = G.short(str(d["function"]), 80) if d.get("function") is not None else None
    rule = G.short(str(d.get("rule", "runtime")), 40)
    detail = G.short(str(d.get("detail", "")))
    if d.get("sample") is not None and d.get("kind") == "call" and isinstance(d["sample"], str):
        detail = f"{detail} (sample call: {G.short(d['sample'], 80)})"
    if d.get("kind") == "rule":
        return ConstraintRuleError(rule, detail, line, function, source)
    cls = ConstraintTimeout if rule == "timeout" else ConstraintCallError
    return cls(function or "<program>", line, detail, rule)


def _grasp_table(grasp_cost: Callable[[int], float] | None, k: int) -> np.ndarray:
    """The caller's grasp cost of every keypoint (NaN where it raised or is not a number)."""
    if grasp_cost is None:
        return np.zeros(k)
    out = np.empty(k)
    for i in range(k):
        try:
            out[i] = float(grasp_cost(i))
        except Exception:  # noqa: BLE001 - the program gets an error only if it asks for this one
            out[i] = np.nan
    return out


_LIVE: "OrderedDict[int, weakref.ref]" = OrderedDict()


def _touch(module: "WorkerModule") -> None:
    key = id(module)
    with _GLOBAL:
        if key in _LIVE:
            _LIVE.move_to_end(key)
            return
        _LIVE[key] = weakref.ref(module)
        victims = []
        for k in list(_LIVE):
            if len(_LIVE) <= MAX_LIVE:
                break
            m = _LIVE[k]()
            if m is None:
                del _LIVE[k]
            elif m is not module:
                victims.append(m)
                del _LIVE[k]
    for m in victims:
        m._retire()


def _forget(key: int) -> None:
    with _GLOBAL:
        _LIVE.pop(key, None)


# ----------------------------------------------------------------------------- the module
class WorkerModule:
    """A program's functions, hosted in a persistent sandbox process (same ``call`` as SandboxModule)."""

    def __init__(self, code: str, source: str, spec: ProgramSpec, proc: _Process | None = None):
        self.code, self.source, self.spec = code, source, spec
        self.names = [f.name for f in spec.functions]
        self.lines = {f.name: f.line for f in spec.functions}
        self._index = {n: i for i, n in enumerate(self.names)}
        self._lock = threading.RLock()
        self._holder: list[_Process | None] = [proc]
        self.strikes = self.deaths = self.restarts = self.calls = self.slow_calls = 0
        self.quarantined: str | None = None
        weakref.finalize(self, _close_holder, self._holder)
        weakref.finalize(self, _forget, id(self))
        if proc is not None:
            _touch(self)

    # -- lifecycle
    def _retire(self) -> None:
        """Close an idle worker (LRU); it is started again on the next call."""
        if self._lock.acquire(blocking=False):
            try:
                _close_holder(self._holder)
            finally:
                self._lock.release()

    def close(self) -> None:
        with self._lock:
            _close_holder(self._holder)

    def quarantine(self, reason: str) -> None:
        """Refuse every later call (a caller's decision, e.g. after the first failure in a run)."""
        with self._lock:
            if self.quarantined is None:
                self.quarantined = G.short(reason)
            _close_holder(self._holder)

    def _process(self) -> _Process:
        proc = self._holder[0]
        if proc is not None and proc.usable():
            _touch(self)
            return proc
        if proc is not None and proc.owner == os.getpid():
            proc.close()
        self._holder[0] = None
        proc = _Process()
        req = {"code": self.code, "origin": self.source, "sample": False, "num_keypoints": None,
               "time_limit": DEFAULT_TIME_LIMIT, "budget": 0.0}
        try:
            deadline = time.monotonic() + LOAD_WALL + GRACE
            proc.send(b"L" + json.dumps(req).encode(), deadline)
            first, second = proc.recv(deadline), proc.recv(deadline)
            spec = ProgramSpec.from_json(json.loads(first[1:]), self.source) if first[:1] == b"S" else None
            if spec is None or [f.name for f in spec.functions] != self.names or second[:1] != b"K":
                raise _Protocol
        except (_Dead, _Late, _Protocol, ValueError, ConstraintError):
            proc.kill()
            proc.close()
            self.quarantined = self.quarantined or "its sandbox process could not be started again"
            raise ConstraintQuarantined(self.names[0] if self.names else "<program>", None,
                                        f"the program is quarantined: {self.quarantined}", "quarantined") from None
        self.restarts += 1
        self._holder[0] = proc
        _touch(self)
        return proc

    # -- calls
    def call(self, name: str, end_effector: np.ndarray, keypoints: np.ndarray, *,
             grasp_cost: Callable[[int], float] | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
             max_events: int = DEFAULT_MAX_EVENTS, max_bytes: int = G.MAX_CALL_BYTES, **_: Any) -> float:
        """One function at one configuration, in the worker, under the limits; its scalar cost."""
        ee = np.asarray(end_effector, dtype=float).reshape(1, 3)
        kp = np.asarray(keypoints, dtype=float).reshape(1, -1, 3)
        return float(self._run([name], ee, kp, grasp_cost, time_limit, time_limit, max_events, max_bytes)[0, 0])

    def evaluate(self, names: Sequence[str], end_effectors: np.ndarray, keypoints: np.ndarray, *,
                 grasp_cost: Callable[[int], float] | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
                 batch_limit: float | None = None) -> np.ndarray:
        """(n, m) costs of functions ``names`` at n configurations, in one round trip.

        ``keypoints`` is (n, K, 3), or (K, 3) shared by all samples. Each call has
        ``time_limit``; the whole batch ``batch_limit`` (default: ``time_limit`` times
        min(n * m, BATCH_CALLS_LIMIT)). The first failing call fails the batch.
        """
        ee = np.asarray(end_effectors, dtype=float).reshape(-1, 3)
        kp = np.asarray(keypoints, dtype=float)
        if kp.ndim == 2:
            kp = np.broadcast_to(kp.reshape(1, -1, 3), (len(ee), kp.shape[0], 3))
        kp = kp.reshape(len(ee), -1, 3)
        if not names or not len(ee):
            return np.zeros((len(ee), len(names)))
        limit = batch_limit if batch_limit is not None else time_limit * min(len(ee) * len(names), BATCH_CALLS_LIMIT)
        return self._run(list(names), ee, kp, grasp_cost, time_limit, limit, DEFAULT_MAX_EVENTS, G.MAX_CALL_BYTES)

    def _run(self, names: list[str], ee: np.ndarray, kp: np.ndarray, grasp_cost: Callable[[int], float] | None,
             time_limit: float, batch_limit: float, max_events: int, max_bytes: int) -> np.ndarray:
        with self._lock:
            if self.quarantined is not None:
                raise ConstraintQuarantined(names[0], None, f"the program is quarantined: {self.quarantined}",
                                            "quarantined")
            try:
                idx = [self._index[n] for n in names]
            except KeyError as exc:
                raise ConstraintCallError(str(exc.args[0]), None, "no such function in the program", "input") from None
            n, k, m = kp.shape[0], kp.shape[1], len(names)
            if k > MAX_KEYPOINTS:
                raise ConstraintCallError(names[0], None, f"{k} keypoints (limit {MAX_KEYPOINTS})", "input")
            table = np.zeros(k) if grasp_cost is None else _grasp_table(grasp_cost, k)
            payload = b"".join((
                b"C", CALL_HEADER.pack(m, n, k, float(time_limit), float(batch_limit), int(max_events), int(max_bytes)),
                index_bytes(idx), np.ascontiguousarray(ee, dtype="<f8").tobytes(),
                np.ascontiguousarray(kp, dtype="<f8").tobytes(), table.astype("<f8", copy=False).tobytes(),
            ))
            proc = self._process()
            self.calls += n * m
            try:
                try:
                    reply = proc.request(payload, batch_limit + GRACE)
                except _DeadBeforeSend:  # it died while idle (killed from outside): not this call's doing
                    proc.reap()
                    proc.close()
                    self._holder[0] = None
                    proc = self._process()
                    reply = proc.request(payload, batch_limit + GRACE)
            except _Late:
                self._died(proc, names, killed=True, limit=batch_limit)
            except (_Dead, _Protocol):
                self._died(proc, names, killed=False, limit=batch_limit)
            except BaseException:  # interrupted (KeyboardInterrupt...): its late reply must not answer the next call
                proc.kill()
                proc.close()
                self._holder[0] = None
                raise
            if reply[:1] == b"V" and len(reply) == 5 + 8 * n * m:
                values = np.frombuffer(reply, dtype="<f8", count=n * m, offset=1)
                if np.isfinite(values).all():  # the worker checked; a process that ran model code is not believed
                    slow = int.from_bytes(reply[-4:], "little")
                    if slow:
                        self._slow(slow)
                    return values.reshape(n, m).copy()
            if reply[:1] == b"V":
                self._died(proc, names, killed=True, limit=batch_limit)
            exc = _decode_error(reply, self.source)
            if getattr(exc, "rule", None) in LIMIT_RULES:
                self._strike(f"{exc}")
            raise exc

    def _slow(self, count: int) -> None:
        """Calls that each used over SLOW_CALL_CPU of CPU: a program making many stalls a run; refuse it."""
        self.slow_calls += count
        if self.slow_calls >= MAX_SLOW_CALLS and self.quarantined is None:
            self.quarantined = (f"{self.slow_calls} calls each used over {SLOW_CALL_CPU:g} s of CPU "
                                "(a planner makes thousands)")
            _close_holder(self._holder)

    def _strike(self, reason: str) -> None:
        self.strikes += 1
        if self.strikes >= MAX_STRIKES and self.quarantined is None:
            self.quarantined = G.short(f"{self.strikes} limit failures, the last: {reason}")
            _close_holder(self._holder)

    def _died(self, proc: _Process, names: list[str], *, killed: bool, limit: float) -> None:
        status = proc.kill() if killed else proc.reap()
        dump = proc.diagnostics()
        proc.close()
        self._holder[0] = None
        fn, line = _from_dump(dump, self._index)
        fn = fn or names[0]
        if killed:
            rule, detail = "timeout", f"ran past the {limit:g} s wall-clock limit; the sandbox process was killed"
        else:
            rule, detail = _describe_status(status)
        self.deaths += 1
        cls = ConstraintTimeout if rule == "timeout" else ConstraintCallError
        exc = cls(fn, line, detail, rule)
        self._strike(str(exc))
        raise exc


def load(code: str, source: str, *, num_keypoints: int | None = None, time_limit: float = DEFAULT_TIME_LIMIT,
         sample: bool = True) -> tuple[ProgramSpec, WorkerModule, dict]:
    """Check ``code`` in a new worker, make its sample calls there; (spec, module, sample report).

    Raises ConstraintRuleError (a rule broken; found before any program code ran) or
    ConstraintCallError / ConstraintTimeout (a sample call failed or hit a limit).
    """
    proc = _Process()
    budget = min(SAMPLE_BUDGET, max(time_limit, 0.05) * 50)
    req = {"code": code, "origin": source, "sample": sample, "num_keypoints": num_keypoints,
           "time_limit": float(time_limit), "budget": budget}
    try:
        proc.send(b"L" + json.dumps(req).encode(), time.monotonic() + LOAD_WALL)
        first = proc.recv(time.monotonic() + LOAD_WALL)
    except (_Late, _Dead, _Protocol) as exc:
        status = proc.kill()
        proc.close()
        why = "the sandbox process did not finish in time" if isinstance(exc, _Late) else _describe_status(status)[1]
        raise ConstraintRuleError("sandbox", f"the program could not be checked: {why}",
                                  None, None, source) from None
    except BaseException:
        proc.kill()
        proc.close()
        raise
    if first[:1] != b"S":
        proc.close()
        raise _decode_error(first, source)
    try:
        spec = ProgramSpec.from_json(json.loads(first[1:]), source)
    except (ValueError, RecursionError, ConstraintRuleError):
        proc.kill()
        proc.close()
        raise ConstraintRuleError("sandbox", "malformed program description from the sandbox process", None,
                                  None, source) from None
    module = WorkerModule(code, source, spec, proc)
    try:
        second = proc.recv(time.monotonic() + budget + 1.0 + 2 * GRACE)  # compile + samples
    except _Late:
        module._died(proc, module.names or ["<program>"], killed=True, limit=budget)
    except (_Dead, _Protocol):
        module._died(proc, module.names or ["<program>"], killed=False, limit=budget)
    except BaseException:
        proc.kill()
        module.close()
        raise
    if second[:1] != b"K":
        module.close()
        raise _decode_error(second, source)
    try:
        report = json.loads(second[1:]) if len(second) > 1 else {}
        costs = {str(k): float(v) for k, v in report.get("costs", {}).items() if k in module._index}
    except (ValueError, TypeError, AttributeError):
        module.close()
        raise ConstraintRuleError("sandbox", "malformed sample report from the sandbox process", None, None,
                                  source) from None
    if not all(math.isfinite(v) for v in costs.values()):
        module.close()
        raise ConstraintRuleError("sandbox", "malformed sample report from the sandbox process", None, None, source)
    return spec, module, {"costs": costs, "calls": int(report.get("calls", 0) or 0),
                          "keypoints": int(report.get("keypoints", 0) or 0)}


def _after_fork_in_child() -> None:
    """A forked child must not share the parent's zygote or workers: it starts its own."""
    global _ZYGOTE, _GLOBAL, _PID
    _GLOBAL = threading.Lock()
    _PID = os.getpid()
    if _ZYGOTE is not None:
        _ZYGOTE.abandon()
        _ZYGOTE = None
    for ref in list(_LIVE.values()):
        m = ref()
        if m is not None:
            m._lock = threading.RLock()
            proc = m._holder[0]
            m._holder[0] = None
            if proc is not None:
                proc.abandon()
    _LIVE.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
