"""The one registry of who avoids, ``METHODS``, and safewing's own methods.

==================  =======================================================================
``scenario``        the scenario's own filter, as the file sets it (a campaign's default: exactly
                    what :func:`safewing.simulate` of the scenario flies)
``safewing``        the product defaults: ``barrier.eps = "auto"``, ``filter.weights = "range"``,
                    ``filter.clip_nominal = true``, ``filter.fallback`` the mode's default
                    (whatever the scenario file says)
``safewing-paper``  the paper's settings: ``barrier.eps = 0``, ``filter.weights = "identity"``,
                    ``filter.clip_nominal = false``, ``filter.fallback = "hold"``,
                    ``nominal.layer_spacing = 0``, ``nominal.approach = "direct"``
``unfiltered``      the nominal commands clipped to the box (:class:`safewing.Unfiltered`)
``orca``            RVO2's ORCA projected onto the fixed-wing limits (:mod:`safewing.methods.orca`)
``orca-native``     holonomic ORCA, the peer as it is (:mod:`safewing.methods.orca`)
``mvp``             BlueSky's Modified Voltage Potential, run inside BlueSky (:mod:`safewing.methods.mvp`)
==================  =======================================================================

The comparison (``safewing compare --methods``) and campaigns (a variant's ``method``) both
take these names (:data:`METHODS`). The safewing methods and ``orca`` go through
:func:`safewing.simulate` itself (a safewing method's run *is* a direct ``simulate`` of the
scenario with its settings); ``orca-native`` and ``mvp`` have their own dynamics and go through
:func:`safewing.methods.base.fly` or BlueSky, measured by the same recorders. A new method is
one class with the :class:`~safewing.methods.base.Method` protocol and one entry here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from ..errors import ParameterError
from ..filters import Unfiltered
from ..scenarios import Scenario
from ..scenarios.build import resolve
from ..sim import simulate
from .base import Method, MethodRun, comparison_recorders, method_run, record_every_for
from .orca import OrcaMethod, OrcaNativeMethod

__all__ = [
    "METHODS",
    "SCENARIO_METHOD",
    "SafewingMethod",
    "ScenarioMethod",
    "UnfilteredMethod",
    "get_method",
    "with_settings",
]

#: The name of the scenario's own filter: a campaign job's default method, which its key leaves out.
SCENARIO_METHOD = "scenario"


def with_settings(
    scenario: Scenario, eps, weights: str, clip_nominal: bool, level: bool = False, fallback: str | None = None
) -> Scenario:
    """The scenario with the barrier smoothing and filter settings replaced (and, ``level``, the
    paper's nominal: altitude layers off, its own turn near the goal), resolved.

    Parameters
    ----------
    scenario : Scenario
    eps : float or "auto"
        ``barrier.eps``, m^2.
    weights : str
        ``filter.weights``.
    clip_nominal : bool
        ``filter.clip_nominal``.
    level : bool
        True: ``nominal.layer_spacing = 0`` (level flight) and ``nominal.approach = "direct"``.
    fallback : str, optional
        ``filter.fallback``; None: the scenario's; ``"default"``: the mode's default.
    """
    barrier = replace(scenario.barrier, eps=eps)
    config = replace(scenario.filter, weights=weights, clip_nominal=clip_nominal)
    if fallback is not None:
        config = replace(config, fallback=None if fallback == "default" else fallback)
    nominal = replace(scenario.nominal, layer_spacing=0.0, approach="direct") if level else scenario.nominal
    return resolve(replace(scenario, barrier=barrier, filter=config, nominal=nominal))


class ScenarioMethod:
    """The scenario's own filter, as its file sets it, flown by :func:`safewing.simulate`."""

    name = SCENARIO_METHOD
    description = "safewing, the scenario's own filter and settings (a campaign's default)"

    def available(self) -> str | None:
        return None

    def refuses(self, scenario: Scenario) -> str | None:
        return None

    def run(self, scenario: Scenario) -> MethodRun:
        flown = resolve(scenario)
        result = simulate(flown, record_every=record_every_for(flown), recorders=comparison_recorders())
        config = flown.filter
        notes = f"eps={flown.barrier.eps:.4g} m^2, weights={config.weights}, clip_nominal={config.clip_nominal}"
        return method_run(self.name, result, notes)


class SafewingMethod:
    """safewing's decentralised filter with given settings, flown by :func:`safewing.simulate`.

    Parameters
    ----------
    name, description : str
    eps, weights, clip_nominal, level, fallback
        As for :func:`with_settings`.
    """

    def __init__(
        self,
        name: str,
        description: str,
        eps,
        weights: str,
        clip_nominal: bool,
        level: bool = False,
        fallback: str | None = None,
    ):
        self.name, self.description = name, description
        self.eps, self.weights, self.clip_nominal, self.level = eps, weights, clip_nominal, level
        self.fallback = fallback

    def available(self) -> str | None:
        return None

    def refuses(self, scenario: Scenario) -> str | None:
        return None

    def scenario_for(self, scenario: Scenario) -> Scenario:
        """The scenario as this method flies it."""
        return with_settings(scenario, self.eps, self.weights, self.clip_nominal, self.level, self.fallback)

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

    def refuses(self, scenario: Scenario) -> str | None:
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


def _mvp() -> Method:
    from .mvp import MvpMethod  # BlueSky's bridge is imported only when MVP is asked for

    return MvpMethod()


#: name -> factory of a fresh method object (:class:`~safewing.methods.base.Method`).
METHODS: dict[str, Callable[[], Method]] = {
    SCENARIO_METHOD: ScenarioMethod,
    "safewing": lambda: SafewingMethod(
        "safewing",
        "safewing, product defaults (eps auto, range weights, clipped nominal, recovery)",
        "auto",
        "range",
        True,
        fallback="default",
    ),
    "safewing-paper": lambda: SafewingMethod(
        "safewing-paper",
        "safewing, the paper's settings (eps 0, identity weights, unclipped nominal, hold, level flight)",
        0.0,
        "identity",
        False,
        True,
        fallback="hold",
    ),
    "unfiltered": UnfilteredMethod,
    "orca": OrcaMethod,
    "orca-native": OrcaNativeMethod,
    "mvp": _mvp,
}


def get_method(name: str) -> Method:
    """A fresh method object by name.

    Parameters
    ----------
    name : str
        A key of :data:`METHODS`.

    Raises
    ------
    ParameterError
        ``name`` is not a key of :data:`METHODS`.
    """
    if not isinstance(name, str) or name not in METHODS:
        raise ParameterError(f"method: expected one of {', '.join(map(repr, METHODS))}, got {name!r}")
    return METHODS[name]()
