"""Suite-wide setup: offscreen rendering, and torchvision imported before any EGL context."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

try:  # torchvision (via open_clip) segfaults if imported after an EGL context exists
    import open_clip  # noqa: F401
except ImportError:  # the [clip] extra is optional
    pass
