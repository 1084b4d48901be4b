"""safewing: collision avoidance for fixed-wing UAV fleets with limited range sensing.

Control barrier functions built from an evading manoeuvre (``h_turn``, ``h_straight``), the
sensor-compatible transform of Squires et al. (ICRA 2021) that keeps the safety guarantee with a
range-limited sensor, decentralised quadratic-program safety filters, and a simulator.

The curated API is below; everything else lives in its module (``safewing.filters.qp``,
``safewing.scenarios.build``, ``safewing.metrics``, ``safewing.runs``, ...). The extension tier,
for people who add steppers, recorders, methods or executors, is :mod:`safewing.sim`,
:mod:`safewing.methods`, :mod:`safewing.executors` and :mod:`safewing.scenarios.registry`.

``import safewing`` is light: the names load from their modules when first used (a module
``__getattr__``), so importing the package compiles nothing, imports neither numpy's heavy
neighbours nor numba, and changes no setting of the process.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .errors import (
    ParameterError,
    RunFolderError,
    SafewingError,
    ScenarioError,
    SensingRangeError,
    SolverError,
)

if TYPE_CHECKING:  # the names a type checker and a reader see; loaded lazily below
    from . import filters
    from .alpha import Cubic, Linear
    from .barriers import ManeuverBarrier, PairBarrier, SensorCompatible, StraightBarrier, TurnBarrier, lie_derivative
    from .barriers.turn import recommended_eps
    from .controllers import Controller, HeadingController, PointController
    from .dynamics import FixedWingLimits, step
    from .filters import FilterResult, FilterStatus, SafetyFilter, SafetyFilterLike, Unfiltered
    from .metrics import Summary, summarize
    from .results import SimResult
    from .scenarios import Scenario, load_scenario
    from .scenarios.build import Plan, build_filter, plan, resolve
    from .sim import Recorder, advance, fly, simulate, simulate_many

#: Where each lazily loaded name lives (module relative to the package).
_HOMES: dict[str, str] = {
    "Cubic": "alpha",
    "Linear": "alpha",
    "ManeuverBarrier": "barriers",
    "PairBarrier": "barriers",
    "SensorCompatible": "barriers",
    "StraightBarrier": "barriers",
    "TurnBarrier": "barriers",
    "lie_derivative": "barriers",
    "recommended_eps": "barriers.turn",
    "Controller": "controllers",
    "HeadingController": "controllers",
    "PointController": "controllers",
    "FixedWingLimits": "dynamics",
    "step": "dynamics",
    "FilterResult": "filters",
    "FilterStatus": "filters",
    "SafetyFilter": "filters",
    "SafetyFilterLike": "filters",
    "Unfiltered": "filters",
    "Summary": "metrics",
    "summarize": "metrics",
    "SimResult": "results",
    "Scenario": "scenarios",
    "load_scenario": "scenarios",
    "Plan": "scenarios.build",
    "build_filter": "scenarios.build",
    "plan": "scenarios.build",
    "resolve": "scenarios.build",
    "Recorder": "sim",
    "advance": "sim",
    "fly": "sim",
    "simulate": "sim",
    "simulate_many": "sim",
}

#: Subpackages reachable as attributes (``sw.filters.STATUS_NAMES``).
_SUBPACKAGES = ("filters",)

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
    "Plan",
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
    "Summary",
    "TurnBarrier",
    "Unfiltered",
    "__version__",
    "advance",
    "build_filter",
    "filters",
    "fly",
    "lie_derivative",
    "load_scenario",
    "plan",
    "recommended_eps",
    "resolve",
    "simulate",
    "simulate_many",
    "step",
    "summarize",
]


def __getattr__(name: str) -> Any:
    """Load a curated name from its module the first time it is used (then it is a plain attribute)."""
    if name in _HOMES:
        value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'safewing' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
