"""Task variants as data: objects, placement ranges, subtasks and the success test.

A variant is a value, not a subclass: the simulator layer reads these fields to build and
randomise the scene, and the generator reads the subtask list. Checks (success, term
signals) are named here and implemented in ``hybridgen.sim.checks``, the only layer that
touches robosuite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import TaskError


@dataclass(frozen=True)
class Placement:
    """Uniform placement range relative to the table centre (metres, radians about z).

    With ``relative_to="object:site"`` the range is in that site's frame instead and the
    object rests on the site (e.g. a pod on a drawer's floor); the site should belong to a
    fixture, whose pose is set before movable objects are placed.
    """

    x: tuple[float, float]
    y: tuple[float, float]
    rot: tuple[float, float] = (0.0, 0.0)
    relative_to: str | None = None

    def sample(self, rng: np.random.Generator) -> tuple[float, float, float]:
        return (
            float(rng.uniform(*self.x)),
            float(rng.uniform(*self.y)),
            float(rng.uniform(*self.rot)),
        )

    @property
    def fixed(self) -> bool:
        return self.x[0] == self.x[1] and self.y[0] == self.y[1] and self.rot[0] == self.rot[1]


@dataclass(frozen=True)
class Subtask:
    """One object-centric subtask: its poses are expressed relative to ``object_ref``.

    ``term_signal`` names the signal whose 0->1 change ends the subtask (None: the last
    subtask, which ends with the demo). ``term_offset_range`` is MimicGen's random shift of
    the boundary, redrawn every attempt.
    """

    object_ref: str
    term_signal: str | None
    term_offset_range: tuple[int, int] = (0, 0)
    description: str = ""
    held: str | None = None  # object carried in this subtask, where TaskSpec.grasped cannot say (shared refs)


@dataclass(frozen=True)
class TaskSpec:
    """Everything that defines one task variant."""

    name: str
    family: str
    description: str
    env_name: str
    objects: dict[str, str]  # logical name -> MuJoCo body name
    movable: dict[str, Placement]  # free-joint objects placed at reset
    fixtures: dict[str, Placement]  # bodies moved in the model at reset (pose lives in model XML)
    subtasks: tuple[Subtask, ...]
    success: str  # name of a check in hybridgen.sim.checks
    signals: dict[str, str] = field(default_factory=dict)  # signal -> check name
    grasped: dict[str, str] = field(default_factory=dict)  # subtask object_ref -> object held during it
    min_separation: float = 0.0  # minimum xy distance between movable objects and fixtures (m)
    horizon: int = 600
    env_kwargs: dict = field(default_factory=dict)
    models: dict[str, str] = field(default_factory=dict)  # logical name -> object model, where they differ
    removed: tuple[str, ...] = ()  # MuJoCo bodies of the base env moved out of the scene (MimicGen's Square D1/D2: the round peg)
    # object -> n: it fits the same turned by any multiple of 360/n deg about its own z axis (the square
    # peg: 4), so a segment relative to it may be carried in any of those n frames (``--symmetry``)
    symmetry: dict[str, int] = field(default_factory=dict)
    # MimicGen's source selection for the task (its generate_core_configs.py; the first subtask's decides,
    # as it picks one source per episode): nearest_neighbor_object for Square, Nut Assembly, Stack, random elsewhere
    mimicgen_selection: str = "random"

    def __post_init__(self) -> None:
        for name, n in self.symmetry.items():
            if name not in self.objects or not isinstance(n, int) or n < 1:
                raise TaskError(f"task {self.name}: symmetry[{name!r}] = {n!r}: expected an object of the task "
                                 f"({', '.join(self.objects)}) and an integer n >= 1")

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self.objects)

    def held_in(self, k: int) -> str | None:
        """The object carried during subtask ``k`` (None: nothing)."""
        sub = self.subtasks[k]
        return sub.held or self.grasped.get(sub.object_ref)

    def summary(self) -> str:
        """Human-readable one-block description (used by ``hybridgen tasks``)."""
        lines = [f"{self.name}  ({self.env_name})  {self.description}"]
        for name, body in self.objects.items():
            place = self.movable.get(name) or self.fixtures.get(name)
            kind = "movable" if name in self.movable else "fixture"
            if place is None:
                rng = "fixed (model default)"
            else:
                rng = f"x {_fmt(place.x)}  y {_fmt(place.y)}  rot {_fmt(place.rot)}"
                if place.relative_to:
                    rng += f"  in {place.relative_to}"
                if place.fixed:
                    rng = "fixed " + rng
            lines.append(f"    {name:<14} body {body:<16} {kind:<8} {rng}")
        subs = " -> ".join(f"{s.object_ref}:{s.term_signal or 'end'}" for s in self.subtasks)
        if self.removed:
            lines.append(f"    removed from the scene: {', '.join(self.removed)}")
        if self.symmetry:
            lines.append("    symmetric about z: " + ", ".join(f"{k} {n}-fold" for k, n in self.symmetry.items()))
        lines.append(f"    subtasks: {subs}")
        lines.append(f"    success: {self.success}")
        return "\n".join(lines)


def _fmt(r: tuple[float, float]) -> str:
    return f"[{r[0]:+.3f}, {r[1]:+.3f}]"
