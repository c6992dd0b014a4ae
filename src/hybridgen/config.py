"""Frozen dataclass configs, one per stage; their fields are the CLI options."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError

SELECTION_STRATEGIES = ("random", "nearest_object", "nearest_robot")


@dataclass(frozen=True)
class GenerationConfig:
    """MimicGen-style generation (paper defaults)."""

    task: str = "square_d0"
    num: int = 1000
    max_attempts: int | None = None
    selection: str = "nearest_object"
    top_k: int = 3
    action_noise: float = 0.05
    interpolation_steps: int = 5
    fixed_steps: int = 0
    term_offset_range: tuple[int, int] | None = None  # None: the task's own
    seed: int = 0
    max_sim_retries: int = 5

    def __post_init__(self) -> None:
        if self.selection not in SELECTION_STRATEGIES:
            raise ConfigError(f"selection={self.selection!r}: expected one of {SELECTION_STRATEGIES}")
        if self.num <= 0:
            raise ConfigError(f"num={self.num}: expected a positive number of successes")
        if self.top_k <= 0:
            raise ConfigError(f"top_k={self.top_k}: expected >= 1")
        if self.action_noise < 0:
            raise ConfigError(f"action_noise={self.action_noise}: expected >= 0")
        if self.max_attempts is not None and self.max_attempts <= 0:
            raise ConfigError(f"max_attempts={self.max_attempts}: expected >= 1")
