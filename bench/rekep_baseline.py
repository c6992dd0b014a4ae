"""A ReKep-style path solver, the slower reference ``bench/planner.py`` times the planner against.

Following ReKep's design (see shared/notes/rekep.md): control poses as position + Euler
angles normalised to [-1, 1]; dense samples by linear position + slerp every 0.02 m /
0.10 rad; costs 0.5·collision + 4·(path length) + 20·(IK descent iterations / 20 per
control pose) + 200·Σ clip(path cost, 0, ∞); ``scipy.optimize.dual_annealing`` (maxfun
5000) with SLSQP local search. The collision term uses the planner's proxy points and SDF
and its margin, so clearances compare like for like; results are judged by the same
``validate_path``.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from scipy.optimize import dual_annealing
from scipy.spatial.transform import Rotation

from hybridgen import geometry as G
from hybridgen.planning import PandaIK, PathProblem, PlannerConfig, PlanningScene, PlanResult, validate_path
from hybridgen.planning.path import geodesic_angles
from hybridgen.planning.planner import PathConstraint


def dls_ik_iterations(ik: PandaIK, pose: np.ndarray, q0: np.ndarray, max_iter: int = 20) -> int:
    """Damped-least-squares descent steps to reach ``pose`` (max_iter when it does not converge), as ReKep counts."""
    q = q0.copy()
    for it in range(max_iter):
        cur = ik.fk(q)
        err = np.concatenate([pose[:3, 3] - cur[:3, 3], G.mat_to_axisangle(pose[:3, :3] @ cur[:3, :3].T)])
        if np.linalg.norm(err[:3]) < 1e-3 and np.linalg.norm(err[3:]) < 1e-2:
            return it
        jac = np.empty((6, 7))
        for j in range(7):
            dq = q.copy()
            dq[j] += 1e-5
            c2 = ik.fk(dq)
            jac[:3, j] = (c2[:3, 3] - cur[:3, 3]) / 1e-5
            jac[3:, j] = G.mat_to_axisangle(c2[:3, :3] @ cur[:3, :3].T) / 1e-5
        q = np.clip(q + jac.T @ np.linalg.solve(jac @ jac.T + 1e-2 * np.eye(6), err), ik.q_min, ik.q_max)
    return max_iter


MAX_SAMPLES_PER_LEG = 100  # a guard: legs inside the search box need at most ~70 (1.4 m / 0.02 m)


def densify_rekep(kp: np.ndarray, kr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ReKep's dense path: linear position + slerp every 0.02 m / 0.10 rad, capped per leg."""
    ps, rs = [kp[:1]], [kr[:1]]
    for i in range(len(kp) - 1):
        dp = np.linalg.norm(kp[i + 1] - kp[i])
        da = G.rotation_angle(kr[i], kr[i + 1])
        m = min(MAX_SAMPLES_PER_LEG, max(1, int(np.ceil(max(dp / 0.02, da / 0.10)))))
        f = np.arange(1, m + 1) / m
        ps.append(kp[i] + f[:, None] * (kp[i + 1] - kp[i]))
        rs.append(np.stack([G.slerp_rot(kr[i], kr[i + 1], t) for t in f]))
    return np.concatenate(ps), np.concatenate(rs)


class RekepStyleSolver:
    """Dual annealing over normalised (position, Euler) control poses; the same problem, ReKep's recipe."""

    def __init__(self, config: PlannerConfig | None = None, maxfun: int = 5000, n_ctrl: int | None = None):
        self.config = config or PlannerConfig()
        self.maxfun = maxfun
        self.n_ctrl = n_ctrl

    def plan(
        self, start: np.ndarray, goal: np.ndarray, scene: PlanningScene, constraints: Sequence[PathConstraint] = (),
        keypoints: np.ndarray | None = None, held_keypoints: Sequence[int] = (), gripper: float = -1.0, seed: int = 0,
        q_start: np.ndarray | None = None,
    ) -> PlanResult:
        t0 = time.perf_counter()
        cfg = self.config
        ik = PandaIK(scene.base_pose, scene.site_offset) if scene.base_pose is not None else None
        q_ref = scene.q if q_start is None else np.asarray(q_start, dtype=float)
        prob = PathProblem(start, goal, scene, constraints, keypoints, held_keypoints, cfg, ik, q_ref)
        n = self.n_ctrl or prob.n_ctrl
        ends = np.stack([start[:3, 3], goal[:3, 3]])
        lo, hi = ends.min(0) - 0.2, ends.max(0) + 0.2

        def knots(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # SLSQP's local search can step outside the box (and to non-finite values): an
            # unclipped z densified a single path into millions of samples (24 GB, OOM-killed)
            z = np.clip(np.nan_to_num(z.reshape(n, 6), nan=0.0), -1.0, 1.0)
            pos = lo + (z[:, :3] + 1.0) / 2.0 * (hi - lo)
            rot = Rotation.from_euler("xyz", z[:, 3:] * np.pi).as_matrix()
            return prob.with_ends(pos, rot)  # the planner's fixed approach / retreat legs too: the same problem

        def cost(z: np.ndarray) -> float:
            kp, kr = knots(z)
            pos, rots = densify_rekep(kp, kr)
            jc, _ = prob.collision_terms(pos, rots)
            length = np.linalg.norm(np.diff(pos, axis=0), axis=1).sum() + geodesic_angles(rots).sum()
            jp = float(np.clip(prob.constraint_values(pos, rots), 0.0, None).sum())
            jik = 0.0
            if ik is not None:
                q0 = q_ref if q_ref is not None else ik.q_min * 0 + (ik.q_min + ik.q_max) / 2
                jik = sum(dls_ik_iterations(ik, G.make_pose(kp[i], kr[i]), q0) / 20.0 for i in range(1, n + 1))
            return 0.5 * float(jc.sum()) + 4.0 * length + 20.0 * jik + 200.0 * jp

        # initial guess: the straight line, encoded
        z0 = np.zeros((n, 6))
        fr = np.arange(1, n + 1) / (n + 1)
        a = start if prob.lead_in is None else prob.lead_in
        b = goal if prob.lead_out is None else prob.lead_out
        z0[:, :3] = 2.0 * (a[:3, 3] + fr[:, None] * (b[:3, 3] - a[:3, 3]) - lo) / (hi - lo) - 1.0
        z0[:, 3:] = np.stack([Rotation.from_matrix(G.slerp_rot(a[:3, :3], b[:3, :3], f)).as_euler("xyz") / np.pi for f in fr])
        res = dual_annealing(
            cost, bounds=[(-1.0, 1.0)] * (6 * n), x0=np.clip(z0.ravel(), -1, 1), maxfun=self.maxfun, seed=seed,
            minimizer_kwargs={"method": "SLSQP", "options": {"maxiter": 20}},
        )
        kp, kr = knots(res.x)
        prob.ik = PandaIK(scene.base_pose, scene.site_offset) if scene.base_pose is not None else None
        out = validate_path(prob, kp, kr, {"total": float(res.fun)}, cfg, gripper, t0)
        out.solver = "dual_annealing"
        out.n_evals = int(res.nfev)
        return out
