"""The summary of a run: what ``summary.json`` holds.

What a run measures step by step is decided by recorders (:mod:`safewing.sim.recorders`);
:func:`summarize` turns a result into the JSON-ready :class:`Summary` of ``summary.json``;
:func:`flat_summary` flattens it for tables (``sweep.csv``, ``stress.csv``, campaign ledgers).
"""

from __future__ import annotations

import math
from typing import Any, TypedDict

import numpy as np

from .results import SimResult

__all__ = ["NEAR_GOAL_M", "ON_TIME_FACTOR", "ON_TIME_SLACK_S", "Summary", "flat_summary", "summarize"]

#: The command components of per-component statistics, in ``u`` order.
COMPONENTS = ("v", "omega", "zeta")


#: ``ended_near_goal`` counts the aircraft that did not arrive and ended closer than this to their goal, m.
NEAR_GOAL_M = 200.0


class _RunSummary(TypedDict):
    """The keys of every run's summary."""

    scenario: str
    seed: int
    aircraft: int
    steps: int
    dt: float
    plant: str
    plant_aircraft: str | None
    plant_rate_hz: float | None
    d_safe_m: float
    sensing_range_m: float | str
    eps_m2: float | None
    margin_m: float | None
    min_separation_m: float | None
    min_barrier: float | None
    separation_violations: int
    pairs_below_d_safe: int
    actuator_violations: int
    fallback_steps: int
    infeasible_steps: int
    recovery_steps: int
    constrained_steps: int
    max_command_step: dict[str, float]
    bound_flips: dict[str, int]
    filter_bound_flips: dict[str, int]
    longest_filter_flip_streak: dict[str, int]
    longest_flip_streak: dict[str, int]
    max_neighbours: int | None
    arrivals: int
    arrived_fraction: float
    due_aircraft: int
    on_time_fraction: float | None
    delay_mean_s: float | None
    delay_p95_s: float | None
    delay_max_s: float | None
    path_stretch_mean: float | None
    constrained_time_mean_s: float
    throughput_per_hour: float
    stuck_aircraft: int
    stuck_groups: int | None
    stuck_group_aircraft: int | None
    departure_delay_mean_s: float | None
    departure_delay_max_s: float | None
    never_departed: int
    ended_near_goal: int | None
    aircraft_hours: float | None
    blocking_episodes: int | None
    blocking_per_aircraft_hour: float | None
    longest_blocking_s: float | None
    wall_time_s: float


class Summary(_RunSummary, total=False):
    """The summary of a run (``summary.json``), see :func:`summarize`; the ``tracks_`` keys only
    for a run with tracks (docs/robustness.md), the ``geofence`` keys only for a run with
    ``[[geofence]]`` tables (:class:`safewing.sim.recorders.GeofenceRecorder`)."""

    tracks_lost_close: int
    tracks_lost_close_m: float
    tracks_dropped: int
    tracks_mean_buffer_m: float
    geofence_violations: int
    min_geofence_distance_m: float | None
    min_geofence_distance_by_region_m: list
    geofence_constrained_steps: int
    geofence_infeasible_steps: int


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def summarize(result: SimResult) -> Summary:
    """The summary of a run (JSON-ready).

    Keys: ``min_separation_m``, ``min_barrier``, ``separation_violations`` (states with a pair
    closer than d_safe), ``pairs_below_d_safe`` (distinct pairs that ever were),
    ``actuator_violations`` (aircraft-steps outside the box), ``fallback_steps`` /
    ``infeasible_steps`` / ``recovery_steps`` / ``constrained_steps`` (aircraft-steps with that filter
    status; ``recovery``: the QP was infeasible and the aircraft flew the recovery command),
    ``max_command_step`` (largest per-step change of each command), ``bound_flips`` and
    ``longest_flip_streak`` (bound-to-bound command flips on consecutive steps),
    ``filter_bound_flips`` and ``longest_filter_flip_streak`` (those at steps where the clipped
    nominal command did not flip: the filter's own), ``max_neighbours`` (the most aircraft one
    aircraft sensed at once, over every step), ``eps_m2`` (the amplitude smoothing flown,
    resolved from ``"auto"``), ``margin_m`` (the robustness margin flown), ``steps``,
    ``aircraft``, ``dt``, ``seed``, ``wall_time_s``; the plant that flew: ``plant``
    (``"kinematic"`` or ``"jsbsim"``, the scenario's ``vehicle.model``), and for JSBSim
    ``plant_aircraft`` (``vehicle.jsbsim.aircraft``: a name or a folder) and ``plant_rate_hz``
    (the plant rate flown, ``round(rate_hz * dt) / dt``), both None on the kinematic plant; and
    liveness: ``arrivals`` and ``arrived_fraction`` (aircraft that reached their final waypoint),
    ``on_time_fraction`` (arrived within 1.5 x their direct flight time + 60 s after their requested entry, over the
    ``due_aircraft`` whose deadline falls within the run; None when none is due), ``delay_mean_s`` / ``delay_p95_s`` /
    ``delay_max_s`` (flight time minus direct flight time, arrived aircraft), ``path_stretch_mean``
    (path flown over route length), ``constrained_time_mean_s``, ``throughput_per_hour``,
    ``stuck_aircraft`` (ever counted stuck), ``stuck_groups`` and ``stuck_group_aircraft`` (the
    groups of ``safewing diagnose`` with two or more aircraft, coupled at the liveness recorder's
    once-a-second samples, and their aircraft, stuck or partners: docs/liveness.md "Stuck groups:
    the definitions"; None for a run recorded before they were measured), ``departure_delay_mean_s`` / ``_max_s`` (held
    spawns), ``never_departed``, ``ended_near_goal`` (aircraft that did not arrive and ended the
    run within :data:`NEAR_GOAL_M` of their goal: an orbit or a lock near the goal; None for a run
    recorded before it was measured), and blocking (docs/liveness.md): ``aircraft_hours`` (time in
    the airspace summed over the aircraft, h), ``blocking_episodes`` (sensed pairs with a barrier value
    below :data:`safewing.sim.recorders.BLOCKING_BARRIER_M` for at least
    :data:`safewing.sim.recorders.BLOCKING_TIME_S` without a break), ``blocking_per_aircraft_hour``
    (episodes over aircraft-hours; None without airborne time) and ``longest_blocking_s`` (None
    for a run recorded before blocking was measured).

    Parameters
    ----------
    result : SimResult

    Returns
    -------
    Summary
    """
    scenario = result.scenario
    stats = result.stats
    d_safe = scenario.barrier.d_safe
    finite_barrier = result.min_barrier[np.isfinite(result.min_barrier)]
    eps = scenario.barrier.eps
    margin = scenario.robustness.margin
    plant, plant_aircraft, plant_rate_hz = _plant(scenario)

    def per_component(values, kind=float):
        return {name: kind(v) for name, v in zip(COMPONENTS, np.asarray(values, dtype=float), strict=True)}

    summary = Summary(
        scenario=scenario.name,
        seed=result.seed,
        aircraft=len(scenario.aircraft),
        steps=result.steps,
        dt=scenario.sim.dt,
        plant=plant,
        plant_aircraft=plant_aircraft,
        plant_rate_hz=plant_rate_hz,
        d_safe_m=d_safe,
        sensing_range_m=scenario.sensing.range if math.isfinite(scenario.sensing.range) else "inf",
        eps_m2=float(eps) if not isinstance(eps, str) else None,
        margin_m=float(margin) if not isinstance(margin, str) else None,
        # None when there is no pair (a single aircraft): JSON has no infinity.
        min_separation_m=_finite_or_none(result.min_separation.min()),
        min_barrier=float(finite_barrier.min()) if finite_barrier.size else None,
        separation_violations=int(np.count_nonzero(result.min_separation < d_safe)),
        pairs_below_d_safe=int(stats["pairs_below_d_safe"]),
        actuator_violations=int(stats["actuator_violations"]),
        fallback_steps=int(stats["fallback_steps"]),
        infeasible_steps=int(stats["infeasible_steps"]),
        # 0 for a run recorded before the recovery existed.
        recovery_steps=int(stats.get("recovery_steps", 0)),
        constrained_steps=int(stats["constrained_steps"]),
        max_command_step=per_component(stats["max_command_step"]),
        bound_flips=per_component(stats["bound_flips"], int),
        filter_bound_flips=per_component(stats["filter_bound_flips"], int),
        longest_filter_flip_streak=per_component(stats["longest_filter_flip_streak"], int),
        longest_flip_streak=per_component(stats["longest_flip_streak"], int),
        # None for a run recorded before the neighbour recorder existed.
        max_neighbours=int(stats["max_neighbours"]) if "max_neighbours" in stats else None,
        **_liveness(stats, result.steps * scenario.sim.dt),  # type: ignore[typeddict-item]
        wall_time_s=round(float(result.wall_time_s), 3),
    )
    # A run with tracks (docs/robustness.md) says what they did; a run without has no such key.
    # A run with geofences (docs/geofences.md) measures them; a run without has no such key.
    for key in (
        "tracks_lost_close",
        "tracks_lost_close_m",
        "tracks_dropped",
        "tracks_mean_buffer_m",
        "geofence_violations",
        "min_geofence_distance_m",
        "min_geofence_distance_by_region_m",
        "geofence_constrained_steps",
        "geofence_infeasible_steps",
    ):
        if key in stats:
            summary[key] = stats[key]
    return summary


def _plant(scenario) -> tuple[str, str | None, float | None]:
    """``(plant, plant_aircraft, plant_rate_hz)`` of the scenario flown."""
    plant = scenario.plant
    if plant.model != "jsbsim":
        return plant.model, None, None
    config = plant.jsbsim
    return plant.model, config.aircraft, float(config.flown_rate_hz(scenario.sim.dt))


#: An aircraft is on time when it arrives within this factor of its direct flight time plus
#: ``ON_TIME_SLACK_S`` (the liveness issue's criterion).
ON_TIME_FACTOR = 1.5
ON_TIME_SLACK_S = 60.0


def _none_if_empty(values: np.ndarray, reduce) -> float | None:
    return float(reduce(values)) if values.size else None


def _liveness(stats: dict, duration: float) -> dict[str, Any]:
    """Arrival, delay and stuck figures from the liveness recorder's per-aircraft statistics."""
    arrived_at = np.asarray(stats["arrived_at_s"], dtype=float)
    spawned_at = np.asarray(stats["spawned_at_s"], dtype=float)
    requested = np.asarray(stats["requested_spawn_s"], dtype=float)
    direct = np.asarray(stats["direct_time_s"], dtype=float)
    arrived = ~np.isnan(arrived_at)
    flight = arrived_at[arrived] - spawned_at[arrived]
    delay = flight - direct[arrived]
    route = np.asarray(stats["route_length_m"], dtype=float)[arrived]
    stretch = np.asarray(stats["path_length_m"], dtype=float)[arrived] / np.maximum(route, 1e-9)
    departed = ~np.isnan(spawned_at)
    waited = spawned_at[departed] - requested[departed]
    count = len(arrived_at)
    # On time: arrived within the deadline; counted over the aircraft whose deadline falls
    # within the run (a flow's late entries could not be on time however they flew).
    deadline = requested + ON_TIME_FACTOR * direct + ON_TIME_SLACK_S
    due = deadline <= duration
    on_time = int(np.count_nonzero(due & arrived & (np.nan_to_num(arrived_at, nan=np.inf) <= deadline)))
    due_count = int(np.count_nonzero(due))
    return {
        "arrivals": int(np.count_nonzero(arrived)),
        "arrived_fraction": float(np.count_nonzero(arrived) / count) if count else 0.0,
        "due_aircraft": due_count,
        "on_time_fraction": float(on_time / due_count) if due_count else None,
        "delay_mean_s": _none_if_empty(delay, np.mean),
        "delay_p95_s": _none_if_empty(delay, lambda d: np.percentile(d, 95)),
        "delay_max_s": _none_if_empty(delay, np.max),
        "path_stretch_mean": _none_if_empty(stretch, np.mean),
        "constrained_time_mean_s": float(np.mean(stats["constrained_s"])) if count else 0.0,
        "throughput_per_hour": float(np.count_nonzero(arrived) / duration * 3600.0) if duration > 0 else 0.0,
        "stuck_aircraft": int(np.count_nonzero(np.asarray(stats["stuck_s"]) > 0)),
        "stuck_groups": int(stats["stuck_groups"]) if "stuck_groups" in stats else None,
        "stuck_group_aircraft": int(stats["stuck_group_aircraft"]) if "stuck_group_aircraft" in stats else None,
        "departure_delay_mean_s": _none_if_empty(waited, np.mean),
        "departure_delay_max_s": _none_if_empty(waited, np.max),
        "never_departed": int(np.count_nonzero(~departed)),
        "ended_near_goal": (
            int(np.count_nonzero(np.asarray(stats["final_goal_distance_m"]) < NEAR_GOAL_M))
            if "final_goal_distance_m" in stats
            else None
        ),
        **_blocking(stats),
    }


def _blocking(stats: dict) -> dict[str, Any]:
    """Blocking figures (None for the statistics of a run recorded before they existed)."""
    if "blocking_episodes" not in stats or "airborne_s" not in stats:
        keys = ("aircraft_hours", "blocking_episodes", "blocking_per_aircraft_hour", "longest_blocking_s")
        return dict.fromkeys(keys)
    hours = float(np.sum(stats["airborne_s"])) / 3600.0
    episodes = int(stats["blocking_episodes"])
    return {
        "aircraft_hours": hours,
        "blocking_episodes": episodes,
        "blocking_per_aircraft_hour": episodes / hours if hours > 0 else None,
        "longest_blocking_s": float(stats["longest_blocking_s"]),
    }


def flat_summary(summary: Summary | dict) -> dict[str, Any]:
    """One level of keys: ``max_command_step = {"v": ...}`` becomes ``max_command_step_v``.

    Parameters
    ----------
    summary : Summary or dict
    """
    flat: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            flat.update({f"{key}_{component}": item for component, item in value.items()})
        else:
            flat[key] = value
    return flat
