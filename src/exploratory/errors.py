"""The library's exceptions.

Every error raised for bad input is an :class:`ExploratoryError`, a subclass of
:class:`ValueError`. Its message names the parameter (or condition), states the condition that
was broken, and cites the part of the seed paper that needs it, e.g.::

    rho: must be > 0, got -1.0 (the discounted objective (23), Section 4)
"""

from __future__ import annotations

__all__ = [
    "ExploratoryError",
    "ParameterError",
    "NotSolvableError",
    "NotAdmissibleError",
]


class ExploratoryError(ValueError):
    """Base class: a named parameter breaks a stated condition.

    Attributes:
        parameter: the parameter or condition at fault (``"rho"``, ``"M"``, ``"k2"``...).
        condition: what is required, in words.
        reference: the theorem, section or equation of the seed that needs it.
    """

    def __init__(self, parameter: str, condition: str, reference: str = "") -> None:
        self.parameter = parameter
        self.condition = condition
        self.reference = reference
        msg = f"{parameter}: {condition}"
        if reference:
            msg += f" ({reference})"
        super().__init__(msg)


class ParameterError(ExploratoryError):
    """A parameter has the wrong shape, type or value, or a key is missing or unknown."""


class NotSolvableError(ExploratoryError):
    """The problem has no solution of the required form (no real root, no admissible candidate)."""


class NotAdmissibleError(ExploratoryError):
    """A policy is not admissible (its second moments grow at least as fast as e^{rho t})."""
