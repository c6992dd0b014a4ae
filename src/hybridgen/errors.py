"""A small typed error hierarchy: one subclass per pipeline stage.

Messages name the file / key / value that was wrong and what was expected, so a user
can fix their input without reading a traceback.
"""

from __future__ import annotations


class HybridGenError(Exception):
    """Base class of every error hybridgen raises on purpose."""


class ConfigError(HybridGenError):
    """A configuration value or CLI option is invalid."""


class TaskError(HybridGenError):
    """Unknown task variant or an inconsistent task definition."""


class SimError(HybridGenError):
    """The simulator failed (MuJoCo instability, bad state) during an attempt."""


class DatasetError(HybridGenError):
    """An HDF5 file does not follow the dataset contract."""


class SourceError(HybridGenError):
    """Source demonstrations could not be collected or prepared."""


class SegmentationError(HybridGenError):
    """Subtask boundaries or D/R labels could not be derived."""


class VLMError(HybridGenError):
    """A VLM backend failed or returned an unusable answer."""


class ConstraintError(HybridGenError):
    """A constraint program is malformed or breaks the sandbox rules."""


class KeypointError(HybridGenError):
    """Keypoints could not be proposed or bound to bodies."""


class PlanningError(HybridGenError):
    """The path planner was given inconsistent input."""


class GenerationError(HybridGenError):
    """Data generation cannot proceed (e.g. no usable source demos)."""


class TrainingError(HybridGenError):
    """Policy training or evaluation cannot proceed (bad checkpoint, dataset or task mismatch)."""


def require_package(module: str, extra: str, pip_name: str | None = None):
    """Import an optional heavy dependency or fail with the install command to fix it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on environment
        name = pip_name or module
        raise ConfigError(
            f"'{module}' is needed here but is not installed; install it with "
            f"`pip install 'hybridgen[{extra}]'` (or `pip install {name}`)"
        ) from exc
