"""Our commands print nothing of robosuite's import-time advice (macro file, robosuite_models, mink IK).

robosuite 1.5.2 logs five WARNING lines while it is imported (robosuite/macros.py: no private
macro file, x3; robosuite/__init__.py: no robosuite_models, no mink IK); ``hybridgen.sim``
filters exactly those records on robosuite's logger before anything imports robosuite.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent
NOTICES = ("No private macro file", "private macro file", "setup_macros.py", "robosuite_models", "mink",
           "robosuite WARNING")


def _run(cmd: list[str], rc: int = 0) -> str:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == rc, proc.stderr
    both = proc.stdout + proc.stderr
    assert [n for n in NOTICES if n in both] == [], both
    return both


def test_tasks_prints_no_robosuite_warning():
    out = _run([str(BIN / "hybridgen"), "tasks"])
    assert "square_d0" in out


def test_a_command_that_builds_an_env_prints_none_and_our_errors_still_show(tmp_path):
    out = _run([str(BIN / "hybridgen"), "collect", "--task", "square_d0", "-n", "1", "--out", str(tmp_path / "s.hdf5")])
    assert "collected 1 successful demos" in out
    err = _run([str(BIN / "hybridgen"), "collect", "--task", "no_such_task", "-n", "1", "--out", str(tmp_path / "x.hdf5")],
               rc=2)
    assert "no_such_task" in err


def test_importing_robosuite_through_sim_is_quiet():
    """Both ways in: a module of sim/ that imports robosuite itself, and the env's own import."""
    code = "import hybridgen.sim.objects.base; from hybridgen.sim.env import controller_config; controller_config()"
    _run([sys.executable, "-c", code])


def test_only_import_time_notices_are_filtered():
    """The filter drops WARNING-and-below records of robosuite's two import-time files, nothing else."""
    from hybridgen.sim.env import _ImportNotices

    def record(path: str, level: int) -> logging.LogRecord:
        return logging.LogRecord("robosuite_logs", level, path, 57, "msg", None, None)

    f = _ImportNotices()
    macros = os.path.join("site-packages", "robosuite", "macros.py")
    init = os.path.join("site-packages", "robosuite", "__init__.py")
    other = os.path.join("site-packages", "robosuite", "environments", "base.py")
    assert [f.filter(record(p, logging.WARNING)) for p in (macros, init, other)] == [False, False, True]
    assert f.filter(record(macros, logging.ERROR)) is True
