"""Constrained path planner for replannable segments (paper Eq. 1).

min over a few control poses of  λp·J_p + λc·J_c + λl·J_l + λik·J_ik,  with the stage's path
constraints as inequality constraints (SLSQP) at every dense sample. The straight line is
tried first: it is the global minimum of J_l, so when J_p = J_c = J_ik = 0 there it is optimal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from .. import geometry as G
from ..errors import PlanningError
from .collision import AnalyticSDF, MujocoDistance, VoxelSDF
from .config import PlannerConfig
from .kinematics import PandaIK
from .path import Densifier, geodesic_angles, resample_control_rate, rotvec_to_mat
from .scene import PlanningScene

PathConstraint = Callable[[np.ndarray, np.ndarray], float]
TERMS = ("J_p", "J_c", "J_l", "J_ik")


@dataclass
class PlanResult:
    """Outcome of one segment: control-rate targets plus the numbers needed to judge them."""

    success: bool
    reason: str
    poses: np.ndarray  # (N, 4, 4) targets after the start; the last one is the goal
    gripper: np.ndarray  # (N,) gripper action per target
    joints: np.ndarray | None  # (N, 7) IK solutions along the targets (NaN where none)
    costs: dict[str, float]  # J_p, J_c, J_l, J_ik (unweighted) and total (weighted), at the optimiser's samples
    min_clearance: float  # m, analytic SDF on a 5 mm proxy over every target incl. the endpoints
    min_clearance_interior: float  # m, away from start / goal by config.endpoint_radius
    max_constraint_cost: float  # max path-constraint cost over the targets (<= tol: satisfied)
    ik_feasible: bool | None  # every target has an IK solution (None: no robot in the scene)
    ik_feasible_fraction: float
    goal_error: tuple[float, float]  # (m, rad) of the last target from the goal
    solve_time_s: float
    n_evals: int
    n_starts: int
    solver: str
    straight_line: bool  # the straight line was already optimal
    info: dict = field(default_factory=dict)


class PathProblem:
    """Decision variables -> dense path -> cost terms, with an evaluation cache shared by fun and jac.

    Public so that another solver (the benchmark's ReKep-style baseline) optimises and is
    judged on exactly the problem the planner solves.
    """

    def __init__(
        self, start: np.ndarray, goal: np.ndarray, scene: PlanningScene, constraints: Sequence[PathConstraint],
        keypoints: np.ndarray | None, held: Sequence[int], cfg: PlannerConfig, ik: PandaIK | None,
        q_start: np.ndarray | None,
    ):
        self.start, self.goal, self.cfg, self.ik, self.q_start = start, goal, cfg, ik, q_start
        self.constraints = list(constraints)
        self.keypoints = np.zeros((0, 3)) if keypoints is None else np.asarray(keypoints, dtype=float)
        self.held = np.asarray(list(held), dtype=int)
        if len(self.held) and (self.held.min() < 0 or self.held.max() >= len(self.keypoints)):
            raise PlanningError(f"held keypoint indices {self.held.tolist()} out of range for {len(self.keypoints)} keypoints")
        self.held_local = (self.keypoints[self.held] - start[:3, 3]) @ start[:3, :3]  # in the start EE frame
        self.proxy = scene.proxy_points(cfg.proxy_spacing)
        self.scene = scene
        self.fine_sdf: AnalyticSDF | None = None
        self.sdf = self._make_sdf(scene)
        self.lead_in, self.lead_out = self._legs()
        a = start if self.lead_in is None else self.lead_in
        b = goal if self.lead_out is None else self.lead_out
        self.linear_ends = (self.lead_in is not None, self.lead_out is not None)
        dist = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
        ang = G.rotation_angle(a[:3, :3], b[:3, :3])
        self.n_ctrl = cfg.num_control_poses or int(np.clip(round(dist / cfg.control_spacing), 1, 3))
        self.fracs = np.arange(1, self.n_ctrl + 1) / (self.n_ctrl + 1)
        self.base_pos = a[:3, 3] + self.fracs[:, None] * (b[:3, 3] - a[:3, 3])
        delta = G.mat_to_axisangle(b[:3, :3] @ a[:3, :3].T)
        self.base_rot = rotvec_to_mat(self.fracs[:, None] * delta) @ a[:3, :3]
        dist += cfg.approach_offset * sum(self.linear_ends)
        n = int(np.ceil(max(dist / cfg.opt_step_pos, ang / cfg.opt_step_rot))) + 1
        self.ts = np.linspace(0.0, 1.0, int(np.clip(n, cfg.min_opt_samples, cfg.max_opt_samples)))
        self.densify = Densifier(self.n_ctrl + 2 + sum(self.linear_ends), self.ts, *self.linear_ends)
        idx = np.arange(0, len(self.ts), max(1, cfg.ik_stride))
        self.ik_idx = np.unique(np.append(idx, len(self.ts) - 1))
        self.interior = np.ones(len(self.ts), dtype=bool)
        self.interior[[0, -1]] = False
        self.n_evals = 0
        self._cache: dict[bytes, dict] = {}

    def _legs(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Straight retreat from a tight start / approach to a tight goal along the tool z axis.

        An end is tight when its clearance is under ``collision_margin`` (fingers around a
        handle, a nut resting on the table or just over a peg); such an end is reached or
        left through a narrow corridor along the gripper's approach axis, which a smooth
        curve through a few control poses rarely threads. The leg (``approach_offset`` long,
        the end's orientation) is kept when its far end is clearer than the end itself, is
        reachable by IK, and the leg's clearance outside ``endpoint_radius`` is no worse than
        the end's own (or ``min_clearance``) by more than ``leg_slack``: the corridor a
        demonstrated grasp or placement pose comes with. The leg then counts as part of that
        end when the path is judged (its clearance is reported as ``info["leg_clearance"]``).
        """
        cfg = self.cfg
        if cfg.approach_offset <= 0:
            return None, None
        if self.fine_sdf is None:
            self.fine_sdf = AnalyticSDF(self.scene.model, self.scene.data, self.region_obstacles)
        steps = np.linspace(0.0, 1.0, max(2, int(np.ceil(cfg.approach_offset / 0.005)) + 1))
        out = []
        for end in (self.start, self.goal):
            c0 = float(fine_clearance(self.scene, end[None], cfg.proxy_spacing, self.fine_sdf)[0])
            if c0 >= cfg.collision_margin:  # not tight: no leg
                out.append(None)
                continue
            leg = np.repeat(end[None], len(steps), axis=0)
            leg[:, :3, 3] = end[:3, 3] - steps[:, None] * cfg.approach_offset * end[:3, 2]
            clear = fine_clearance(self.scene, leg, cfg.validate_spacing, self.fine_sdf)
            away = steps * cfg.approach_offset > cfg.endpoint_radius
            ok = clear[-1] > clear[0] and clear[away].min() >= min(c0, cfg.min_clearance) - cfg.leg_slack
            if ok and self.ik is not None:
                ok = self.ik.solve(leg[-1], self.q_start, samples=36, interval_deg=360.0) is not None
            out.append(leg[-1] if ok else None)
        return out[0], out[1]

    def _make_sdf(self, scene: PlanningScene):
        """Build the collision backend once per segment over the region start/goal + padding.

        Obstacles whose bounding sphere misses that region are dropped (the Square task parks
        the unused round nut 10 m away); planes are always kept.
        """
        cfg = self.cfg
        reach = float(np.linalg.norm(self.proxy, axis=1).max()) + cfg.voxel_padding
        ends = np.stack([self.start[:3, 3], self.goal[:3, 3]])
        lo, hi = ends.min(0) - reach, ends.max(0) + reach
        obs = scene.obstacle_geoms
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - scene.data.geom_xpos[obs], scene.data.geom_xpos[obs] - hi)), axis=1)
        keep = (gap <= scene.model.geom_rbound[obs]) | (scene.model.geom_type[obs] == 0)
        obs = obs[keep]
        self.region_obstacles = obs
        if cfg.sdf_backend == "mujoco":
            return MujocoDistance(scene.model, scene.data, scene.moving_geoms, obs, scene.ee_pose)
        analytic = AnalyticSDF(scene.model, scene.data, obs)
        if cfg.sdf_backend == "analytic":
            return analytic
        return VoxelSDF(analytic, lo, hi, cfg.voxel_size)

    @property
    def dim(self) -> int:
        return 6 * self.n_ctrl

    def control_poses(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knot positions / rotations: start, [lead-in], the control poses (offsets from the straight line), [lead-out], goal."""
        x = x.reshape(self.n_ctrl, 6)
        pos = self.base_pos + self.cfg.pos_scale * x[:, :3]
        rot = rotvec_to_mat(self.cfg.rot_scale * x[:, 3:]) @ self.base_rot
        return self.with_ends(pos, rot)

    def with_ends(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inner control poses (n, 3) / (n, 3, 3) -> all knots, with the fixed legs where there are any."""
        first = [self.start] + ([self.lead_in] if self.lead_in is not None else [])
        last = ([self.lead_out] if self.lead_out is not None else []) + [self.goal]
        return (
            np.concatenate([np.stack([p[:3, 3] for p in first]), pos, np.stack([p[:3, 3] for p in last])]),
            np.concatenate([np.stack([p[:3, :3] for p in first]), rot, np.stack([p[:3, :3] for p in last])]),
        )

    def constraint_values(self, pos: np.ndarray, rots: np.ndarray) -> np.ndarray:
        """(N, C) path-constraint costs with held keypoints moved rigidly with the end-effector."""
        if not self.constraints:
            return np.zeros((len(pos), 0))
        kp = np.repeat(self.keypoints[None], len(pos), axis=0)
        if len(self.held):
            kp[:, self.held] = np.einsum("nij,kj->nki", rots, self.held_local) + pos[:, None, :]
        return np.stack([self._column(f, pos, kp) for f in self.constraints], axis=1)

    @staticmethod
    def _column(f: PathConstraint, pos: np.ndarray, kp: np.ndarray) -> np.ndarray:
        """One constraint over every sample: batched where the constraint can (a sandboxed program
        answers a whole path in one round trip), else one call per sample."""
        batch = getattr(f, "evaluate", None)
        if batch is not None:
            return np.asarray(batch(pos, kp), dtype=float).reshape(len(pos))
        return np.array([float(f(pos[i], kp[i])) for i in range(len(pos))])

    def collision_terms(self, pos: np.ndarray, rots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample J_c contribution Σ_points max(0, margin - sdf) and per-sample min signed distance."""
        margin = self.cfg.collision_margin
        if isinstance(self.sdf, MujocoDistance):
            d = self.sdf.clearance(G.make_pose(pos, rots), distmax=max(0.2, 2 * margin))
            return np.maximum(0.0, margin - d), d
        pts = np.matmul(self.proxy, rots.transpose(0, 2, 1)) + pos[:, None, :]
        d = self.sdf(pts)
        return np.maximum(0.0, margin - d).sum(axis=1), d.min(axis=1)

    def evaluate(self, x: np.ndarray) -> dict:
        """All terms at x (cached): the optimiser asks for fun, constraints and jac at the same points."""
        key = x.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.n_evals += 1
        kp, kr = self.control_poses(x)
        pos, rots = self.densify(kp, kr)
        cvals = self.constraint_values(pos, rots)
        jc, dmin = self.collision_terms(pos, rots)
        jl = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum() + geodesic_angles(rots).sum())
        if self.ik is not None:
            ikr = self.ik.track(
                G.make_pose(pos[self.ik_idx], rots[self.ik_idx]), self.q_start, self.cfg.ik_joint_margin, self.cfg.ik_q7_samples,
                self.cfg.ik_q7_interval_deg,
            )
            jik, feas = float(ikr.cost.sum()), ikr.feasible
        else:
            jik, feas = 0.0, np.ones(len(self.ik_idx), dtype=bool)
        terms = {
            "J_p": float(np.clip(cvals, 0.0, None).sum()),
            "J_c": float(jc.sum()),
            "J_l": jl,
            "J_ik": jik,
        }
        c = self.cfg
        total = c.w_path * terms["J_p"] + c.w_collision * terms["J_c"] + c.w_length * terms["J_l"] + c.w_ik * terms["J_ik"]
        out = {"terms": terms, "total": total, "cvals": cvals, "dmin": dmin, "ik_feasible": feas}
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = out
        return out

    def objective(self, x: np.ndarray) -> float:
        return self.evaluate(x)["total"]

    def ineq(self, x: np.ndarray) -> np.ndarray:
        """tol - cost >= 0 for every constraint at every interior sample (SLSQP's convention)."""
        return (self.cfg.constraint_tol - self.evaluate(x)["cvals"][self.interior]).ravel()

    def fd_jac(self, fun: Callable[[np.ndarray], np.ndarray | float], x: np.ndarray, h: float = 1e-4) -> np.ndarray:
        """Forward differences with a fixed step: the step points are cached, so fun and ineq share them."""
        f0 = np.atleast_1d(fun(x))
        jac = np.empty((len(f0), len(x)))
        for i in range(len(x)):
            xi = x.copy()
            xi[i] += h
            jac[:, i] = (np.atleast_1d(fun(xi)) - f0) / h
        return jac if len(f0) > 1 else jac[0]


def _initial_guesses(prob: PathProblem, cfg: PlannerConfig, rng: np.random.Generator) -> list[np.ndarray]:
    """Straight line, arcs over / beside it (obstacles usually sit between start and goal), seeded random."""
    up = np.array([0.0, 0.0, 1.0])
    d = prob.goal[:3, 3] - prob.start[:3, 3]
    side = np.cross(up, d)
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([0.0, 1.0, 0.0])
    guesses = [np.zeros(prob.dim)]
    guesses += [_arc(prob, cfg, offset) for offset in (0.1 * up, 0.2 * up, 0.1 * side, -0.1 * side, 0.3 * up)]
    for _ in range(cfg.num_random_starts):
        x = rng.normal(0.0, 1.0, (prob.n_ctrl, 6))
        x[:, 3:] *= 0.2  # small rotation noise: orientation detours are rarely needed
        guesses.append(np.clip(x.ravel(), -cfg.var_bound, cfg.var_bound))
    return guesses


def _arc(prob: PathProblem, cfg: PlannerConfig, offset: np.ndarray) -> np.ndarray:
    """Decision variables bending the straight line by ``offset`` (m), most at mid-path."""
    x = np.zeros((prob.n_ctrl, 6))
    x[:, :3] = np.sin(np.pi * prob.fracs)[:, None] * offset / cfg.pos_scale
    return x.ravel()


def _detour(prob: PathProblem, cfg: PlannerConfig, rng: np.random.Generator) -> np.ndarray:
    """A random arc: Gaussian offset (``cfg.explore`` m per axis, upward)."""
    offset = rng.normal(0.0, cfg.explore, 3)
    offset[2] = abs(offset[2])
    return np.clip(_arc(prob, cfg, offset), -cfg.var_bound, cfg.var_bound)


def _local_solve(prob: PathProblem, x0: np.ndarray, cfg: PlannerConfig) -> np.ndarray:
    bounds = [(-cfg.var_bound, cfg.var_bound)] * prob.dim
    jac = lambda x: prob.fd_jac(prob.objective, x)  # noqa: E731
    if cfg.solver == "lbfgsb":
        res = minimize(prob.objective, x0, jac=jac, method="L-BFGS-B", bounds=bounds, options={"maxiter": cfg.max_iter, "ftol": cfg.ftol})
        return res.x
    cons = []
    if prob.constraints:
        cons = [{"type": "ineq", "fun": prob.ineq, "jac": lambda x: prob.fd_jac(prob.ineq, x)}]
    res = minimize(
        prob.objective, x0, jac=jac, method="SLSQP", bounds=bounds, constraints=cons,
        options={"maxiter": cfg.max_iter, "ftol": cfg.ftol},
    )
    return res.x


class PathPlanner:
    """Plans one replannable segment; holds the config and (lazily) the IK for a robot base."""

    def __init__(self, config: PlannerConfig | None = None):
        self.config = config or PlannerConfig()

    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        scene: PlanningScene,
        constraints: Sequence[PathConstraint] = (),
        keypoints: np.ndarray | None = None,
        held_keypoints: Sequence[int] = (),
        gripper: float = -1.0,
        q_start: np.ndarray | None = None,
        seed: int = 0,
    ) -> PlanResult:
        """Targets from ``start`` (excluded) to ``goal`` (included); never raises for an infeasible task.

        Inconsistent input (bad shapes, keypoint indices) raises PlanningError; an unreachable
        goal, a violated constraint or a collision gives ``success=False`` with the reason.
        """
        t0 = time.perf_counter()
        cfg = self.config
        start, goal = _check_pose(start, "start"), _check_pose(goal, "goal")
        ik = None
        if scene.base_pose is not None:
            ik = PandaIK(scene.base_pose, scene.site_offset)
            q_start = scene.q if q_start is None else q_start
            if q_start is None:
                q_start = ik.solve(start, samples=36, interval_deg=360.0, dense_deg=cfg.ik_dense_deg or None)
        prob = PathProblem(start, goal, scene, constraints, keypoints, held_keypoints, cfg, ik, q_start)
        x0 = np.zeros(prob.dim)
        if ik is not None:
            reason = _endpoint_ik_failure(ik, start, goal, q_start, cfg.ik_dense_deg or None)
            if reason:
                return self._finish(prob, x0, gripper, t0, False, reason, 0, straight=False)
        ev = prob.evaluate(x0)
        if _clean(ev, cfg):
            res = self._finish(prob, x0, gripper, t0, None, "", 0, straight=True)
            if res.success:
                return res
        rng = np.random.default_rng(seed)
        guesses = sorted(_initial_guesses(prob, cfg, rng), key=prob.objective)
        if cfg.explore > 0:  # start from a random detour: the solve keeps its shape where it is feasible
            guesses.insert(0, _detour(prob, cfg, np.random.default_rng([seed, 1])))
        best, best_key = None, None
        for k, xg in enumerate(guesses[: cfg.max_starts]):
            x = _local_solve(prob, xg, cfg)
            res = self._finish(prob, x, gripper, t0, None, "", k + 1, straight=False)
            key = (res.success, -res.costs["total"])
            if best is None or key > best_key:
                best, best_key = res, key
            if res.success:
                break
        best.solve_time_s = time.perf_counter() - t0
        return best

    def _finish(
        self, prob: PathProblem, x: np.ndarray, gripper: float, t0: float, success: bool | None, reason: str,
        n_starts: int, straight: bool,
    ) -> PlanResult:
        """Densify to the control rate and validate: constraints, exact clearance, IK, goal error."""
        ev = prob.evaluate(x)
        kp, kr = prob.control_poses(x)
        return validate_path(prob, kp, kr, {**ev["terms"], "total": ev["total"]}, self.config, gripper, t0, success, reason, n_starts, straight)


def validate_path(
    prob: PathProblem, kp: np.ndarray, kr: np.ndarray, costs: dict, cfg: PlannerConfig, gripper: float, t0: float,
    success: bool | None = None, reason: str = "", n_starts: int = 0, straight: bool = False,
) -> PlanResult:
    """Targets at the control rate through knots (kp, kr), judged by exact clearance, constraints, IK and goal error.

    Shared by the planner and the baseline so both are measured the same way.
    """
    ends = getattr(prob, "linear_ends", (False, False))
    poses, t_out = resample_control_rate(kp, kr, cfg.step_pos, cfg.step_rot, linear_ends=ends, ease=cfg.ease)
    cvals = prob.constraint_values(poses[:, :3, 3], poses[:, :3, :3])
    max_c = float(cvals.max()) if cvals.size else 0.0
    all_poses = np.concatenate([prob.start[None], poses])
    if prob.fine_sdf is None:
        prob.fine_sdf = AnalyticSDF(prob.scene.model, prob.scene.data, prob.region_obstacles)
    clear = fine_clearance(prob.scene, all_poses, cfg.validate_spacing, prob.fine_sdf)
    p = all_poses[:, :3, 3]
    away = (np.linalg.norm(p - prob.start[:3, 3], axis=1) > cfg.endpoint_radius) & (
        np.linalg.norm(p - prob.goal[:3, 3], axis=1) > cfg.endpoint_radius
    )
    t_all = np.concatenate([[0.0], t_out])
    leg_len = 1.0 / (len(kp) - 1)
    on_leg = ((t_all <= leg_len + 1e-9) & ends[0]) | ((t_all >= 1.0 - leg_len - 1e-9) & ends[1])
    leg_clear = float(clear[on_leg].min()) if on_leg.any() else float("inf")
    away &= ~on_leg
    clear_int = float(clear[away].min()) if away.any() else float("inf")
    joints, ik_ok, ik_frac = None, None, 1.0
    if prob.ik is not None:
        tr = prob.ik.track(
            poses, prob.q_start, cfg.ik_joint_margin, cfg.ik_q7_samples, cfg.ik_q7_interval_deg, cfg.ik_dense_deg or None
        )
        joints, ik_ok, ik_frac = tr.q, bool(tr.feasible.all()), float(tr.feasible.mean())
    goal_err = (
        float(np.linalg.norm(poses[-1, :3, 3] - prob.goal[:3, 3])),
        G.rotation_angle(poses[-1, :3, :3], prob.goal[:3, :3]),
    )
    if success is None:
        reason = _failure_reason(cfg, max_c, clear_int, ik_ok, ik_frac, goal_err)
        success = not reason
    return PlanResult(
        success=success, reason=reason or "ok", poses=poses, gripper=np.full(len(poses), float(gripper)),
        joints=joints, costs=costs, min_clearance=float(clear.min()),
        min_clearance_interior=clear_int, max_constraint_cost=max_c, ik_feasible=ik_ok,
        ik_feasible_fraction=ik_frac, goal_error=goal_err, solve_time_s=time.perf_counter() - t0,
        n_evals=prob.n_evals, n_starts=n_starts, solver=cfg.solver, straight_line=straight,
        info={"n_control_poses": prob.n_ctrl, "n_opt_samples": len(prob.ts), "sdf_backend": cfg.sdf_backend,
              "lead_in": bool(ends[0]), "lead_out": bool(ends[1]), "leg_clearance": leg_clear},
    )


def fine_clearance(
    scene: PlanningScene, poses: np.ndarray, spacing: float, sdf: AnalyticSDF | None = None
) -> np.ndarray:
    """Min signed distance per pose from a dense proxy (``spacing`` apart) to every obstacle, analytically.

    Not ``mj_geomDistance``: in MuJoCo 3.9 it returned 0.0 (native CCD) or -0.19 m (libccd)
    for a finger mesh 9 cm above the table box, so it cannot judge clearance here.
    """
    sdf = sdf or AnalyticSDF(scene.model, scene.data, scene.obstacle_geoms)
    pts = scene.proxy_points(spacing)
    world = np.matmul(pts, poses[:, :3, :3].transpose(0, 2, 1)) + poses[:, None, :3, 3]
    return sdf(world).min(axis=1)


def _check_pose(pose: np.ndarray, name: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise PlanningError(f"{name} pose must be a finite 4x4 matrix, got shape {pose.shape}")
    return pose


def _clean(ev: dict, cfg: PlannerConfig) -> bool:
    """The straight line needs no optimisation: every term that can be reduced is already zero."""
    t = ev["terms"]
    ok_c = not ev["cvals"].size or float(ev["cvals"].max()) <= 0.0  # exactly satisfied: else optimise J_p down
    return ok_c and t["J_c"] == 0.0 and t["J_ik"] == 0.0 and bool(ev["ik_feasible"].all())


def _endpoint_ik_failure(
    ik: PandaIK, start: np.ndarray, goal: np.ndarray, q_start: np.ndarray | None, dense_deg: float | None = None
) -> str:
    if q_start is None or ik.solve(start, q_start, samples=36, interval_deg=360.0, dense_deg=dense_deg) is None:
        return f"start pose unreachable: no IK solution (link7 {ik.reach_excess(start):.3f} m beyond reach)"
    if ik.solve(goal, q_start, samples=36, interval_deg=360.0, dense_deg=dense_deg) is None:
        return f"goal pose unreachable: no IK solution (link7 {ik.reach_excess(goal):.3f} m beyond reach)"
    return ""


def _failure_reason(
    cfg: PlannerConfig, max_c: float, clear_int: float, ik_ok: bool | None, ik_frac: float,
    goal_err: tuple[float, float],
) -> str:
    reasons = []
    if max_c > cfg.constraint_tol:
        reasons.append(f"path constraint violated (max cost {max_c:.4f} > {cfg.constraint_tol})")
    if clear_int < cfg.min_clearance:
        reasons.append(f"collision (interior clearance {clear_int * 100:.1f} cm < {cfg.min_clearance * 100:.1f} cm)")
    if ik_ok is False:
        reasons.append(f"IK infeasible on {100 * (1 - ik_frac):.0f}% of the path")
    if goal_err[0] > cfg.goal_pos_tol or goal_err[1] > cfg.goal_rot_tol:
        reasons.append(f"goal missed by {goal_err[0] * 1000:.1f} mm / {np.degrees(goal_err[1]):.1f} deg")
    return "; ".join(reasons)


def plan_path(start: np.ndarray, goal: np.ndarray, scene: PlanningScene, config: PlannerConfig | None = None, **kw) -> PlanResult:
    """Functional shortcut for ``PathPlanner(config).plan(start, goal, scene, **kw)``."""
    return PathPlanner(config).plan(start, goal, scene, **kw)
