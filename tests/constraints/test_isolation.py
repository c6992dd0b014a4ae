"""The sandbox process: OS limits, watchdog, restart, quarantine, fork safety, one load path for every origin."""

from __future__ import annotations

import ast
import dataclasses
import gc
import io
import os
import pickle
import signal
import tempfile
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from hybridgen.constraints import (
    ConstraintCallError, ConstraintQuarantined, ConstraintRuleError, ConstraintTimeout, bundled_program_text,
    parse_program,
)
from hybridgen.constraints import isolation
from hybridgen.constraints.analysis import analyze
from hybridgen.constraints.sandbox import SandboxModule
from hybridgen.constraints.store import ATTR_ORIGIN, ATTR_TEXT, load_stored_program, save_program
from hybridgen.errors import ConstraintError

HEADER = "num_stages = 1\ngrasp_keypoints = [-1]\nrelease_keypoints = [-1]\n"
FN = "def stage1_subgoal_constraint1(end_effector, keypoints):\n"
GOOD = HEADER + FN + "    return float(np.linalg.norm(end_effector - keypoints[1]))\n"


def worker_pid(prog) -> int:
    proc = prog.module._holder[0]
    assert proc is not None and proc.usable()
    return proc.pid


def test_worker_runs_under_os_limits() -> None:
    prog = parse_program(GOOD)
    pid = worker_pid(prog)
    limits = Path(f"/proc/{pid}/limits").read_text()
    row = {ln[:26].strip(): ln[26:].split() for ln in limits.splitlines()[1:]}
    assert int(row["Max address space"][0]) <= 512 * 2**20  # numpy and the interpreter included
    assert int(row["Max data size"][0]) <= 512 * 2**20
    assert row["Max file size"][0] == "0" and row["Max core file size"][0] == "0"
    assert int(row["Max open files"][0]) <= 16 and row["Max processes"][0] == "0"
    assert row["Max cpu time"][0] != "unlimited"
    status = Path(f"/proc/{pid}/status").read_text()
    uid = int(next(ln for ln in status.splitlines() if ln.startswith("Uid:")).split()[1])
    if os.geteuid() == 0:
        assert uid == 65534  # model code never runs as root
    assert len(os.listdir(f"/proc/{pid}/fd")) <= 6  # stdin/out/err on /dev/null + the three pipes


def test_the_calling_process_never_parses_the_program(monkeypatch) -> None:
    def refuse(*a, **k):
        raise AssertionError("ast.parse called in the calling process")

    monkeypatch.setattr(ast, "parse", refuse)
    prog = parse_program(GOOD)
    assert prog.constraints[0](np.zeros(3), np.ones((2, 3))) == pytest.approx(np.sqrt(3))


def test_a_stopped_worker_is_killed_by_the_watchdog_restarted_then_quarantined() -> None:
    prog = parse_program(GOOD)
    c = prog.constraints[0]
    kp = np.ones((2, 3))
    for round_ in range(2):
        pid = worker_pid(prog)
        os.kill(pid, signal.SIGSTOP)  # hangs as a C-level stall would, out of the interpreter's reach
        t0 = time.perf_counter()
        with pytest.raises(ConstraintTimeout) as info:
            c(np.zeros(3), kp, time_limit=0.2)
        assert 0.6 <= time.perf_counter() - t0 < 3.0
        assert info.value.function == c.name and "wall-clock" in str(info.value)
        if round_ == 0:
            assert c(np.zeros(3), kp) == pytest.approx(np.sqrt(3))  # started again for the next call
            assert prog.module.restarts == 1 and prog.module.deaths == 1
    assert prog.quarantined
    t0 = time.perf_counter()
    with pytest.raises(ConstraintQuarantined):
        c(np.zeros(3), kp)
    assert time.perf_counter() - t0 < 0.05


def test_a_worker_killed_while_idle_is_replaced_without_a_strike() -> None:
    prog = parse_program(GOOD)
    pid = worker_pid(prog)
    os.kill(pid, signal.SIGKILL)
    time.sleep(0.05)
    assert prog.constraints[0](np.zeros(3), np.ones((2, 3))) == pytest.approx(np.sqrt(3))
    assert prog.module.strikes == 0 and prog.module.restarts == 1 and worker_pid(prog) != pid


def test_cpu_limit_signal_is_reported_as_cpu() -> None:
    prog = parse_program(GOOD)
    pid = worker_pid(prog)
    os.kill(pid, signal.SIGSTOP)
    err: list[BaseException] = []

    def call() -> None:
        try:
            prog.constraints[0](np.zeros(3), np.ones((2, 3)), time_limit=2.0)
        except ConstraintError as exc:
            err.append(exc)

    t = threading.Thread(target=call)
    t.start()
    time.sleep(0.2)  # the request is in the pipe; the worker wakes into SIGXCPU as if over RLIMIT_CPU
    os.kill(pid, signal.SIGXCPU)
    os.kill(pid, signal.SIGCONT)
    t.join(10)
    assert err and isinstance(err[0], ConstraintCallError) and err[0].rule == "cpu", err


def test_a_faulthandler_traceback_names_function_and_line() -> None:
    """What a killed worker leaves on its diagnostics pipe, parsed back into function and line."""
    import faulthandler

    spec, funcs = analyze(HEADER + FN + "    x = 1.0\n    y = get_grasping_cost_by_keypoint_idx(0)\n    return x\n")
    m = SandboxModule(funcs, "<t>")
    with tempfile.TemporaryFile() as f:
        m.call("stage1_subgoal_constraint1", np.zeros(3), np.zeros((1, 3)),
               grasp_cost=lambda i: faulthandler.dump_traceback(f, all_threads=False) or 0.0)
        f.seek(0)
        dump = f.read().decode()
    assert isolation._from_dump(dump, {"stage1_subgoal_constraint1": 0}) == ("stage1_subgoal_constraint1", 6)
    assert isolation._from_dump(dump, {}) == (None, None)  # an unknown name is not believed


def test_describe_status() -> None:
    assert isolation._describe_status(signal.SIGXCPU)[0] == "cpu"
    assert isolation._describe_status(signal.SIGKILL)[0] == "killed"
    assert isolation._describe_status(signal.SIGSEGV) == ("crash", "the sandbox process crashed (SIGSEGV)")
    assert isolation._describe_status(3 << 8)[1] == "the sandbox process exited with status 3"


def test_batch_evaluate_matches_single_calls_and_fails_as_a_whole() -> None:
    prog = parse_program(bundled_program_text("square"), "bundled:square")
    rng = np.random.default_rng(0)
    ee, kp = rng.uniform(-0.3, 0.3, (40, 3)), rng.uniform(-0.3, 0.3, (40, 6, 3))
    cs = prog.constraints
    batch = prog.evaluate(cs, ee, kp, grasp_cost=lambda i: float(i == 1))
    single = np.array([[c(ee[i], kp[i], grasp_cost=lambda j: float(j == 1)) for c in cs] for i in range(40)])
    np.testing.assert_allclose(batch, single)
    shared = prog.evaluate(cs[:2], ee, kp[0])
    assert shared.shape == (40, 2)
    np.testing.assert_allclose(cs[0].evaluate(ee, kp[0]), shared[:, 0])
    with pytest.raises(ConstraintCallError) as info:
        prog.evaluate(cs, ee, kp[:, :3])  # keypoint 5 is missing
    assert info.value.function.startswith("stage") and info.value.line is not None


def test_fewer_worker_processes_than_programs(monkeypatch) -> None:
    monkeypatch.setattr(isolation, "MAX_LIVE", 3)
    progs = [parse_program(GOOD.replace("keypoints[1]", f"keypoints[{i}]")) for i in range(6)]
    live = [p for p in progs if p.module._holder[0] is not None]
    assert len(live) <= 3
    kp = np.arange(18.0).reshape(6, 3)
    values = [p.constraints[0](np.zeros(3), kp) for p in progs]  # retired ones start again on demand
    assert values == pytest.approx([np.linalg.norm(kp[i]) for i in range(6)])
    assert all(p.module.strikes == 0 for p in progs)


def test_a_dropped_program_ends_its_worker() -> None:
    prog = parse_program(GOOD)
    pid = worker_pid(prog)
    del prog
    gc.collect()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/status").read_text().split("State:")[1].split()[0]
        except (FileNotFoundError, IndexError):
            break
        if state == "Z":
            break
        time.sleep(0.05)
    else:
        pytest.fail("the worker outlived its program")


def test_fork_child_gets_its_own_sandbox() -> None:
    prog = parse_program(GOOD)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - child
        code = 1
        try:
            v = prog.constraints[0](np.zeros(3), np.ones((2, 3)))
            os.write(w, repr(v).encode())
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    _, status = os.waitpid(pid, 0)
    out = os.read(r, 100).decode()
    os.close(r)
    assert os.WEXITSTATUS(status) == 0 and float(out) == pytest.approx(np.sqrt(3))
    assert prog.constraints[0](np.zeros(3), np.ones((2, 3))) == pytest.approx(np.sqrt(3))  # the parent's still works


def test_pickle_travels_as_text_and_is_checked_again() -> None:
    prog = parse_program(bundled_program_text("square"), "bundled:square")
    back = pickle.loads(pickle.dumps(prog))
    assert back.num_stages == 3 and [c.name for c in back.constraints] == [c.name for c in prog.constraints]
    assert back.module is not prog.module
    tampered = dataclasses.replace(prog, source_text=prog.source_text.replace(
        "cost = np.linalg.norm(end_effector - keypoints[1])", "cost = np.zeros(10**10)"))
    with pytest.raises(ConstraintCallError) as info:
        pickle.loads(pickle.dumps(tampered))
    assert info.value.rule == "size"


def _store(path: Path, text: str, origin: str | None) -> None:
    with h5py.File(path, "w") as f:
        g = f.create_group("data")
        g.attrs[ATTR_TEXT] = text
        if origin is not None:
            g.attrs[ATTR_ORIGIN] = origin


@pytest.mark.parametrize("origin", ["offline:bundled", "gemini:gemini-2.5", None, "\x1b[2Jx" * 5000])
def test_a_stored_program_gets_every_check_whatever_its_origin(tmp_path: Path, origin: str | None) -> None:
    path = tmp_path / "source.hdf5"
    bomb = HEADER + FN + "    x = 0\n    if get_grasping_cost_by_keypoint_idx(0) == 1:\n" \
        "        for i in range(10**6):\n            for j in range(10**6):\n                x = x + 1\n    return x\n"
    _store(path, bomb, origin)
    t0 = time.perf_counter()
    with pytest.raises(ConstraintTimeout) as info:
        load_stored_program(path)
    assert time.perf_counter() - t0 < 10
    assert info.value.line in (7, 8, 9) and "helper 1" in str(info.value)  # inside the loops
    _store(path, GOOD, origin)
    prog = load_stored_program(path)
    assert len(prog.origin) <= 200 and "\x1b" not in prog.origin
    save_program(path, prog)
    assert load_stored_program(path).source_text == GOOD


def test_a_huge_stored_attribute_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    _store(path, "#" * 2_000_000, "x")
    with pytest.raises(ConstraintRuleError) as info:
        load_stored_program(path)
    assert info.value.rule == "size"


def test_the_zygote_is_started_again_when_it_is_gone() -> None:
    parse_program(GOOD)
    z = isolation._ZYGOTE
    z.proc.kill()
    z.proc.wait()
    prog = parse_program(GOOD)
    assert isolation._ZYGOTE is not z
    assert prog.constraints[0](np.zeros(3), np.ones((2, 3))) == pytest.approx(np.sqrt(3))


def test_check_file_on_bundled_program_is_fast(tmp_path: Path) -> None:
    from hybridgen.constraints.check import check_file

    p = tmp_path / "square.py"
    p.write_text(bundled_program_text("square"))
    out = io.StringIO()
    t0 = time.perf_counter()
    assert check_file(p, out=out) == 0
    assert time.perf_counter() - t0 < 2.0
    assert "sample calls: " in out.getvalue()
