"""Constraint errors that say where: function, line and the rule broken.

A user reviewing what a model wrote needs to find the offending line at once, so every
rejection carries ``function`` (None at module level), ``line`` and a short ``rule`` id.
"""

from __future__ import annotations

from ..errors import ConstraintError


class ConstraintRuleError(ConstraintError):
    """The program breaks a sandbox or consistency rule (found before anything runs)."""

    def __init__(self, rule: str, detail: str, line: int | None = None, function: str | None = None,
                 source: str = "<program>"):
        self.rule, self.detail, self.line, self.function, self.source = rule, detail, line, function, source
        where = f"{source}:{line}" if line is not None else source
        fn = f" in {function}" if function else ""
        super().__init__(f"{where}{fn}: rule '{rule}': {detail}")


class ConstraintCallError(ConstraintError):
    """A constraint function raised, returned a non-scalar, or broke a runtime guard."""

    def __init__(self, function: str, line: int | None, detail: str, rule: str = "runtime"):
        self.function, self.line, self.detail, self.rule = function, line, detail, rule
        at = f" line {line}" if line is not None else ""
        super().__init__(f"{function}{at}: rule '{rule}': {detail}")


class ConstraintTimeout(ConstraintCallError):
    """A constraint function ran past its time or step budget and was stopped."""


class ConstraintQuarantined(ConstraintCallError):
    """The program failed too often (killed, or over a limit) and is refused without running."""
