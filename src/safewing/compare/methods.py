"""The methods the harness compares, one class each, and the registry :data:`METHODS`.

=================  ===========================================================================
``safewing``        the product defaults: ``barrier.eps = "auto"``, ``filter.weights = "range"``,
                    ``filter.clip_nominal = true`` (whatever the scenario file says)
``safewing-paper``  the paper's settings: ``barrier.eps = 0``, ``filter.weights = "identity"``,
                    ``filter.clip_nominal = false``, ``nominal.layer_spacing = 0``
``unfiltered``      the nominal commands clipped to the box (:class:`safewing.Unfiltered`)
``orca``            RVO2's ORCA projected onto the fixed-wing limits (:mod:`.orca`)
``orca-native``     holonomic ORCA, the peer as it is (:mod:`.orca`)
``mvp``             BlueSky's Modified Voltage Potential, run inside BlueSky (:mod:`.mvp`)
=================  ===========================================================================

The safewing methods and ``orca`` go through :func:`safewing.simulate` itself (a safewing
method's run *is* a direct ``simulate`` of the scenario with its settings); ``orca-native`` and
``mvp`` have their own dynamics and go through :func:`safewing.compare.base.fly` or BlueSky,
measured by the same recorders.
"""

from __future__ import annotations

from dataclasses import replace

from ..errors import ParameterError
from ..filters import Unfiltered
from ..scenarios import Scenario
from ..scenarios.build import resolve
from ..sim import simulate
from .base import MethodRun, comparison_recorders, fly, method_run, record_every_for
from .orca import OrcaFilter, OrcaSettings, native_stepper, orca_available

__all__ = [
    "METHODS",
    "OrcaMethod",
    "OrcaNativeMethod",
    "SafewingMethod",
    "UnfilteredMethod",
    "get_method",
    "with_settings",
]


def with_settings(scenario: Scenario, eps, weights: str, clip_nominal: bool, level: bool = False) -> Scenario:
    """The scenario with the barrier smoothing and filter settings replaced (and, ``level``, the
    altitude layers of the nominal off), resolved."""
    barrier = replace(scenario.barrier, eps=eps)
    config = replace(scenario.filter, weights=weights, clip_nominal=clip_nominal)
    nominal = replace(scenario.nominal, layer_spacing=0.0) if level else scenario.nominal
    return resolve(replace(scenario, barrier=barrier, filter=config, nominal=nominal))


class SafewingMethod:
    """safewing's decentralised filter with given settings, flown by :func:`safewing.simulate`."""

    def __init__(self, name: str, description: str, eps, weights: str, clip_nominal: bool, level: bool = False):
        self.name, self.description = name, description
        self.eps, self.weights, self.clip_nominal, self.level = eps, weights, clip_nominal, level

    def available(self) -> str | None:
        return None

    def scenario_for(self, scenario: Scenario) -> Scenario:
        """The scenario as this method flies it."""
        return with_settings(scenario, self.eps, self.weights, self.clip_nominal, self.level)

    def run(self, scenario: Scenario) -> MethodRun:
        flown = self.scenario_for(scenario)
        result = simulate(flown, record_every=record_every_for(flown), recorders=comparison_recorders())
        notes = f"eps={flown.barrier.eps:.4g} m^2, weights={self.weights}, clip_nominal={self.clip_nominal}"
        return method_run(self.name, result, notes)


class UnfilteredMethod:
    """The nominal commands clipped to the box."""

    name = "unfiltered"
    description = "nominal flight, no collision avoidance (safewing.Unfiltered)"

    def available(self) -> str | None:
        return None

    def run(self, scenario: Scenario) -> MethodRun:
        scenario = resolve(scenario)
        result = simulate(
            scenario,
            safety_filter=Unfiltered(scenario.vehicle),
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        return method_run(self.name, result)


class OrcaMethod:
    """ORCA projected onto the fixed-wing limits (:class:`~safewing.compare.orca.OrcaFilter`)."""

    name = "orca"
    description = "RVO2 ORCA (pyrvo), velocities projected onto the fixed-wing limits"

    def __init__(self, settings: OrcaSettings | None = None):
        self.settings = settings or OrcaSettings()

    def available(self) -> str | None:
        return orca_available()

    def run(self, scenario: Scenario) -> MethodRun:
        scenario = resolve(scenario)
        result = simulate(
            scenario,
            safety_filter=OrcaFilter(scenario, self.settings),
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        s = self.settings
        reach = s.neighbours_within(scenario)
        notes = f"radius={s.radius(scenario):g} m, tau={s.time_horizon:g} s, neighbours<={reach:g} m"
        return method_run(self.name, result, notes)


class OrcaNativeMethod(OrcaMethod):
    """Holonomic ORCA (:func:`~safewing.compare.orca.native_stepper`)."""

    name = "orca-native"
    description = "RVO2 ORCA (pyrvo), holonomic agents (no fixed-wing limits)"

    def run(self, scenario: Scenario) -> MethodRun:
        scenario = resolve(scenario)
        result = fly(
            scenario,
            native_stepper(scenario, self.settings),
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        s = self.settings
        notes = f"holonomic; radius={s.radius(scenario):g} m, tau={s.time_horizon:g} s"
        return method_run(self.name, result, notes)


def _mvp():
    from .mvp import MvpMethod

    return MvpMethod()


#: name -> factory of a fresh method object.
METHODS = {
    "safewing": lambda: SafewingMethod(
        "safewing", "safewing, product defaults (eps auto, range weights, clipped nominal)", "auto", "range", True
    ),
    "safewing-paper": lambda: SafewingMethod(
        "safewing-paper",
        "safewing, the paper's settings (eps 0, identity weights, unclipped nominal, level flight)",
        0.0,
        "identity",
        False,
        True,
    ),
    "unfiltered": UnfilteredMethod,
    "orca": OrcaMethod,
    "orca-native": OrcaNativeMethod,
    "mvp": _mvp,
}


def get_method(name: str):
    """A fresh method object by name."""
    if name not in METHODS:
        raise ParameterError(f"--methods: expected names from {', '.join(METHODS)}, got {name!r}")
    return METHODS[name]()
