"""No EGL teardown traceback at exit: renderers are closed before mujoco's atexit ``eglTerminate``.

Before the fix, a renderer still open at interpreter exit (an env never closed, kept by a
reference cycle until the final collection) freed its EGL context against the terminated
display: "Exception ignored in Renderer.__del__ ... EGL_NOT_INITIALIZED", exit status 0.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hybridgen.sim import make_env, renderers

pytestmark = pytest.mark.sim

BIN = Path(sys.executable).parent
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
NOISE = ("Traceback", "Exception ignored", "EGLError")

LEAK = """
from hybridgen.sim import make_env
env = make_env("square_d0")
env.reset(0)
print(int(env.render(height=24, width=32).rgb.shape[1]))
env.cycle = env  # never closed, and not freed by refcount: only the final collection frees it
del env
"""


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stderr
    assert not [n for n in NOISE if n in proc.stderr], proc.stderr
    return proc


def test_an_env_left_open_at_exit_exits_quietly() -> None:
    assert _run([sys.executable, "-c", LEAK]).stdout.strip() == "32"


def test_analyze_and_keypoints_commands_exit_quietly(tmp_path) -> None:
    src = tmp_path / "src.hdf5"
    _run([str(BIN / "hybridgen"), "collect", "--task", "square_d0", "-n", "1", "--out", str(src), "--seed", "2"])
    out = _run([str(BIN / "hybridgen"), "analyze", "--task", "square_d0", "--print-prompt", str(tmp_path / "p"),
                str(src)]).stdout
    assert "prompts written to" in out and (tmp_path / "p" / "constraints.media1.mp4").stat().st_size > 0
    _run([str(BIN / "hybridgen"), "analyze", "--task", "square_d0", str(src)])
    _run([str(BIN / "hybridgen"), "keypoints", "--task", "square_d0", "--out", str(tmp_path / "kp.png"),
          "--json", str(tmp_path / "kp.json")])


def test_renderers_are_closed_on_model_reload_and_close() -> None:
    env = make_env("square_d1")  # the peg is a fixture: each scene is its own model XML
    try:
        env.reset(1)
        first = env.get_state()
        env.reset(2)
        base = renderers.open_count()
        env.render(height=16, width=16)
        env.render(height=16, width=24)
        old = list(env._renderers.values())
        assert renderers.open_count() == base + 2
        env.set_state(first)  # another model: the old renderers are closed, not left to the GC
        assert renderers.open_count() == base and all(r._gl_context is None for r in old)
        assert env.render(height=16, width=16).rgb.shape == (16, 16, 3)
        assert renderers.open_count() == base + 1
    finally:
        env.close()
    assert renderers.open_count() == base
