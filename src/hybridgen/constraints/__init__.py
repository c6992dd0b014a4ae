"""Constraint programs in ReKep's format, checked with ``ast`` and run in a sandbox process."""

from .bundled import available_families, bundled_program_text, family_of
from .errors import ConstraintCallError, ConstraintQuarantined, ConstraintRuleError, ConstraintTimeout
from .program import Constraint, ConstraintProgram, Stage, extract_code, load_program, parse_program

__all__ = [
    "Constraint", "ConstraintCallError", "ConstraintProgram", "ConstraintQuarantined", "ConstraintRuleError",
    "ConstraintTimeout", "Stage", "available_families", "bundled_program_text", "family_of",
    "extract_code", "load_program", "parse_program",
]
