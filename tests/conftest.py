"""Suite-wide setup: offscreen rendering, torchvision imported before any EGL context, bench/ importable."""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

try:  # torchvision (via open_clip) segfaults if imported after an EGL context exists
    import open_clip  # noqa: F401
except ImportError:  # the [clip] extra is optional
    pass

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # bench/ modules (planner fixtures, the ReKep baseline, failures) serve their scripts and tests
    sys.path.append(str(REPO))
