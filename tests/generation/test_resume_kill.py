"""A real `hybridgen generate` killed (SIGKILL) at 20+ random moments resumes to the uninterrupted demos.

One output file is driven through many lives: each is started with --resume and killed at a
seeded random moment (during start-up and resume, while attempts run, or inside a commit via the
writer's test hook, which kills after the W-th write of the first transaction). After every kill
the output must be a file `hybridgen inspect` accepts holding a prefix of the reference run's
demos (same actions, states and attempt indices); the last life runs to the end and must equal it.
"""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hybridgen.cli import main
from hybridgen.dataset.hdf5 import demo_names, open_dataset, undo_path

pytestmark = [pytest.mark.sim, pytest.mark.slow]

NUM = 6
GEN = ["--task", "square_d0", "--num", str(NUM), "--seed", "1", "--quiet"]


def _cmd(src, out, *extra) -> list[str]:
    return [sys.executable, "-m", "hybridgen.cli", "generate", "--source", str(src), "--out", str(out), *GEN, *extra]


def _env(kill_at: str | None = None) -> dict:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    env.pop("HYBRIDGEN_TEST_KILL_IN_COMMIT", None)
    if kill_at:
        env["HYBRIDGEN_TEST_KILL_IN_COMMIT"] = kill_at
    return env


def _demos(path) -> list[tuple[int, np.ndarray, np.ndarray]]:
    with open_dataset(path) as f:
        return [(int(f["data"][n].attrs["attempt"]), f["data"][n]["actions"][()], f["data"][n]["states"][()])
                for n in demo_names(f)]


def _same(got, want) -> bool:
    return len(got) == len(want) and all(
        a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2]) for a, b in zip(got, want))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("kill")
    src = d / "src.hdf5"
    assert main(["collect", "--task", "square_d0", "-n", "3", "--out", str(src), "--seed", "7"]) == 0
    ref = d / "ref.hdf5"
    subprocess.run(_cmd(src, ref), env=_env(), check=True, stdout=subprocess.DEVNULL)
    return d, src, ref


def _log_lines(out: Path) -> int:
    p = Path(str(out) + ".attempts.jsonl")
    return p.read_bytes().count(b"\n") if p.exists() else 0


def test_killed_generate_resumes_to_the_same_demos(runs, capsys):
    d, src, ref = runs  # ~3 min on 2 busy cores
    want = _demos(ref)
    assert len(want) == NUM
    rng = random.Random(16)
    out = d / "killed.hdf5"
    # ~11 attempts in all: "running" lives finish one or two, "commit" lives up to their first success,
    # "early" lives (start-up, roll-back, resume, the first attempt) rarely one; the last life ends the run
    modes = ["early"] * 14 + ["running"] * 4 + ["commit"] * 6
    total = len(Path(str(ref) + ".attempts.jsonl").read_text().splitlines())
    rng.shuffle(modes)
    kills, in_commit = 0, 0
    for life, mode in enumerate(modes):
        extra = ("--resume",) if life else ()
        if total - _log_lines(out) <= 2:
            mode = "early"  # keep the last attempts for the final life
        kill_at = f"1:{rng.randint(1, 105)}" if mode == "commit" else None
        before = _log_lines(out)
        proc = subprocess.Popen(_cmd(src, out, *extra), env=_env(kill_at), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
        t0 = time.monotonic()
        if mode == "early":
            deadline = t0 + rng.uniform(0.3, 3.5)
        elif mode == "running":  # once this life has finished an attempt, a little later
            while _log_lines(out) == before and proc.poll() is None and time.monotonic() < t0 + 60:
                time.sleep(0.05)
            deadline = time.monotonic() + rng.uniform(0.0, 3.0)
        else:
            deadline = t0 + 60  # the hook kills it inside its first commit (or it ends)
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        rc = proc.wait()
        err = proc.stderr.read().decode()
        if rc == 0:
            break  # finished before its kill moment
        assert rc == -signal.SIGKILL, err
        kills += 1
        in_commit += undo_path(out).exists()
        if out.exists():  # a valid file from the writer's first moment (an "early" kill may precede it)
            assert main(["inspect", str(out)]) == 0, capsys.readouterr().err
            got = _demos(out)
            assert _same(got, want[: len(got)]), f"life {life} ({mode}): demos are not a prefix of the reference"
        else:
            assert life == 0 and mode == "early"
    final = subprocess.run(_cmd(src, out, "--resume"), env=_env(), stderr=subprocess.PIPE)
    assert final.returncode == 0, final.stderr.decode()
    assert main(["inspect", str(out)]) == 0
    assert _same(_demos(out), want)  # none lost, none repeated, same attempt indices
    ref_log = Path(str(ref) + ".attempts.jsonl").read_text().splitlines()
    got_log = Path(str(out) + ".attempts.jsonl").read_text().splitlines()
    assert [line.split('"result"')[1][:12] for line in got_log] == [line.split('"result"')[1][:12] for line in ref_log]
    assert kills >= 20 and in_commit >= 3, (kills, in_commit)
