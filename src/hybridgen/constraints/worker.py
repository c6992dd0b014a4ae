"""The sandbox process side: a zygote that forks one worker per program, and the worker loop.

The zygote is started once per calling process (``isolation.py``) with numpy and the
sandbox already imported, so a new worker costs a ``fork`` (milliseconds), not an
interpreter start. It talks to the calling process over a ``SOCK_SEQPACKET`` socket:

    S (+3 fds)  fork a worker on these pipes -> P pid
    K pid       dump the worker's traceback (SIGUSR1), kill it, reap it -> R wait-status
    W pid       reap a worker that closed its pipes -> R wait-status

Only the zygote signals or reaps workers, and only its own unreaped children, so a pid
is never reused under a signal. A worker, right after the fork and before it reads any
program text, closes every other descriptor and applies its OS limits: address space and
data segment (RLIMIT_AS / RLIMIT_DATA), no files written (RLIMIT_FSIZE 0), no core
files, few descriptors, no new processes (RLIMIT_NPROC 0), a CPU-time limit per request
(RLIMIT_CPU, raised before each request to "used + this request's budget"), and, when
started as root, it drops to uid/gid 65534. faulthandler writes the Python traceback to
a diagnostics pipe on SIGUSR1, SIGXCPU and fatal signals, so the calling process can
name the function and line a killed call was in.

Worker frames (both ways): 4-byte little-endian length + payload. Requests:

    L json      check + compile a program (+ the sample calls) -> S spec, then K costs | E error
    C binary    evaluate functions on n samples                 -> V float64 values + u32 slow calls | E error

A sample call over ``SLOW_CALL_CPU`` of CPU rejects the program (rule 'slow'); at run time
such calls are counted in the reply and the calling side quarantines a program that makes
``MAX_SLOW_CALLS`` of them.

Errors are JSON ``{"kind", "function", "line", "rule", "detail"}``; every string in them
is printable ASCII and short.
"""

from __future__ import annotations

import faulthandler
import json
import math
import os
import resource
import signal
import socket
import struct
import sys
import time
import warnings

import numpy as np

from . import guards as G
from .analysis import analyze
from .errors import ConstraintCallError, ConstraintRuleError
from .samples import SEEDS, grasp_variants, sample_inputs
from .sandbox import DEFAULT_MAX_EVENTS, SandboxModule

FD_REQ, FD_RESP, FD_DIAG = 3, 4, 5
WORKER_MEMORY = 512 * 2**20  # address space of one worker, numpy included
# functions m, samples n, keypoints k, time limit, batch limit, events, bytes; padded so the floats are aligned
CALL_HEADER = struct.Struct("<HIIddqq5x")  # 47 bytes + the op byte = 48


def index_bytes(idx: list[int]) -> bytes:
    """Function indices as u16, padded to a multiple of 4 (8 bytes)."""
    pad = (-len(idx)) % 4
    return struct.pack(f"<{len(idx) + pad}H", *idx, *([0] * pad))
ZYGOTE_MSG = struct.Struct("<ci")
MAX_REQUEST = 64 * 2**20
SLOW_CALL_CPU = 0.05  # s of CPU one call may take and still count as usable (a planner makes thousands)


# ----------------------------------------------------------------------------- zygote
def zygote_main(sock_fd: int) -> None:
    """Serve spawn / kill / wait requests until the calling process goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _warm_up()
    sock = socket.socket(fileno=sock_fd)
    alive: set[int] = set()
    exited: dict[int, int] = {}
    sock.send(ZYGOTE_MSG.pack(b"Z", os.getpid()))
    sock.settimeout(1.0)
    try:
        while True:
            _reap(alive, exited)
            try:
                msg, fds, _, _ = socket.recv_fds(sock, 64, 4)
            except socket.timeout:
                continue
            except OSError:
                break
            if not msg:
                break
            op, pid = ZYGOTE_MSG.unpack(msg[: ZYGOTE_MSG.size])
            if op == b"S":
                child = os.fork()
                if child == 0:
                    code = 0
                    try:
                        sock.close()
                        _worker_entry(fds)
                    except BaseException as exc:  # noqa: BLE001 - a worker never returns into the zygote loop
                        code = 70
                        try:
                            os.write(FD_DIAG, f"worker failed: {type(exc).__name__}: {exc}"[:2000].encode("ascii", "replace"))
                        except OSError:
                            pass
                    finally:
                        os._exit(code)
                for fd in fds:
                    os.close(fd)
                alive.add(child)
                sock.send(ZYGOTE_MSG.pack(b"P", child))
            elif op == b"K":
                sock.send(ZYGOTE_MSG.pack(b"R", _kill(pid, alive, exited)))
            elif op == b"W":
                sock.send(ZYGOTE_MSG.pack(b"R", _wait(pid, alive, exited, 2.0)))
            else:
                for fd in fds:
                    os.close(fd)
    finally:
        for pid in alive:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except OSError:
                pass


_WARM_UP = """
num_stages = 1
grasp_keypoints = [-1]
release_keypoints = [-1]
def stage1_subgoal_constraint1(end_effector, keypoints):
    a = np.linalg.norm(keypoints - end_effector, axis=1)
    b = np.array([np.dot(end_effector, keypoints[0]), np.cross(end_effector, keypoints[0])[0]])
    c = [abs(x) for x in a] + [max(a), min(a), sum(a), float(np.mean(a)), np.median(a), np.std(a)]
    d = np.clip(np.linspace(0, 1, 5), 0.1, 0.9).tolist()
    return float(sum(c)) + b[0] + d[0] + get_grasping_cost_by_keypoint_idx(0)
def stage1_path_constraint1(end_effector, keypoints):
    return keypoints[100][0]
"""


def _warm_up() -> None:
    """Import and run, before any worker is forked, what a call may load lazily.

    A worker cannot import later: it may have dropped to an unprivileged user and its
    descriptors are limited; anything imported here is shared by every fork.
    """
    import unicodedata  # noqa: F401 - NFKC normalisation of identifiers in ast.parse

    unicodedata.normalize("NFKC", "\uff45val")
    spec, funcs = analyze(_WARM_UP, "<warm-up>")
    module = SandboxModule(funcs, "<warm-up>")
    ee, kp = sample_inputs(4, 0)
    module.call("stage1_subgoal_constraint1", ee, kp, grasp_table=np.zeros(4))
    for bad in ("stage1_path_constraint1",):
        try:
            module.call(bad, ee, kp)
        except ConstraintCallError:
            pass
    try:
        analyze("x = (\n", "<warm-up>")
    except ConstraintRuleError:
        pass
    str(np.zeros((2, 2)))
    json.dumps(spec.to_json())


def _reap(alive: set[int], exited: dict[int, int]) -> None:
    while alive:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        alive.discard(pid)
        exited[pid] = status
        while len(exited) > 4096:
            exited.pop(next(iter(exited)))


def _wait(pid: int, alive: set[int], exited: dict[int, int], timeout: float) -> int:
    if pid in exited:
        return exited.pop(pid)
    if pid not in alive:
        return -1
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            alive.discard(pid)
            return status
        time.sleep(0.005)
    os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    alive.discard(pid)
    return status


def _kill(pid: int, alive: set[int], exited: dict[int, int]) -> int:
    if pid in exited:
        return exited.pop(pid)
    if pid not in alive:
        return -1
    done, status = os.waitpid(pid, os.WNOHANG)
    if done:
        alive.discard(pid)
        return status
    os.kill(pid, signal.SIGUSR1)  # faulthandler: the traceback goes to the diagnostics pipe
    time.sleep(0.03)
    os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    alive.discard(pid)
    return status


# ----------------------------------------------------------------------------- worker setup
def _vm_size() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _worker_entry(fds: list[int]) -> None:
    # descriptors: the three pipes at 3, 4, 5; 0-2 on /dev/null; nothing else
    high = [_dup_high(fd) for fd in fds]
    for fd in fds:
        os.close(fd)
    for target, fd in zip((FD_REQ, FD_RESP, FD_DIAG), high):
        os.dup2(fd, target)
        os.close(fd)
    null = os.open(os.devnull, os.O_RDWR)
    for target in (0, 1, 2):
        os.dup2(null, target)
    os.closerange(FD_DIAG + 1, 4096)
    os.set_blocking(FD_REQ, True)
    os.set_blocking(FD_RESP, True)
    faulthandler.enable(file=FD_DIAG, all_threads=False)
    faulthandler.register(signal.SIGUSR1, file=FD_DIAG, all_threads=False, chain=False)
    faulthandler.register(signal.SIGXCPU, file=FD_DIAG, all_threads=False, chain=True)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _apply_limits()
    np.seterr(all="ignore")
    warnings.simplefilter("ignore")
    _serve()


def _dup_high(fd: int) -> int:
    import fcntl

    return fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 100)


def _apply_limits() -> None:
    vm = _vm_size()
    mem = max(WORKER_MEMORY, vm + 128 * 2**20)
    limits = [
        (resource.RLIMIT_AS, mem), (resource.RLIMIT_DATA, mem), (resource.RLIMIT_CORE, 0),
        (resource.RLIMIT_FSIZE, 0), (resource.RLIMIT_NOFILE, 16), (resource.RLIMIT_NPROC, 0),
    ]
    for which, value in limits:
        try:
            resource.setrlimit(which, (value, value))
        except (ValueError, OSError):
            pass
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # never run model code as root
        try:
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
        except OSError:
            pass


_CPU = [0.0, 0.0, 0]  # wall clock and CPU time at the last look, the soft RLIMIT_CPU in force


def _cpu_budget(seconds: float) -> None:
    """RLIMIT_CPU soft limit: at most CPU used so far + this request's budget + 2 s (SIGXCPU past it).

    Set again only when the one in force might not allow ``seconds`` more (the limit has
    one-second granularity). A single-threaded process uses no more CPU than wall-clock
    time, so most calls need no system call at all.
    """
    now = time.perf_counter()
    wall, cpu, soft = _CPU
    if soft and cpu + (now - wall) + seconds + 0.5 <= soft:
        return
    ru = resource.getrusage(resource.RUSAGE_SELF)
    used = ru.ru_utime + ru.ru_stime
    soft = int(math.ceil(used + seconds)) + 2
    _, hard = resource.getrlimit(resource.RLIMIT_CPU)
    if hard != resource.RLIM_INFINITY:
        soft = min(soft, hard)
    resource.setrlimit(resource.RLIMIT_CPU, (soft, hard))
    _CPU[:] = [now, used, soft]


# ----------------------------------------------------------------------------- worker loop
def _read_exact(n: int) -> bytes | None:
    buf = bytearray()
    while len(buf) < n:
        chunk = os.read(FD_REQ, n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)


def _write(payload: bytes) -> None:
    data = memoryview(struct.pack("<I", len(payload)) + payload)
    while data:
        data = data[os.write(FD_RESP, data):]


def _error(exc: BaseException, **extra) -> bytes:
    if isinstance(exc, ConstraintRuleError):
        d = {"kind": "rule", "rule": exc.rule, "detail": exc.detail, "line": exc.line, "function": exc.function}
    elif isinstance(exc, ConstraintCallError):
        d = {"kind": "call", "rule": exc.rule, "detail": exc.detail, "line": exc.line, "function": exc.function}
    else:
        d = {"kind": "call", "rule": "runtime", "detail": f"{type(exc).__name__}: {exc}", "line": None,
             "function": None}
    d.update(extra)
    for k in ("rule", "detail", "function"):
        if d.get(k) is not None:
            d[k] = G.short(str(d[k]), G.MAX_MESSAGE if k == "detail" else 80)
    if d.get("line") is not None and type(d["line"]) is not int:
        d["line"] = None
    return b"E" + json.dumps(d).encode()


def _serve() -> None:
    module: SandboxModule | None = None
    names: list[str] = []
    while True:
        head = _read_exact(4)
        if head is None:
            return
        n = int.from_bytes(head, "little")
        if n > MAX_REQUEST:
            return
        msg = _read_exact(n)
        if msg is None:
            return
        op = msg[:1]
        if op == b"L":
            module, names = _load(json.loads(msg[1:]))
        elif op == b"C":
            _write(_call(module, names, msg[1:]))
        else:
            return


def _load(req: dict) -> tuple[SandboxModule | None, list[str]]:
    time_limit, budget = float(req["time_limit"]), float(req["budget"])
    _cpu_budget(budget + 10.0)
    origin = str(req["origin"])
    try:
        spec, funcs = analyze(str(req["code"]), origin)
    except ConstraintRuleError as exc:
        _write(_error(exc))
        return None, []
    except (RecursionError, MemoryError) as exc:
        _write(_error(ConstraintRuleError("depth", f"cannot analyse: {type(exc).__name__}", None, None, origin)))
        return None, []
    _write(b"S" + json.dumps(spec.to_json()).encode())
    try:
        module = SandboxModule(funcs, origin)
    except ConstraintRuleError as exc:
        _write(_error(exc))
        return None, []
    names = [f.name for f in spec.functions]
    k = req.get("num_keypoints")
    if k is not None and spec.max_keypoint_index >= int(k):
        _write(_error(ConstraintRuleError("keypoint-index", f"program uses keypoint {spec.max_keypoint_index} but "
                                          f"the scene has {int(k)} keypoints", None, None, origin)))
        return None, []
    if not req.get("sample"):
        _write(b"K{}")
        return module, names
    k = max(spec.max_keypoint_index + 1, 1) if k is None else int(k)
    samples = [sample_inputs(k, seed) for seed in SEEDS]
    variants = grasp_variants(k, spec.grasp_keypoints, spec.helper_indices)
    deadline = time.perf_counter() + budget
    costs: dict[str, float] = {}
    calls = 0
    for name in names:
        for si, (ee, kp) in enumerate(samples):
            for label, table in variants:
                if time.perf_counter() > deadline:
                    _write(_error(ConstraintCallError(name, None, f"the sample calls took over {budget:g} s in "
                                                      "total", "timeout")))
                    return None, []
                where = f"keypoint sample {si + 1} of {len(samples)}, {label}"
                c0 = time.process_time()
                try:
                    cost = module.call(name, ee, kp, grasp_table=table, time_limit=time_limit, deadline=deadline)
                except ConstraintCallError as exc:
                    _write(_error(exc, sample=where))
                    return None, []
                cpu = time.process_time() - c0
                if cpu > SLOW_CALL_CPU:
                    _write(_error(ConstraintCallError(name, module.lines.get(name), f"one call used {cpu:.3f} s of CPU "
                                                      f"(limit {SLOW_CALL_CPU:g} s: a planner makes thousands)",
                                                      "slow"), sample=where))
                    return None, []
                calls += 1
                costs.setdefault(name, cost)
    _write(b"K" + json.dumps({"costs": costs, "calls": calls, "keypoints": k}).encode())
    return module, names


def _call(module: SandboxModule | None, names: list[str], body: bytes) -> bytes:
    if module is None:
        return _error(ConstraintCallError("<program>", None, "no program loaded", "sandbox"))
    m, n, k, time_limit, batch_limit, max_events, max_bytes = CALL_HEADER.unpack_from(body)
    off = CALL_HEADER.size
    idx = struct.unpack_from(f"<{m}H", body, off)
    off += 2 * (m + (-m) % 4)
    floats = np.frombuffer(body, dtype="<f8", offset=off)
    ee = floats[: 3 * n].reshape(n, 3)
    kp = floats[3 * n: 3 * n + 3 * n * k].reshape(n, k, 3)
    table = floats[3 * n + 3 * n * k: 3 * n + 3 * n * k + k]
    fns = [names[i] for i in idx]
    _cpu_budget(batch_limit + 1.0)
    deadline = time.perf_counter() + batch_limit
    events, nbytes = max_events or DEFAULT_MAX_EVENTS, max_bytes or G.MAX_CALL_BYTES
    call, clock = module.call, time.process_time
    out, slow = [], 0
    for i in range(n):
        for name in fns:
            c0 = clock()
            try:
                out.append(call(name, ee[i], kp[i], grasp_table=table, time_limit=time_limit, max_events=events,
                                max_bytes=nbytes, deadline=deadline))
            except ConstraintCallError as exc:
                return _error(exc, sample=i)
            except Exception as exc:  # noqa: BLE001 - never let the loop die on a guard bug
                return _error(ConstraintCallError(name, None, f"{type(exc).__name__}: {exc}"), sample=i)
            if clock() - c0 > SLOW_CALL_CPU:
                slow += 1
    return b"V" + struct.pack(f"<{len(out)}dI", *out, slow)


if __name__ == "__main__":  # pragma: no cover - started by isolation.py
    zygote_main(int(sys.argv[1]))
