"""Generation configs: what a generator does (GenerationConfig) and how it executes (ExecutionConfig).

Both are frozen dataclasses whose fields are the CLI options of ``hybridgen generate`` and
``hybridgen run`` (``help`` metadata is the option's help text).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from ..errors import ConfigError
from ..options import option
from .selection import STRATEGIES, TIES

TRANSFORMS = ("object_centric", "grasp_relative")
REPLAN_MODES = ("none", "planner", "linear")
EXECUTION_MODES = ("paper", "enhanced")


@dataclass(frozen=True)
class ExecutionConfig:
    """Execution extras on top of the papers' open-loop replay of transformed targets.

    All off (``paper``) is exactly HybridGen's and MimicGen's published execution; ``enhanced`` is
    this tool's closed-loop set, measured in the README. None of them is in either paper.
    """

    catch_up: int = option(0, "while carrying, repeat a target (at most this many extra steps per segment) "
                            "while the arm lags it by more than --catch-up-tol m (0: open-loop timing)")
    catch_up_tol: float = option(0.02, "lag (m) above which --catch-up repeats a target")
    servo: float = option(0.0, "while holding an object, shift each hand target by this times the object's "
                             "error from the source's achieved object path (0: open loop)")
    max_grasp_drift: float | None = option(None, "skip source segments whose held object moved in the hand by more "
                                               "than this (m) (default: use all)")
    max_grasp_rot: float = option(15.0, "rotation (deg) counterpart of --max-grasp-drift")
    grt_place_weight: float = option(0.0, "GRT selection also adds this times the distance between the target "
                                        "object's pose now and in the source")
    grasp_consensus: float | None = option(None, "skip sources whose grasp of the next subtask's object is farther "
                                               "than this (m) from every other source's (default: use all)")

    def __post_init__(self) -> None:
        if self.catch_up < 0 or self.catch_up_tol <= 0:
            raise ConfigError(f"catch_up={self.catch_up}, catch_up_tol={self.catch_up_tol}: expected >= 0 and > 0")
        if self.max_grasp_drift is not None and (self.max_grasp_drift <= 0 or self.max_grasp_rot <= 0):
            raise ConfigError(f"max_grasp_drift={self.max_grasp_drift}, max_grasp_rot={self.max_grasp_rot}: expected > 0")
        if self.grt_place_weight < 0 or self.servo < 0:
            raise ConfigError(f"grt_place_weight={self.grt_place_weight}, servo={self.servo}: expected >= 0")
        if self.grasp_consensus is not None and self.grasp_consensus <= 0:
            raise ConfigError(f"grasp_consensus={self.grasp_consensus}: expected > 0 (m) or None")

    @staticmethod
    def preset(mode: str) -> "ExecutionConfig":
        """``paper``: nothing added; ``enhanced``: catch-up, object servo, rigid-grasp sources, place-aware GRT.

        The enhanced values were tuned on square_d1 stage 2 (README, "HybridGen execution").
        """
        if mode == "paper":
            return ExecutionConfig()
        if mode == "enhanced":
            return ExecutionConfig(catch_up=60, servo=2.0, max_grasp_drift=0.02, max_grasp_rot=15.0, grt_place_weight=1.0)
        raise ConfigError(f"execution={mode!r}: expected one of {EXECUTION_MODES}")

    def with_overrides(self, **changes) -> "ExecutionConfig":  # noqa: ANN003
        """This config with the given fields changed (``None`` values are ignored: unset CLI flags)."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise ConfigError(f"unknown execution option(s) {bad}; expected some of {sorted(known)}")
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


@dataclass(frozen=True)
class GenerationConfig:
    """One generation run. Defaults are MimicGen's; HybridGen changes transform, selection and replan.

    ``select_src_per_subtask``: MimicGen's default (False) picks one source at the first subtask and
    keeps it for the episode, so the grasp and the placement come from the same demo; HybridGen's
    grasp-relative transform frees every subtask to pick its own (True).
    """

    task: str = option("square_d0", "task variant (hybridgen tasks lists them)")
    num: int = option(1000, "successful demos wanted")
    max_attempts: int | None = option(None, "stop after this many attempts (default: until --num successes)")
    selection: str | None = option(None, "source selection strategy (default: the task's MimicGen setting, "
                                         "nearest_object on Square and Nut Assembly, random elsewhere)",
                                   choices=tuple(STRATEGIES))
    top_k: int = option(3, "nearest strategies pick uniformly among the top k")
    selection_ties: str = option("first", "candidates tied at the k-th nearest: first (the first k by index, "
                                          "MimicGen's argsort) or all (draw among every tied one; in neither paper)",
                                 choices=TIES)
    action_noise: float = option(0.05, "Gaussian noise added to the arm's delta actions")
    interpolation_steps: int = option(5, "steps of MimicGen's stitch from the last target to a segment's first")
    fixed_steps: int = option(0, "steps held at a segment's first target after the stitch")
    interpolation_noise: bool = option(False, "add --action-noise on the stitch's interpolated and held steps too "
                                              "(MimicGen's apply_noise_during_interpolation, off in its configs)")
    seed: int = option(0, "base seed; attempt i uses a seed derived from (seed, i)")
    max_sim_retries: int = option(5, "retries (on neighbouring seeds) of an attempt the simulator failed")
    transform: str = option("object_centric", "object_centric (MimicGen) or grasp_relative (HybridGen Eq. 4, "
                                            "for subtasks that hold an object)", choices=TRANSFORMS)
    replan: str = option("none", "R-labelled poses: none (kept), planner (stage 1), linear (ablation b)",
                       choices=REPLAN_MODES)
    select_src_per_subtask: bool = option(False, "pick a source per subtask (MimicGen keeps the first subtask's)")
    symmetry: bool = option(False, "carry a segment in whichever of its reference object's symmetric frames (the "
                                   "task's declared n-fold symmetry about z: the square peg's 4) turns the hand "
                                   "least, and score sources in their best frame too (in neither paper)")
    snap_boundaries: bool = option(False, "a subtask boundary that falls inside an expert (D) run moves to the "
                                          "run's end, so a release and lift stay with the object they were made "
                                          "against instead of being carried with the next one (in neither paper)")
    execution: ExecutionConfig = field(default_factory=ExecutionConfig,
                                       metadata={"help": "execution extras", "modes": EXECUTION_MODES})

    def selection_for(self, task) -> str:  # noqa: ANN001 - a TaskSpec (tasks imports nothing from here)
        """The strategy this run uses on ``task``: ``selection``, or the task's MimicGen setting when None."""
        return self.selection or task.mimicgen_selection

    def __post_init__(self) -> None:
        if self.selection is not None and self.selection not in STRATEGIES:
            raise ConfigError(f"selection={self.selection!r}: expected None (the task's) or one of {tuple(STRATEGIES)}")
        if self.transform not in TRANSFORMS:
            raise ConfigError(f"transform={self.transform!r}: expected one of {TRANSFORMS}")
        if self.replan not in REPLAN_MODES:
            raise ConfigError(f"replan={self.replan!r}: expected one of {REPLAN_MODES}")
        if self.num <= 0:
            raise ConfigError(f"num={self.num}: expected a positive number of successes")
        if self.selection_ties not in TIES:
            raise ConfigError(f"selection_ties={self.selection_ties!r}: expected one of {TIES}")
        if self.top_k <= 0:
            raise ConfigError(f"top_k={self.top_k}: expected >= 1")
        if self.action_noise < 0:
            raise ConfigError(f"action_noise={self.action_noise}: expected >= 0")
        if self.max_attempts is not None and self.max_attempts <= 0:
            raise ConfigError(f"max_attempts={self.max_attempts}: expected >= 1")
        if not isinstance(self.execution, ExecutionConfig):
            raise ConfigError(f"execution={self.execution!r}: expected an ExecutionConfig")
