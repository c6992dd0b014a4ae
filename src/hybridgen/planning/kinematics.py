"""Analytic Panda IK (frankik, He & Liu 2021) in robosuite's frames, plus the J_ik cost.

frankik's ``fk(q)`` is a flange-side frame F (0.2104 m beyond link7 along its z) and its
``ik(X)`` solves fk(q) = X @ H with H the Franka hand offset; robosuite's grip site is
F @ S with S constant. Both offsets are measured from the MuJoCo model by
:meth:`PandaIK.from_mujoco` (and checked by FK against MuJoCo in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import geometry as G
from ..errors import PlanningError, require_package

# frankik's ik() input frame X relates to its fk() frame F by F = X @ _HAND (exact -45 deg, 0.1034 m)
_C = float(np.cos(np.pi / 4))
_HAND = np.array([[_C, _C, 0.0, 0.0], [-_C, _C, 0.0, 0.0], [0.0, 0.0, 1.0, 0.1034], [0.0, 0.0, 0.0, 1.0]])
_HAND_INV = G.pose_inv(_HAND)
# robosuite 1.5.2 Panda: grip site = F @ _SITE_DEFAULT (measured; from_mujoco re-measures it)
_SITE_DEFAULT = G.make_pose(np.array([0.0, 0.0, -0.0069]), G.rot_z(-np.pi / 2))
SHOULDER_Z = 0.333  # joint-2 axis height above the base
REACH_LINK7 = 0.807  # max |link7 origin - shoulder| over the joint box (sampled)
LINK7_TO_F = 0.2104
Q_HOME = np.array([0.0, 0.196, 0.0, -2.617, 0.0, 2.94, np.pi / 4])  # robosuite Panda init_qpos


def _frankik():
    return require_package("frankik", "planning")


@dataclass(frozen=True)
class IKResult:
    """Joint path of a pose sequence: q (N, 7) (NaN rows where infeasible) and per-pose costs."""

    q: np.ndarray
    feasible: np.ndarray  # (N,) bool
    cost: np.ndarray  # (N,) J_ik contribution per pose


class PandaIK:
    """World-frame IK for robosuite's Panda grip site: base pose and site offset are explicit."""

    def __init__(self, base_pose: np.ndarray | None = None, site_offset: np.ndarray | None = None):
        fk_mod = _frankik()
        self._fk, self._ik, self._ik_sample = fk_mod.fk, fk_mod.ik, fk_mod.ik_sample_q7
        self._ik_full = fk_mod.ik_full
        self.q_min = np.asarray(fk_mod.q_min_panda, dtype=float)
        self.q_max = np.asarray(fk_mod.q_max_panda, dtype=float)
        self.base = np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float)
        self.base_inv = G.pose_inv(self.base)
        self.site = _SITE_DEFAULT if site_offset is None else np.asarray(site_offset, dtype=float)
        self.site_inv = G.pose_inv(self.site)

    @classmethod
    def from_mujoco(
        cls, model, data, base_body: str = "robot0_base", site: str = "gripper0_right_grip_site",
        joint_prefix: str = "robot0_joint",
    ) -> "PandaIK":
        """Read the base pose and measure the F -> grip-site offset by FK at the current joints."""
        import mujoco

        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base_body)
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if bid < 0 or sid < 0:
            raise PlanningError(f"body {base_body!r} or site {site!r} not in the MuJoCo model")
        base = G.make_pose(data.xpos[bid], data.xmat[bid].reshape(3, 3))
        q = joint_positions(model, data, joint_prefix)
        ik = cls(base)
        site_pose = G.make_pose(data.site_xpos[sid], data.site_xmat[sid].reshape(3, 3))
        offset = G.pose_inv(ik._fk(q)) @ ik.base_inv @ site_pose
        u, _, vt = np.linalg.svd(offset[:3, :3])  # re-orthonormalise float32-ish model noise
        offset[:3, :3] = u @ vt
        return cls(base, offset)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """World pose of the grip site at joints q."""
        return self.base @ self._fk(np.asarray(q, dtype=float)) @ self.site

    def _ik_input(self, pose: np.ndarray) -> np.ndarray:
        return self.base_inv @ pose @ self.site_inv @ _HAND_INV

    def solve(
        self, pose: np.ndarray, q_ref: np.ndarray | None = None, samples: int = 16, interval_deg: float = 90.0,
        dense_deg: float | None = None,
    ) -> np.ndarray | None:
        """Joints for a world grip-site pose, nearest q_ref (q7 kept, else sampled, else the dense
        scan when ``dense_deg`` is given); None if none."""
        q_ref = Q_HOME if q_ref is None else np.asarray(q_ref, dtype=float)
        x = np.ascontiguousarray(self._ik_input(pose))
        return self._solve_local(x, x @ _HAND, q_ref, samples, interval_deg, dense_deg)

    def _solve_local(
        self, x: np.ndarray, target_f: np.ndarray, q_ref: np.ndarray, samples: int, interval_deg: float,
        dense_deg: float | None = None,
    ) -> np.ndarray | None:
        q = self._ik(x, q_ref, float(q_ref[6]))
        if self._ok(q, target_f):
            return q
        best = self._nearest(self._ik_sample(x, q_ref, False, samples, interval_deg, False), target_f, q_ref)
        if best is None and dense_deg:
            best = self._dense(x, target_f, q_ref, dense_deg)
        return best

    def _nearest(self, candidates, target_f: np.ndarray, q_ref: np.ndarray) -> np.ndarray | None:  # noqa: ANN001
        best, best_d = None, np.inf
        for q in candidates:
            if self._ok(q, target_f):
                d = float(np.dot(q - q_ref, q - q_ref))
                if d < best_d:
                    best, best_d = q, d
        return best

    def _dense(self, x: np.ndarray, target_f: np.ndarray, q_ref: np.ndarray, step_deg: float) -> np.ndarray | None:
        """Every IK branch on a q7 grid over joint 7's whole range, nearest q_ref.

        Near full stretch (the far peg, a commanded target ahead of the hand) the q7 values
        that keep joints 2 and 4 in range form a window a few degrees wide, which the
        local solve and 16-36 random q7 samples miss: a robot pose reached in a source
        demo failed that way 9 times in 245; a 1 deg grid found all 9 (~14 ms a scan).
        """
        grid = np.arange(self.q_min[6], self.q_max[6], np.radians(step_deg))
        return self._nearest((q for q7 in grid for q in self._ik_full(x, q_ref, float(q7))), target_f, q_ref)

    def reachable_toward(
        self, pose: np.ndarray, anchor: np.ndarray, q_ref: np.ndarray, dense_deg: float = 1.0, iters: int = 8,
    ) -> tuple[np.ndarray, float]:
        """``pose`` if IK reaches it, else the reachable pose nearest it on the way from ``anchor``
        (position lerp + rotation slerp, bisected): (pose, fraction of the way kept).

        OSC targets are not robot poses: a scripted or human demo commands a delta up to 5 cm
        and 30 deg ahead of the hand and lets the controller saturate, so a transformed target
        can lie outside the arm's workspace although the arm got as close as it could.
        ``anchor`` must be reachable; its fraction is 0.
        """
        if self.solve(pose, q_ref, samples=36, interval_deg=360.0, dense_deg=dense_deg) is not None:
            return np.asarray(pose, dtype=float), 1.0
        lo, hi = 0.0, 1.0
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            if self.solve(_blend(anchor, pose, mid), q_ref, samples=36, interval_deg=360.0, dense_deg=dense_deg) is None:
                hi = mid
            else:
                lo = mid
        return _blend(anchor, pose, lo), lo

    def _ok(self, q: np.ndarray, target_f: np.ndarray) -> bool:
        """Within limits (NaN, frankik's 'no solution', fails the comparison) and FK-exact:
        frankik rarely returns a wrong pose near singularities."""
        if not bool(np.all((q >= self.q_min) & (q <= self.q_max))):
            return False
        return bool(np.abs(self._fk(q) - target_f).max() < 1e-4)

    def reach_excess(self, pose: np.ndarray) -> float:
        """How far (m) link7's origin would be beyond the arm's reach sphere: a smooth infeasibility proxy."""
        f = self.base_inv @ pose @ self.site_inv
        p7 = f[:3, 3] - LINK7_TO_F * f[:3, 2]
        return max(0.0, float(np.linalg.norm(p7 - np.array([0.0, 0.0, SHOULDER_Z]))) - REACH_LINK7)

    def margin_cost(self, q: np.ndarray, margin: float) -> float:
        """Σ_j max(0, 1 - d_j / margin): grows as a joint nears its limit (0 when all are clear)."""
        d = np.minimum(q - self.q_min, self.q_max - q)
        if d.min() >= margin:
            return 0.0
        return float(np.sum(np.clip(1.0 - d / margin, 0.0, None)))

    def track(
        self, poses: np.ndarray, q_start: np.ndarray | None, margin: float = 0.05, samples: int = 16,
        interval_deg: float = 90.0, dense_deg: float | None = None,
    ) -> IKResult:
        """IK along a pose sequence, each solve seeded by the previous one (same branch, q7 kept).

        Per-pose cost: joint-limit margin term when solvable; 1 + reach excess / 0.05 m when not,
        so an unreachable pose still gives the optimiser a slope back towards the workspace.
        """
        n = len(poses)
        qs = np.full((n, 7), np.nan)
        feas = np.zeros(n, dtype=bool)
        cost = np.zeros(n)
        targets = self.base_inv @ np.asarray(poses, dtype=float) @ self.site_inv  # frankik fk frames
        xs = np.ascontiguousarray(targets @ _HAND_INV)  # frankik ik inputs
        q_prev = Q_HOME if q_start is None else np.asarray(q_start, dtype=float)
        for i in range(n):
            q = self._solve_local(xs[i], targets[i], q_prev, samples, interval_deg, dense_deg)
            if q is None:
                cost[i] = 1.0 + self.reach_excess(poses[i]) / 0.05
                continue
            qs[i], feas[i] = q, True
            cost[i] = self.margin_cost(q, margin)
            q_prev = q
        return IKResult(qs, feas, cost)


def _blend(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Pose a fraction ``t`` of the way from ``a`` to ``b`` (lerp + slerp)."""
    return G.make_pose((1.0 - t) * a[:3, 3] + t * b[:3, 3], G.slerp_rot(a[:3, :3], b[:3, :3], t))


def joint_positions(model, data, joint_prefix: str = "robot0_joint") -> np.ndarray:
    """The 7 arm joint positions read from MuJoCo by joint name."""
    import mujoco

    adr = []
    for i in range(1, 8):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{joint_prefix}{i}")
        if jid < 0:
            raise PlanningError(f"joint {joint_prefix}{i} not in the MuJoCo model")
        adr.append(model.jnt_qposadr[jid])
    return np.array(data.qpos[adr], dtype=float)
