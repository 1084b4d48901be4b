"""Scenario -> objects: the one place a :class:`Scenario` becomes barriers, filters and controllers.

:func:`resolve` turns every derived setting into numbers once (``barrier.eps = "auto"`` becomes
the m^2 value of :func:`safewing.barriers.turn.recommended_eps` for the scenario's dt and range),
so the scenario a run records is the scenario it flew: re-running a run folder's
``scenario.toml`` gives the same result even if the rule changes later. The builders take a
resolved scenario (they resolve an unresolved one themselves) and look kinds up in the
registries of :mod:`safewing.scenarios.registry`.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..barriers import PairBarrier, SensorCompatible
from ..barriers.turn import recommended_eps
from ..filters import SafetyFilter
from .registry import ALPHAS, BARRIERS, CONTROLLERS
from .schema import Scenario

__all__ = ["build_alpha", "build_barrier", "build_controller", "build_filter", "resolve"]


def resolve(scenario: Scenario) -> Scenario:
    """The same scenario with every ``"auto"`` replaced by the number it stands for.

    Only ``barrier.eps`` is derived today: ``"auto"`` becomes ``recommended_eps`` of the turn
    barrier at ``sim.dt`` and the sensing range (unlimited when the barrier is not sensor
    compatible), and 0 for barrier kinds other than ``"turn"`` (no amplitude to smooth).
    A resolved scenario is returned unchanged (the same object).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Scenario
        With numbers only (what a run folder records).
    """
    config = scenario.barrier
    if config.eps != "auto":
        return scenario
    if config.kind != "turn":
        return replace(scenario, barrier=replace(config, eps=0.0))
    plain = BARRIERS.build("turn", replace(scenario, barrier=replace(config, eps=0.0)))
    sensing = scenario.sensing.range if config.sensor_compatible else math.inf
    return replace(scenario, barrier=replace(config, eps=recommended_eps(plain, scenario.sim.dt, sensing)))


def build_barrier(scenario: Scenario) -> PairBarrier:
    """The pair barrier a scenario describes: its kind's barrier, wrapped into ``h~`` when asked.

    The sensor-compatible wrapper applies to barriers that have a sensing bound (the turn
    barrier's ``xi_for_range``); with an unlimited range ``h~ = h`` and the plain barrier is used.
    """
    scenario = resolve(scenario)
    barrier = BARRIERS.build(scenario.barrier.kind, scenario)
    if scenario.barrier.sensor_compatible and scenario.barrier.kind == "turn" and not scenario.sensing.unlimited:
        return SensorCompatible(barrier, sensing_range=scenario.sensing.range, beta=scenario.barrier.beta)
    return barrier


def build_alpha(scenario: Scenario):
    """The class-K function of a scenario (``[alpha] kind`` and ``gain``)."""
    return ALPHAS.build(scenario.alpha.kind, scenario.alpha.gain)


def build_filter(scenario: Scenario) -> SafetyFilter:
    """The safety filter of a scenario.

    Parameters
    ----------
    scenario : Scenario
        Resolved or not (``"auto"`` values are resolved here).

    Returns
    -------
    SafetyFilter
        Its barrier (``h~`` around the plain barrier when ``barrier.sensor_compatible``), class-K
        function, limits, mode, sensing range, metric and nominal clipping.
    """
    return SafetyFilter(
        build_barrier(scenario),
        alpha=build_alpha(scenario),
        limits=scenario.vehicle,
        mode=scenario.filter.mode,
        sensing_range=scenario.sensing.range,
        weights=scenario.filter.weights,
        clip_nominal=scenario.filter.clip_nominal,
    )


def build_controller(scenario: Scenario):
    """The nominal controller of a scenario (``[nominal] kind``)."""
    return CONTROLLERS.build(scenario.nominal.kind, scenario)
