"""Dimensions of the procedural objects (metres), shared by the model builders and the checks.

Pure data: the checks read these to test insertion geometrically, so the success tests
and the collision geometry can never disagree.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NeedleDims:
    """A box handle (grasped) with a thin rod along body +x; the tip is the rod's far end."""

    handle_half: tuple[float, float, float] = (0.035, 0.011, 0.011)
    rod_radius: float = 0.0035
    rod_start: float = 0.035
    rod_end: float = 0.135


@dataclass(frozen=True)
class TripodDims:
    """A vertical ring on three legs; the ring's axis is the tripod body's x axis."""

    ring_height: float = 0.11  # ring centre above the table
    ring_inner: float = 0.017
    ring_tube: float = 0.007  # radial wall thickness
    ring_half_width: float = 0.006  # half extent along the axis
    segments: int = 16
    leg_radius: float = 0.005
    foot_radius: float = 0.065


@dataclass(frozen=True)
class CoffeeDims:
    """Pedestal + cylindrical pod holder; lid hinged about body x at the holder's -y rim.

    Lid angle 0 is closed (covering the holder), positive opens it upward.
    """

    pedestal_half: tuple[float, float, float] = (0.045, 0.045, 0.04)
    floor_thick: float = 0.006
    holder_inner: float = 0.024
    holder_wall: float = 0.005
    holder_depth: float = 0.042
    lid_half: tuple[float, float, float] = (0.034, 0.032, 0.003)
    lid_open: float = 1.45  # radians at reset
    lid_limit: float = 1.65
    housing_half: tuple[float, float, float] = (0.06, 0.03, 0.105)

    @property
    def floor_z(self) -> float:
        """Top of the holder floor above the table."""
        return 2 * self.pedestal_half[2] + self.floor_thick

    @property
    def rim_z(self) -> float:
        return self.floor_z + self.holder_depth

    @property
    def hinge(self) -> tuple[float, float, float]:
        """Hinge axis point in the machine frame (axis along body x)."""
        return (0.0, -(self.holder_inner + self.holder_wall), self.rim_z + 0.004)


@dataclass(frozen=True)
class PodDims:
    radius: float = 0.017
    half_height: float = 0.02


NEEDLE = NeedleDims()
TRIPOD = TripodDims()
COFFEE = CoffeeDims()
POD = PodDims()


@dataclass(frozen=True)
class AssemblyDims:
    """Three-piece assembly: a base with a square socket, a block with a peg, a holed plate.

    piece_1 (square block) drops into the base socket; piece_2 (square plate with a
    square hole) slides over piece_1's round peg.
    """

    base_half: tuple[float, float, float] = (0.06, 0.06, 0.01)
    socket_inner: float = 0.024  # half width of the socket hole
    socket_wall: float = 0.008
    socket_height: float = 0.03
    p1_half: tuple[float, float, float] = (0.02, 0.02, 0.025)
    peg_radius: float = 0.008
    peg_half: float = 0.012
    p2_outer: float = 0.025  # half width
    p2_hole: float = 0.012  # half width of the hole
    p2_half_h: float = 0.01

    @property
    def socket_floor(self) -> float:
        return 2 * self.base_half[2]


ASSEMBLY = AssemblyDims()
