"""Scripted NutAssembly expert: the Square expert's pick-and-place, square nut first, then the round nut."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..sim.interface import Simulator
from .expert import Phase
from .square_expert import nut_phases


def nut_assembly_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    """Square nut (its hole fits every quarter turn), then the round nut (fits at any yaw:
    it turns, in 15 degree steps, only to bring its handle back toward the robot)."""
    yield from nut_phases(env, rng, "square_nut", "square_peg", np.pi / 2, last=False, careful=True)
    yield from nut_phases(env, rng, "round_nut", "round_peg", np.pi / 12, careful=True)
