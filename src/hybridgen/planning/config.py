"""Planner configuration: the paper's weights (Sec. 4.1) and every limit in one frozen dataclass."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError

SOLVERS = ("slsqp", "lbfgsb")
SDF_BACKENDS = ("voxel", "analytic", "mujoco")
SUBGOAL_ENDS = ("off", "check", "move")


@dataclass(frozen=True)
class PlannerConfig:
    """Weights of Eq. 1 (λp, λc, λl, λik = 100, 1, 0.1, 20) plus sampling, solver and success limits.

    Costs are sums over the optimiser's dense samples (the paper's J_p sums over the
    segment), so the weights keep the paper's balance for paths of any length.
    """

    # Eq. 1 weights (paper Sec. 4.1)
    w_path: float = 100.0  # λp: VLM path-constraint cost J_p
    w_collision: float = 1.0  # λc: collision cost J_c
    w_length: float = 0.1  # λl: smoothness / length cost J_l
    w_ik: float = 20.0  # λik: IK feasibility cost J_ik
    # decision variables
    num_control_poses: int | None = None  # None: 1-3 chosen from the segment length
    control_spacing: float = 0.25  # m of straight-line length per control pose (auto mode)
    pos_scale: float = 0.1  # m per unit of a decision variable
    rot_scale: float = 0.5  # rad per unit of a decision variable
    var_bound: float = 4.0  # |x| bound in scaled units (0.4 m, 2 rad)
    approach_offset: float = 0.08  # m: straight leg along the tool z axis into a tight goal / out of a tight start (0: none)
    leg_slack: float = 0.003  # m: a leg may be this much tighter than its end's own clearance
    # dense samples used inside the optimiser
    opt_step_pos: float = 0.03  # m between optimiser samples
    opt_step_rot: float = 0.15  # rad between optimiser samples
    min_opt_samples: int = 12
    max_opt_samples: int = 40
    # output at the control rate (20 Hz OSC)
    step_pos: float = 0.01  # m per control step at most
    step_rot: float = 0.05  # rad per control step at most
    ease: float = 0.0  # speed change per step (fraction of full speed) from and to rest at a path's ends (0: none)
    # collision
    sdf_backend: str = "analytic"  # J_c inside the optimiser: "analytic" (measured fastest) | "voxel" | "mujoco"
    voxel_size: float = 0.01  # m
    voxel_padding: float = 0.25  # m around start/goal (plus the proxy radius)
    collision_margin: float = 0.03  # m: clearance below this is penalised in J_c
    proxy_spacing: float = 0.02  # m between proxy points on gripper / held-object surfaces
    validate_spacing: float = 0.005  # m between proxy points when the final path's clearance is judged
    endpoint_radius: float = 0.03  # m: contact within this of start/goal is not a failure
    min_clearance: float = 0.0  # m: interior clearance below this fails the plan
    # IK
    ik_joint_margin: float = 0.05  # rad from a joint limit before J_ik grows
    ik_q7_samples: int = 16  # q7 samples when tracking from the last solution fails
    ik_q7_interval_deg: float = 90.0
    ik_dense_deg: float = 1.0  # q7 grid (deg) of the exhaustive IK scan at the ends and on the final path (0: off)
    ik_stride: int = 2  # IK on every k-th optimiser sample (all targets are checked at the end)
    # solver
    solver: str = "slsqp"
    max_iter: int = 40
    max_starts: int = 3  # local solves from the best initial guesses, stop at the first success
    num_random_starts: int = 4  # seeded random initial guesses ranked with the structured ones
    ftol: float = 1e-4  # SLSQP / L-BFGS-B relative objective tolerance
    constraint_tol: float = 1e-2  # a path-constraint cost <= this counts as satisfied
    goal_pos_tol: float = 0.005  # m
    goal_rot_tol: float = 0.0524  # rad (3 deg)
    # targets beyond reach (a demo's saturated OSC goals): plan to the reachable pose nearest them (False: fail)
    reach_ends: bool = True
    # sub-goal constraints at a run's end where a grasp or release happens inside it (planning/subgoal.py):
    # "check" judges and counts them on arrival, "move" also moves the end to meet them, "off" skips them
    subgoal_ends: str = "check"
    subgoal_tol: float = 0.02  # a summed sub-goal cost <= this counts as met (the end is kept)
    subgoal_max_shift: float = 0.03  # m: an end moves at most this far to meet its sub-goal
    # diversity: try a seeded random detour of this scale (m) before the straight line (0: shortest path first)
    explore: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.ease <= 1.0:
            raise ConfigError(f"ease={self.ease}: expected a fraction of full speed per step in [0, 1]")
        if self.solver not in SOLVERS:
            raise ConfigError(f"solver={self.solver!r}: expected one of {SOLVERS}")
        if self.sdf_backend not in SDF_BACKENDS:
            raise ConfigError(f"sdf_backend={self.sdf_backend!r}: expected one of {SDF_BACKENDS}")
        if self.explore < 0:
            raise ConfigError(f"explore={self.explore}: expected >= 0 (m)")
        if self.subgoal_ends not in SUBGOAL_ENDS:
            raise ConfigError(f"subgoal_ends={self.subgoal_ends!r}: expected one of {SUBGOAL_ENDS}")
        if self.subgoal_tol < 0 or self.subgoal_max_shift < 0:
            raise ConfigError(
                f"subgoal_tol={self.subgoal_tol}, subgoal_max_shift={self.subgoal_max_shift}: expected >= 0"
            )
        if self.ik_dense_deg < 0:
            raise ConfigError(f"ik_dense_deg={self.ik_dense_deg}: expected >= 0 (deg; 0 turns the scan off)")
        for name in ("w_path", "w_collision", "w_length", "w_ik"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name}={getattr(self, name)}: weights must be >= 0")
        if self.num_control_poses is not None and not 1 <= self.num_control_poses <= 8:
            raise ConfigError(f"num_control_poses={self.num_control_poses}: expected 1..8 or None")
        for name in ("step_pos", "step_rot", "opt_step_pos", "opt_step_rot", "voxel_size", "proxy_spacing"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name}={getattr(self, name)}: expected > 0")
        if self.min_opt_samples < 2 or self.max_opt_samples < self.min_opt_samples:
            raise ConfigError(
                f"min_opt_samples={self.min_opt_samples}, max_opt_samples={self.max_opt_samples}: "
                "expected 2 <= min <= max"
            )
        if self.max_starts < 1:
            raise ConfigError(f"max_starts={self.max_starts}: expected >= 1")
