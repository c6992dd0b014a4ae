"""Scripted Three-Piece Assembly expert: piece_1 into the socket, then piece_2 over its peg."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..sim.interface import Simulator
from ..sim.objects.dims import ASSEMBLY as A
from .expert import Phase
from .pick_place import carry_and_seat, nearest_yaw, pick, yaw_of


def _socket_seat(e: Simulator) -> tuple[np.ndarray, float]:
    """piece_1 centre when seated, with its yaw turned to the nearest socket-aligned one."""
    base = e.object_pose("base")
    yaw = nearest_yaw(yaw_of(e.object_pose("piece_1")[:3, 0]), yaw_of(base[:3, 0]), np.pi / 2)
    return e.site_pos("base", "socket") + [0, 0, A.p1_half[2]], yaw


def _peg_seat(e: Simulator) -> tuple[np.ndarray, float]:
    """piece_2 centre when resting on piece_1 (its square hole fits the round peg at any yaw)."""
    return e.site_pos("piece_1", "peg_base") + [0, 0, A.p2_half_h], yaw_of(e.object_pose("piece_2")[:3, 0])


def three_piece_phases(env: Simulator, rng: np.random.Generator) -> Iterator[Phase]:
    table_z = env.table_height()
    # low carries: a Panda pointing down reaches the table's far edge only near the table
    lift_z = table_z + rng.uniform(0.10, 0.12)
    state: dict = {}
    yield from pick("piece_1", rng, grasp_dz=rng.uniform(0.010, 0.015), state=state)
    yield from carry_and_seat("piece_1", rng, _socket_seat, release_above=rng.uniform(0.010, 0.014), lift_z=lift_z, state=state)
    yield from pick("piece_2", rng, grasp_dz=rng.uniform(0.0, 0.003), state=state)
    release = 2 * A.peg_half - rng.uniform(0.006, 0.010)
    yield from carry_and_seat("piece_2", rng, _peg_seat, release_above=release, lift_z=lift_z + 0.035, state=state)
