"""Object models by logical name: the generic table env builds a task's scene from these.

Model builders import robosuite, so they load lazily: ``dims`` stays importable (by the
checks and experts) without robosuite's import-time noise.
"""

from __future__ import annotations

import importlib

from ...errors import TaskError

# logical object name -> (module in this package, builder function)
FACTORIES: dict[str, tuple[str, str]] = {
    "needle": ("fine", "needle"),
    "tripod": ("fine", "tripod"),
    "coffee_machine": ("fine", "coffee_machine"),
    "coffee_pod": ("fine", "coffee_pod"),
    "coffee_machine_mug_area": ("fine", "coffee_machine_mug_area"),
    "base": ("assembly", "assembly_base"),
    "piece_1": ("assembly", "piece_1"),
    "piece_2": ("assembly", "piece_2"),
    "cabinet": ("cabinet", "cabinet"),
    "drawer": ("cabinet", "cabinet"),
    "hammer": ("hammer", "hammer"),
    "mug": ("mug", "mug"),
}


def build_object(kind: str, name: str | None = None):
    """A fresh model of object ``kind`` named ``name`` (default: the kind)."""
    try:
        module, fn = FACTORIES[kind]
    except KeyError:
        raise TaskError(f"no object model {kind!r}; known: {', '.join(sorted(FACTORIES))}") from None
    return getattr(importlib.import_module(f"{__name__}.{module}"), fn)(name or kind)


__all__ = ["FACTORIES", "build_object"]
