"""Path parametrisation: control poses (position + rotation vector) densified by spline + slerp.

Everything is batched numpy so one cost evaluation costs microseconds, not milliseconds.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from .. import geometry as G

_EPS = 1e-9


def rotvec_to_mat(v: np.ndarray) -> np.ndarray:
    """Batched Rodrigues: (..., 3) rotation vectors to (..., 3, 3) matrices."""
    v = np.asarray(v, dtype=float)
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    small = theta < _EPS
    k = np.where(small, 0.0, v / np.where(small, 1.0, theta))
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    kmat = np.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], axis=-1).reshape(v.shape[:-1] + (3, 3))
    s = np.sin(theta)[..., None]
    c = (1.0 - np.cos(theta))[..., None]
    out = np.eye(3) + s * kmat + c * (kmat @ kmat)
    if np.any(small):  # first order near zero keeps tiny rotations exact enough
        vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
        lin = np.eye(3) + np.stack([zero, -vz, vy, vz, zero, -vx, -vy, vx, zero], axis=-1).reshape(kmat.shape)
        out = np.where(small[..., None], lin, out)
    return out


def mat_to_rotvec(r: np.ndarray) -> np.ndarray:
    """Batched log map (..., 3, 3) -> (..., 3); the quaternion route, stable near 0 and pi."""
    r = np.asarray(r, dtype=float)
    if r.ndim == 2:
        return G.mat_to_axisangle(r)
    flat = r.reshape(-1, 3, 3)
    tr = np.trace(flat, axis1=1, axis2=2)
    vee = np.stack([flat[:, 2, 1] - flat[:, 1, 2], flat[:, 0, 2] - flat[:, 2, 0], flat[:, 1, 0] - flat[:, 0, 1]], axis=1)
    w = np.sqrt(np.clip(1.0 + tr, 0.0, None)) / 2.0  # cos(theta / 2)
    s = np.linalg.norm(vee, axis=1) / 2.0  # sin(theta); unreliable near pi
    near_pi = w < 0.1
    theta = np.arctan2(s, (tr - 1.0) / 2.0)
    scale = np.where(s > 1e-9, theta / np.where(s > 1e-9, s, 1.0), 1.0) / 2.0
    out = vee * scale[:, None]
    for i in np.flatnonzero(near_pi):
        out[i] = G.mat_to_axisangle(flat[i])
    return out.reshape(r.shape[:-2] + (3,))


def geodesic_angles(r: np.ndarray) -> np.ndarray:
    """Angles between consecutive rotations of a (N, 3, 3) stack, (N-1,)."""
    rel = np.einsum("nji,njk->nik", r[:-1], r[1:])
    c = (np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


class Densifier:
    """Dense samples of a path through ``n_knots`` control poses at fixed parameters ``ts``.

    Knots are uniform in the parameter (the control poses start evenly spaced on the
    straight line), so the natural cubic spline is a constant linear map ``B`` from knot
    positions to sample positions: one matrix product per evaluation instead of a spline fit.
    Rotations use piecewise slerp between neighbouring knots: an orientation that holds at
    the knots is not broken by spline overshoot.
    """

    def __init__(self, n_knots: int, ts: np.ndarray, linear_first: bool = False, linear_last: bool = False):
        self.ts = np.asarray(ts, dtype=float)
        knots = np.linspace(0.0, 1.0, n_knots)
        self.seg = np.clip(np.searchsorted(knots, self.ts, side="right") - 1, 0, n_knots - 2)
        self.u = (self.ts - knots[self.seg]) / (knots[self.seg + 1] - knots[self.seg])
        # straight first / last leg (approach, retreat); the spline runs over the knots between
        i0 = 1 if linear_first and n_knots > 2 else 0
        i1 = n_knots - 2 if linear_last and n_knots - 2 > i0 else n_knots - 1
        self.basis = np.zeros((len(self.ts), n_knots))
        inner = (self.seg >= i0) & (self.seg < i1)
        if i1 - i0 == 1:
            rows = np.flatnonzero(inner)
            self.basis[rows, self.seg[rows]] = 1.0 - self.u[rows]
            self.basis[rows, self.seg[rows] + 1] = self.u[rows]
        else:
            spline = CubicSpline(knots[i0 : i1 + 1], np.eye(i1 - i0 + 1), axis=0, bc_type="natural")
            self.basis[inner, i0 : i1 + 1] = spline(self.ts[inner])
        for rows in (np.flatnonzero(~inner),):
            self.basis[rows, self.seg[rows]] = 1.0 - self.u[rows]
            self.basis[rows, self.seg[rows] + 1] = self.u[rows]

    def __call__(self, positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = self.basis @ positions
        rel = np.einsum("nji,njk->nik", rotations[:-1], rotations[1:])  # R_i^T R_{i+1}
        deltas = mat_to_rotvec(rel)
        rots = rotations[self.seg] @ rotvec_to_mat(self.u[:, None] * deltas[self.seg])
        return pos, rots


def densify(
    positions: np.ndarray, rotations: np.ndarray, ts: np.ndarray, linear_ends: tuple[bool, bool] = (False, False)
) -> tuple[np.ndarray, np.ndarray]:
    """One-off densification (see :class:`Densifier`)."""
    return Densifier(len(positions), ts, *linear_ends)(positions, rotations)


def path_length(pos: np.ndarray, rots: np.ndarray) -> tuple[float, float]:
    """(position length in m, rotation length in rad) of a dense path."""
    return float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()), float(geodesic_angles(rots).sum())


def eased_progress(total: float, ease: float) -> np.ndarray:
    """Cumulative progress of each control step along a path ``total`` steps long at full speed.

    Full speed is one unit per step; with ``ease`` > 0 the speed also changes by at most ``ease``
    units per step, starting and ending at rest, so the arm (which lags a moving target by several
    steps' worth) is on the path's last pose when the next segment begins and a held object is not
    jerked at the start. ``ease`` = 0: constant full speed.
    """
    if total <= 0:
        return np.array([0.0])
    if ease <= 0:
        n = max(1, int(np.ceil(total)))
        return np.linspace(0.0, total, n + 1)[1:]
    ease = min(ease, 1.0)
    n = max(1, int(np.ceil(total)))
    while True:  # fewest steps whose trapezoid (up by ease, flat at 1, down by ease) covers the path
        i = np.arange(1, n + 1)
        speed = np.minimum(1.0, ease * np.minimum(i, n + 1 - i))
        if speed.sum() >= total:
            break
        n += 1
    return np.minimum(np.cumsum(speed * (total / speed.sum())), total)  # scaled down: no limit is broken


def resample_control_rate(
    positions: np.ndarray, rotations: np.ndarray, step_pos: float, step_rot: float, fine: int = 400,
    linear_ends: tuple[bool, bool] = (False, False), ease: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Dense poses (N, 4, 4) after the start, the last one the goal, no step over step_pos / step_rot.

    Progress is measured per fine sample as max(dp / step_pos, dθ / step_rot), so each
    control step moves at most one limit's worth in position or rotation; ``ease``: see
    :func:`eased_progress`.
    """
    ts = np.linspace(0.0, 1.0, fine)
    pos, rots = densify(positions, rotations, ts, linear_ends)
    dp = np.linalg.norm(np.diff(pos, axis=0), axis=1) / step_pos
    da = geodesic_angles(rots) / step_rot
    prog = np.concatenate([[0.0], np.cumsum(np.maximum(dp, da))])
    slack = 1.02  # 2 % slack for the piecewise-linear progress estimate
    if ease > 0:
        steps = eased_progress(prog[-1] * slack, ease) / slack
    else:  # the constant-speed profile, computed as before (bit for bit: the golden digests hold)
        n = max(1, int(np.ceil(prog[-1] * slack)))
        steps = np.linspace(0.0, prog[-1], n + 1)[1:]
    t_out = np.interp(steps, prog, ts)
    t_out[-1] = 1.0
    pos_o, rots_o = densify(positions, rotations, t_out, linear_ends)
    return G.make_pose(pos_o, rots_o), t_out
