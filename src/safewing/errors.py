"""The exceptions safewing raises.

Every error derives from :class:`SafewingError`; the subclasses also derive from the builtin
that a caller would expect (``ValueError`` for bad values), so ``except ValueError`` keeps
working. Messages name the key, the value and what was expected.
"""

from __future__ import annotations


class SafewingError(Exception):
    """Root of every exception safewing raises on purpose."""


class ParameterError(SafewingError, ValueError):
    """A parameter has a wrong value, type or shape."""


class SensingRangeError(ParameterError):
    """The sensing range is too small to build a sensor-compatible barrier.

    Attributes
    ----------
    sensing_range : float
        The range that was asked for, metres.
    minimum : float
        The smallest admissible range R_min (strict inequality), metres.
    """

    def __init__(self, message: str, sensing_range: float, minimum: float):
        super().__init__(message)
        self.sensing_range = sensing_range
        self.minimum = minimum


class ScenarioError(SafewingError, ValueError):
    """A scenario or mission file is malformed or holds an invalid value."""


class SolverError(SafewingError, RuntimeError):
    """A QP backend is missing or failed (re-raised as safewing's own error)."""


class RunFolderError(SafewingError, ValueError):
    """A run folder is missing, damaged, inconsistent with its scenario, or may not be replaced."""
