"""Object models by logical name: the generic table env builds a task's scene from these."""

from __future__ import annotations

from typing import Callable

from ...errors import TaskError
from .base import ObjectInfo, ProceduralObject
from .fine import coffee_machine, coffee_pod, needle, tripod

Factory = Callable[[str], ProceduralObject]
FACTORIES: dict[str, Factory] = {
    "needle": needle,
    "tripod": tripod,
    "coffee_machine": coffee_machine,
    "coffee_pod": coffee_pod,
}


def build_object(kind: str, name: str | None = None):
    """A fresh model of object ``kind`` named ``name`` (default: the kind)."""
    try:
        factory = FACTORIES[kind]
    except KeyError:
        raise TaskError(f"no object model {kind!r}; known: {', '.join(sorted(FACTORIES))}") from None
    return factory(name or kind)


__all__ = ["FACTORIES", "ObjectInfo", "ProceduralObject", "build_object"]
