"""Frozen dataclass configs, one per stage; their fields are the CLI options."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError

SELECTION_STRATEGIES = ("random", "nearest_object", "nearest_robot", "grt")
TRANSFORMS = ("object_centric", "grasp_relative")
REPLAN_MODES = ("none", "planner", "linear")


@dataclass(frozen=True)
class GenerationConfig:
    """One generation run. Defaults are MimicGen's; HybridGen changes three fields.

    ``transform``: how a source segment moves to the new scene (``grasp_relative`` is
    HybridGen's Eq. 4, used for subtasks that hold an object); ``selection``: ``grt`` picks
    sources by relative grasp pose; ``replan``: what happens to R-labelled poses (stage 1:
    ``planner``; ablation b: ``linear``; stage 2 and MimicGen: ``none``, poses kept).
    ``select_src_per_subtask``: MimicGen's default (False) picks one source at the first
    subtask and keeps it for the episode, so the grasp and the placement come from the same
    demo; HybridGen's grasp-relative transform frees every subtask to pick its own (True).
    ``catch_up``: while carrying an object, repeat a target (at most this many extra steps per
    segment) while the arm lags it by more than ``catch_up_tol`` m (0: MimicGen's open-loop timing).
    ``max_grasp_drift`` (m) / ``max_grasp_rot`` (deg): with the grasp-relative transform, skip source
    segments in which the held object moved in the hand by more than this (``None``: use all).
    ``grt_place_weight``: GRT also adds this times the distance between the target object's pose
    now and in the source (sources recorded nearby were executed by a similar arm configuration).
    ``servo``: while holding an object, shift each hand target by this times the object's error
    from the source's achieved object path (0: open loop, as MimicGen and the paper).
    ``grasp_consensus`` (m): for a subtask that ends by grasping what the next one carries, skip
    sources whose hand-in-object position at the close is farther than this from every other
    source's (a stage-1 success that closed on the tip of a handle is a lucky outlier; None: use all).
    """

    task: str = "square_d0"
    num: int = 1000
    max_attempts: int | None = None
    selection: str = "nearest_object"
    top_k: int = 3
    action_noise: float = 0.05
    interpolation_steps: int = 5
    fixed_steps: int = 0
    seed: int = 0
    max_sim_retries: int = 5
    transform: str = "object_centric"
    replan: str = "none"
    select_src_per_subtask: bool = False
    catch_up: int = 0
    catch_up_tol: float = 0.02
    max_grasp_drift: float | None = None
    max_grasp_rot: float = 15.0
    grt_place_weight: float = 0.0
    servo: float = 0.0
    grasp_consensus: float | None = None

    def __post_init__(self) -> None:
        if self.selection not in SELECTION_STRATEGIES:
            raise ConfigError(f"selection={self.selection!r}: expected one of {SELECTION_STRATEGIES}")
        if self.transform not in TRANSFORMS:
            raise ConfigError(f"transform={self.transform!r}: expected one of {TRANSFORMS}")
        if self.replan not in REPLAN_MODES:
            raise ConfigError(f"replan={self.replan!r}: expected one of {REPLAN_MODES}")
        if self.num <= 0:
            raise ConfigError(f"num={self.num}: expected a positive number of successes")
        if self.top_k <= 0:
            raise ConfigError(f"top_k={self.top_k}: expected >= 1")
        if self.catch_up < 0 or self.catch_up_tol <= 0:
            raise ConfigError(f"catch_up={self.catch_up}, catch_up_tol={self.catch_up_tol}: expected >= 0 and > 0")
        if self.max_grasp_drift is not None and (self.max_grasp_drift <= 0 or self.max_grasp_rot <= 0):
            raise ConfigError(f"max_grasp_drift={self.max_grasp_drift}, max_grasp_rot={self.max_grasp_rot}: expected > 0")
        if self.grt_place_weight < 0 or self.servo < 0:
            raise ConfigError(f"grt_place_weight={self.grt_place_weight}, servo={self.servo}: expected >= 0")
        if self.grasp_consensus is not None and self.grasp_consensus <= 0:
            raise ConfigError(f"grasp_consensus={self.grasp_consensus}: expected > 0 (m) or None")
        if self.action_noise < 0:
            raise ConfigError(f"action_noise={self.action_noise}: expected >= 0")
        if self.max_attempts is not None and self.max_attempts <= 0:
            raise ConfigError(f"max_attempts={self.max_attempts}: expected >= 1")
