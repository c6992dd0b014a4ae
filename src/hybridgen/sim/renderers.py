"""Offscreen renderers that are freed while their EGL display is still alive.

mujoco's EGL backend terminates its display in an ``atexit`` hook registered when the first
GL context is made. A ``mujoco.Renderer`` still open after that -- an env nobody closed, or
one held by a reference cycle until the interpreter's final collection -- frees its context
in ``__del__`` against the dead display, and Python prints "Exception ignored in
Renderer.__del__ ... EGLError(err = EGL_NOT_INITIALIZED, baseOperation = eglDestroyContext)"
(or an AttributeError once the EGL module is torn down) after a command that succeeded.
So every renderer of ``hybridgen.sim`` is opened here, and a hook registered right after the
first one closes those still open; ``atexit`` runs last-registered first, so it runs before
mujoco's ``eglTerminate``.
"""

from __future__ import annotations

import atexit
import weakref

import mujoco

_OPEN: weakref.WeakSet = weakref.WeakSet()
_HOOKED: list[bool] = []


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` that is closed before the GL display goes away at exit."""
    r = mujoco.Renderer(model, height=height, width=width)
    _OPEN.add(r)
    if not _HOOKED:  # after the first context exists, so after mujoco registered eglTerminate
        atexit.register(close_all)
        _HOOKED.append(True)
    return r


def close_renderer(r: mujoco.Renderer) -> None:
    """Free ``r``'s GL and MuJoCo contexts now (idempotent)."""
    r.close()
    _OPEN.discard(r)


def close_all() -> int:
    """Close every renderer still open; returns how many were."""
    live = list(_OPEN)
    for r in live:
        close_renderer(r)
    return len(live)


def open_count() -> int:
    """Renderers opened here and not yet closed or collected."""
    return len(_OPEN)


__all__ = ["close_all", "close_renderer", "open_count", "open_renderer"]
