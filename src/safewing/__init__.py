"""safewing: collision avoidance for fixed-wing UAV fleets with limited range sensing.

Control barrier functions built from an evading manoeuvre (``h_turn``, ``h_straight``), the
sensor-compatible transform of Squires et al. (ICRA 2021) that keeps the safety guarantee with a
range-limited sensor, and decentralised quadratic-program safety filters.
"""

from . import filters
from .alpha import Cubic, Linear
from .barriers import (
    ManeuverBarrier,
    PairBarrier,
    SensorCompatible,
    StraightBarrier,
    TurnBarrier,
    lie_derivative,
)
from .dynamics import FixedWingLimits, step
from .errors import ParameterError, SafewingError, ScenarioError, SensingRangeError
from .filters import SafetyFilter

__version__ = "0.1.0"

__all__ = [
    "Cubic",
    "FixedWingLimits",
    "Linear",
    "ManeuverBarrier",
    "PairBarrier",
    "ParameterError",
    "SafetyFilter",
    "SafewingError",
    "ScenarioError",
    "SensingRangeError",
    "SensorCompatible",
    "StraightBarrier",
    "TurnBarrier",
    "filters",
    "lie_derivative",
    "step",
]
