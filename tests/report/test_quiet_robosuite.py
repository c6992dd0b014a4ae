"""Our commands print nothing of robosuite's import-time advice (macro file, robosuite_models, mink IK)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent


def _stderr(cmd: list[str]) -> str:
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    return proc.stderr


def test_tasks_prints_no_robosuite_warning():
    err = _stderr([str(BIN / "hybridgen"), "tasks"])
    assert "robosuite WARNING" not in err and "private macro" not in err, err


def test_importing_robosuite_through_sim_is_quiet():
    """Both ways in: a module of sim/ that imports robosuite itself, and the env's own import."""
    code = "import hybridgen.sim.objects.base; from hybridgen.sim.env import controller_config; controller_config()"
    err = _stderr([sys.executable, "-c", code])
    assert "robosuite WARNING" not in err and "mink" not in err and "robosuite_models" not in err, err
