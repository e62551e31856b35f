"""Typed exceptions of amb_design.

Every error subclasses a builtin, so ``except ValueError`` keeps working, and carries the
offending field where there is one.
"""

from __future__ import annotations

__all__ = ["DesignError", "InputError", "LimitError", "SolverFailure", "SpeedWarning"]


class DesignError(ValueError):
    """A design file or design value is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``"rotor.Jd"``.
    message : str
        What was wrong: the value and what was expected.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self):  # picklable (the report's worker process sends errors back)
        return (type(self), (self.field, self.message))


class InputError(ValueError):
    """A function argument or an input file (e.g. a maneuver CSV) is invalid."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self):
        return (type(self), (self.field, self.message))


class SolverFailure(RuntimeError):
    """A numerical solver (convex program, root finder) did not reach an optimal answer."""

    def __init__(self, message: str, status: str | None = None):
        self.status = status
        super().__init__(message)

    def __reduce__(self):
        return (type(self), (self.args[0] if self.args else "", self.status))


class LimitError(ValueError):
    """Requested limits cannot be met (e.g. an infeasible current limit in the lambda design)."""


class SpeedWarning(UserWarning):
    """A rotor speed far above the design's range: most likely rpm passed where rad/s is
    expected (``speed=3000`` instead of ``speed=3000 * amb.RPM``). Raised as a warning, not an
    error: a study may go there on purpose (filter it with ``warnings.simplefilter("ignore",
    amb.SpeedWarning)``)."""
