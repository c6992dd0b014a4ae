"""Dimensions of the procedural objects (metres), shared by the model builders and the checks.

Pure data: the checks read these to test insertion geometrically, so the success tests
and the collision geometry can never disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    lid_open: float = 2.0 * np.pi / 3.0  # radians at reset: MimicGen's Coffee (leaning back, clear of the hand)
    lid_limit: float = 2.2
    housing_half: tuple[float, float, float] = (0.06, 0.03, 0.105)
    housing_gap: float = 0.075  # hinge to the housing's front: room behind the lid open at lid_open for a finger
    # optional drip plate in front of the pedestal (CoffeePreparation's mug area)
    mug_plate_half: tuple[float, float, float] = (0.05, 0.06, 0.003)
    mug_area_y: float = 0.11  # plate centre: a mug's handle clears the pedestal at any yaw
    holder_y: float = 0.106  # holder centre in the machine frame: MimicGen's origin is its bounding-box centre

    @property
    def floor_z(self) -> float:
        """Top of the holder floor above the table."""
        return 2 * self.pedestal_half[2] + self.floor_thick

    @property
    def rim_z(self) -> float:
        return self.floor_z + self.holder_depth

    @property
    def mug_area_z(self) -> float:
        """Top of the drip plate above the table (where a placed mug's bottom rests)."""
        return 2 * self.mug_plate_half[2]

    @property
    def hinge(self) -> tuple[float, float, float]:
        """Hinge axis point in the machine frame (axis along body x)."""
        return (0.0, self.holder_y - (self.holder_inner + self.holder_wall), self.rim_z + 0.004)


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


@dataclass(frozen=True)
class CabinetDims:
    """A box cabinet (walls, top, back, bottom) with one drawer sliding out of its front.

    Cabinet frame: origin on the table at the body centre, the drawer front faces -y and
    the slide opens along -y (joint value = metres open, 0 closed). The handle is a bar
    along x standing off the top of the front panel: closed fingers pointing down fit
    between bar and panel (hook and pull) or in front of it (push), with the hand above
    the cabinet top. Tray walls are low so the Panda's wide hand clears them when placing.
    """

    half: tuple[float, float, float] = (0.12, 0.10, 0.06)  # outer half sizes (x, y, z)
    wall: float = 0.01
    slide_range: float = 0.2
    slide_damping: float = 15.0
    slide_friction: float = 0.8  # frictionloss (N): the drawer stays where it is left
    clearance: float = 0.004  # gap between drawer and cabinet walls
    tray_wall: float = 0.006
    tray_floor_z: float = 0.014  # underside of the tray floor above the table
    tray_floor: float = 0.008
    tray_wall_h: float = 0.05  # tray walls above the floor top
    panel: float = 0.012  # front panel thickness
    handle_standoff: float = 0.05  # panel face to bar axis
    handle_radius: float = 0.007
    handle_half_len: float = 0.06
    handle_z: float = 0.105  # bar height above the table

    @property
    def tray_half(self) -> tuple[float, float]:
        """Outer half sizes (x, y) of the tray box behind the front panel."""
        return (self.half[0] - self.wall - self.clearance, self.half[1] - self.wall / 2 - self.clearance / 2)

    @property
    def tray_centre_y(self) -> float:
        """Tray centre (closed) in the cabinet frame: flush with the front, short of the back wall."""
        return -self.half[1] + self.tray_half[1]

    @property
    def floor_top(self) -> float:
        return self.tray_floor_z + self.tray_floor

    @property
    def top_underside(self) -> float:
        return 2 * self.half[2] - self.wall

    @property
    def interior_half(self) -> tuple[float, float, float]:
        """Half sizes of the drawer's inside: within the tray walls, from its floor up to the cabinet top."""
        tx, ty = self.tray_half
        return (tx - self.tray_wall, ty - self.tray_wall, (self.top_underside - self.floor_top) / 2)


CABINET = CabinetDims()


@dataclass(frozen=True)
class MugDims:
    """Open cup (ring of wall boxes on a disc bottom) with a C handle along body +x.

    The body origin is the centre of the bottom face, so the mug rests at z = 0; its
    outer diameter leaves the Panda's open fingers about 1 cm each side for a body grasp.
    """

    outer: float = 0.028  # outer radius of the wall
    wall: float = 0.005
    height: float = 0.07
    bottom: float = 0.006  # bottom disc thickness
    segments: int = 16
    handle_radius: float = 0.0045  # capsule radius of the handle
    handle_reach: float = 0.024  # how far the handle's outer bar stands off the wall
    handle_low: float = 0.018  # handle attachment heights on the wall
    handle_high: float = 0.056

    @property
    def inner(self) -> float:
        return self.outer - self.wall


MUG = MugDims()


@dataclass(frozen=True)
class HammerDims:
    """robosuite's HammerObject at fixed size, laid flat: handle along body +x (head at +x end).

    The body origin is the handle centre; the head (half size ``head_half``) is what rests on
    the table, so the handle floats ``head_half - handle_half`` above it.
    """

    handle_half: float = 0.011  # half thickness of the square handle
    handle_length: float = 0.065
    head_half: float = 0.013
    handle_density: float = 150.0
    handle_friction: float = 2.0

    @property
    def head_x(self) -> float:
        """Head centre along body x."""
        return self.handle_length / 2 + self.head_half


HAMMER = HammerDims()
