"""Human-like scripted teleoperation: waypoint tracking with varied speed, pauses and noise.

A scripted expert is a generator of *phases*; each phase is a goal pose (or a function of
the live scene returning one), a gripper command and a stopping rule. The tracker moves a
carrot target toward the goal at the demo's own speed, so ten demos differ in timing,
path shape and hesitation the way human ones do, yet every kept demo succeeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from .. import geometry as G
from ..dataset.record import Recorder
from ..execution import execute
from ..sim.interface import Simulator

PoseFn = Callable[[Simulator], np.ndarray]


@dataclass
class Phase:
    """Move toward ``goal`` with the gripper at ``gripper``; done when within tolerance.

    ``hold`` extra steps are taken after arriving (gripper closure, hesitation).
    ``until`` ends the phase early when it returns True (e.g. the nut is low on the peg).
    """

    name: str
    goal: PoseFn
    gripper: float
    pos_tol: float = 0.004
    rot_tol: float = 0.05
    hold: int = 0
    max_steps: int = 120
    until: Callable[[Simulator], bool] | None = None
    speed: float = 1.0  # multiplier of the demo's base speed
    servo: bool = False  # compensate the controller's sag (carrying a load far out)
    noise_scale: float = 1.0  # operators are steadier during fine phases


@dataclass(frozen=True)
class Style:
    """Per-demo operator style, drawn once per demo."""

    speed: float  # metres per step of the carrot at speed 1
    rot_speed: float  # radians per step
    noise: float  # std of action noise on the arm dims
    pause_prob: float  # chance per phase of a hesitation
    pause_len: tuple[int, int]

    @staticmethod
    def sample(rng: np.random.Generator) -> "Style":
        return Style(
            speed=float(rng.uniform(0.010, 0.018)),
            rot_speed=float(rng.uniform(0.06, 0.12)),
            noise=float(rng.uniform(0.01, 0.04)),
            pause_prob=float(rng.uniform(0.1, 0.4)),
            pause_len=(2, 8),
        )


def _step_toward(cur: np.ndarray, goal: np.ndarray, dmax: float, rmax: float) -> np.ndarray:
    """The carrot: at most dmax metres and rmax radians from ``cur`` toward ``goal``."""
    dp = goal[:3, 3] - cur[:3, 3]
    n = np.linalg.norm(dp)
    pos = goal[:3, 3] if n <= dmax else cur[:3, 3] + dp * (dmax / n)
    ang = G.rotation_angle(cur[:3, :3], goal[:3, :3])
    rot = goal[:3, :3] if ang <= rmax else G.slerp_rot(cur[:3, :3], goal[:3, :3], rmax / ang)
    return G.make_pose(pos, rot)


def run_phases(env: Simulator, phases: Iterator[Phase], style: Style, rng: np.random.Generator, rec: Recorder) -> bool:
    """Execute phases, each step recorded by ``rec``. Returns success seen."""
    carrot = env.eef_pose()
    servo = _Servo()
    success, grip = False, -1.0
    for phase in phases:
        steps = 0
        held = 0
        if rng.random() < style.pause_prob:
            for _ in range(int(rng.integers(*style.pause_len))):  # a hesitation: hold still, hand as it was
                cmd = servo.command(env.eef_pose(), carrot) if phase.servo else carrot
                success |= _act(env, cmd, grip, style.noise * phase.noise_scale, rng, rec)
        while steps < phase.max_steps:
            goal = phase.goal(env)
            carrot = _step_toward(carrot, goal, style.speed * phase.speed, style.rot_speed * phase.speed)
            cmd = servo.command(env.eef_pose(), carrot) if phase.servo else carrot
            success |= _act(env, cmd, phase.gripper, style.noise * phase.noise_scale, rng, rec)
            steps += 1
            if phase.until is not None and phase.until(env):
                break
            eef = env.eef_pose()
            arrived = (
                np.linalg.norm(eef[:3, 3] - goal[:3, 3]) < phase.pos_tol
                and G.rotation_angle(eef[:3, :3], goal[:3, :3]) < phase.rot_tol
            )
            if arrived:
                held += 1
                if held > phase.hold:
                    break
        grip = phase.gripper
    return success


class _Servo:
    """What a teleoperator does without thinking: push past the target to beat the OSC's sag.

    The OSC has no integral term, so under load (a held nut at full reach) it settles
    centimetres short; a proportional gain plus a slow integral on the position error
    removes that steady-state error.
    """

    def __init__(self, gain: float = 2.0, ki: float = 0.15, i_max: float = 0.03):
        self.gain, self.ki, self.i_max = gain, ki, i_max
        self.integral = np.zeros(3)

    def command(self, eef: np.ndarray, carrot: np.ndarray) -> np.ndarray:
        err = carrot[:3, 3] - eef[:3, 3]
        if np.linalg.norm(err) < 0.03:
            self.integral = np.clip(self.integral + self.ki * err, -self.i_max, self.i_max)
        else:
            self.integral *= 0.5
        pos = eef[:3, 3] + self.gain * err + self.integral
        return G.make_pose(pos, carrot[:3, :3])


def _act(env: Simulator, carrot: np.ndarray, gripper: float, noise: float, rng: np.random.Generator, rec: Recorder) -> bool:
    """One operator step toward ``carrot``: the action with hand noise, executed and recorded."""
    action = env.target_to_action(carrot, gripper)
    action[:6] = np.clip(action[:6] + rng.normal(0.0, noise, 6), -1.0, 1.0)
    return execute(env, rec, action)
