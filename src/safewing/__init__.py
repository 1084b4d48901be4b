"""safewing: collision avoidance for fixed-wing UAV fleets with limited range sensing.

Control barrier functions built from an evading manoeuvre (``h_turn``, ``h_straight``), the
sensor-compatible transform of Squires et al. (ICRA 2021) that keeps the safety guarantee with a
range-limited sensor, decentralised quadratic-program safety filters, and a simulator.

The curated API is below; everything else lives in its module (``safewing.filters.qp``,
``safewing.scenarios.build``, ``safewing.metrics``, ``safewing.runs``, ...).
"""

from . import filters
from ._version import __version__
from .alpha import Cubic, Linear
from .barriers import (
    ManeuverBarrier,
    PairBarrier,
    SensorCompatible,
    StraightBarrier,
    TurnBarrier,
    lie_derivative,
)
from .barriers.turn import recommended_eps
from .controllers import Controller, HeadingController, PointController
from .dynamics import FixedWingLimits, step
from .errors import (
    ParameterError,
    RunFolderError,
    SafewingError,
    ScenarioError,
    SensingRangeError,
    SolverError,
)
from .filters import FilterResult, FilterStatus, SafetyFilter, SafetyFilterLike, Unfiltered
from .metrics import summarize
from .results import SimResult
from .scenarios import Scenario, load_scenario
from .scenarios.build import build_filter, resolve
from .sim import Recorder, advance, simulate, simulate_many

__all__ = [
    "Controller",
    "Cubic",
    "FilterResult",
    "FilterStatus",
    "FixedWingLimits",
    "HeadingController",
    "Linear",
    "ManeuverBarrier",
    "PairBarrier",
    "ParameterError",
    "PointController",
    "Recorder",
    "RunFolderError",
    "SafetyFilter",
    "SafetyFilterLike",
    "SafewingError",
    "Scenario",
    "ScenarioError",
    "SensingRangeError",
    "SensorCompatible",
    "SimResult",
    "SolverError",
    "StraightBarrier",
    "TurnBarrier",
    "Unfiltered",
    "__version__",
    "advance",
    "build_filter",
    "filters",
    "lie_derivative",
    "load_scenario",
    "recommended_eps",
    "resolve",
    "simulate",
    "simulate_many",
    "step",
    "summarize",
]
