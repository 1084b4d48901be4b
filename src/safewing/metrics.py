"""Recorders (what a run measures, step by step) and the summary of a run.

A recorder sees every step of :func:`safewing.sim.simulate`: :meth:`Recorder.start` once with
the run's :class:`RunInfo`, :meth:`Recorder.record` with each :class:`StepData` (the state before
the step, the nominal command and the filter's result), and :meth:`Recorder.finish` with the
final state; it returns a :class:`RecorderOutput` (arrays and scalar statistics). The simulator's
own arrays come from the built-in recorders below; a new per-step quantity (active rows for a
replay, arrivals, sensor errors) is a new recorder passed to ``simulate(..., recorders=[...])``,
not an edit of the loop. Its arrays land in ``SimResult.extras`` as ``"name.key"``.

:func:`summarize` turns a result into the JSON-ready :class:`Summary` of ``summary.json``;
:func:`flat_summary` flattens it for tables (``sweep.csv``, ``stress.csv``, campaign ledgers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, TypedDict, runtime_checkable

import numpy as np

from .dynamics import FixedWingLimits
from .errors import ParameterError
from .filters import FALLBACK, INFEASIBLE, OPTIMAL
from .missions import Missions
from .results import SimResult, neighbour_dtype
from .scenarios import Scenario
from .sensing import nearest_distance

__all__ = [
    "COMPONENTS",
    "CommandRecorder",
    "FilterRecorder",
    "LivenessRecorder",
    "Recorder",
    "RecorderOutput",
    "RunInfo",
    "SeparationRecorder",
    "StepData",
    "StepResult",
    "Summary",
    "TrajectoryRecorder",
    "default_recorders",
    "flat_summary",
    "summarize",
]

COMPONENTS = ("v", "omega", "zeta")


@dataclass(frozen=True)
class RunInfo:
    """What a recorder knows of a run before it starts (``missions`` is updated as it runs).

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario being flown.
    count : int
        Number of aircraft ``N``.
    steps : int
        Number of steps ``T``.
    dt : float
        Step, s.
    record_every : int
        States and commands are recorded every this many steps.
    limits : FixedWingLimits
        The actuator box.
    missions : Missions or None
        The fleet's missions (goals, who is in the airspace, arrivals), updated every step.
    cruise_speed : float or ndarray (N,)
        The speed direct flight is timed at, m/s (one per aircraft when they differ).
    """

    scenario: Scenario
    count: int
    steps: int
    dt: float
    record_every: int
    limits: FixedWingLimits
    missions: Missions | None = None
    cruise_speed: float | np.ndarray = 20.0

    @property
    def d_safe(self) -> float:
        """Safe distance D_s of the scenario, m."""
        return self.scenario.barrier.d_safe

    @property
    def recorded_steps(self) -> range:
        """The steps whose state and commands are recorded (every ``record_every``)."""
        return range(0, self.steps, self.record_every)


@runtime_checkable
class StepResult(Protocol):
    """What every step engine reports: :class:`~safewing.filters.FilterResult` (the reference
    pipeline) and the compiled engine's result both meet it."""

    @property
    def u(self) -> np.ndarray: ...

    @property
    def status(self) -> np.ndarray: ...

    @property
    def pairs(self) -> np.ndarray: ...

    @property
    def h(self) -> np.ndarray: ...

    @property
    def min_barrier(self) -> float: ...

    def neighbour_counts(self, count: int) -> np.ndarray: ...


@dataclass(frozen=True)
class StepData:
    """One step as the recorders see it: the state before the step and what was decided.

    ``active`` marks the aircraft in the airspace (None: all of them). ``min_separation`` and
    ``close_pairs`` are given when the engine measured them on the way (the compiled engine's
    cell list), else None and the separation recorder measures them.

    Attributes
    ----------
    k : int
        Step index, from 0.
    t : float
        Time at the start of the step, s.
    states : ndarray (N, 4)
        States before the step.
    u_hat : ndarray (N, 3)
        Nominal commands.
    result : StepResult
        The safety filter's answer (commands, statuses, sensed pairs).
    active : ndarray (N,) bool or None
        Aircraft in the airspace (None: all).
    min_separation : float or None
        Smallest distance in the airspace at ``states``, when the engine measured it, m.
    close_pairs : ndarray (C, 2) int or None
        Pairs closer than D_s at ``states``, when the engine listed them.
    """

    k: int
    t: float
    states: np.ndarray
    u_hat: np.ndarray
    result: StepResult
    active: np.ndarray | None = None
    min_separation: float | None = None
    close_pairs: np.ndarray | None = None


@dataclass
class RecorderOutput:
    """Arrays (saved in ``trajectory.npz``) and scalar statistics (JSON-ready) of a recorder.

    Attributes
    ----------
    arrays : dict of str to ndarray
        Keyed by name; the simulator stores them as ``"recorder.key"``.
    stats : dict of str to object
        JSON-ready numbers.
    """

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Recorder(Protocol):
    """A per-step measurement of a run (see the module docstring)."""

    name: str

    def start(self, info: RunInfo) -> None:
        """Prepare for a run (allocate arrays for ``info.steps`` steps).

        Parameters
        ----------
        info : RunInfo
            The run's scenario, size and recording stride.
        """
        ...

    def record(self, step: StepData) -> None:
        """Measure one step (called once per step, before the state is advanced).

        Parameters
        ----------
        step : StepData
            The state before the step, the nominal command and the filter's result.
        """
        ...

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        """End the run and hand over what was measured.

        Parameters
        ----------
        final_states : ndarray (N, 4)
            The state after the last step.

        Returns
        -------
        RecorderOutput
            Arrays (into ``SimResult`` or its ``extras``) and scalar statistics.
        """
        ...


class TrajectoryRecorder:
    """States, commands and sensed pairs at the recorded steps (and the final state)."""

    name = "trajectory"

    def start(self, info: RunInfo) -> None:
        recorded = info.recorded_steps
        self.every = info.record_every
        self.dt = info.dt
        self.steps = info.steps
        self.recorded = recorded
        self.states = np.empty((len(recorded) + 1, info.count, 4))
        self.u_nominal = np.empty((len(recorded), info.count, 3))
        self.u_safe = np.empty((len(recorded), info.count, 3))
        self.pair_log: list[np.ndarray] = []

    def record(self, step: StepData) -> None:
        if step.k % self.every:
            return
        n = step.k // self.every
        self.states[n], self.u_nominal[n], self.u_safe[n] = step.states, step.u_hat, step.result.u
        pairs = step.result.pairs
        if len(pairs):
            self.pair_log.append(np.column_stack([np.full(len(pairs), step.k), pairs]).astype(np.int32))

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        self.states[-1] = final_states
        times = np.append(np.array(self.recorded, dtype=float) * self.dt, self.steps * self.dt)
        pairs = np.concatenate(self.pair_log) if self.pair_log else np.empty((0, 3), dtype=np.int32)
        arrays = {
            "times": times,
            "states": self.states,
            "u_nominal": self.u_nominal,
            "u_safe": self.u_safe,
            "sensed_pairs": pairs,
        }
        return RecorderOutput(arrays)


class SeparationRecorder:
    """Smallest 3-D distance in the fleet at every state, and the distinct pairs below D_s."""

    name = "separation"

    def start(self, info: RunInfo) -> None:
        self.d_safe = info.d_safe
        self.values = np.empty(info.steps + 1)
        self.close_pairs: set[tuple[int, int]] = set()

    def _measure(self, k: int, states: np.ndarray, active: np.ndarray | None) -> None:
        if active is None:
            distance, close = nearest_distance(states, self.d_safe)
        else:
            ids = np.flatnonzero(active)
            distance, close = nearest_distance(states[ids], self.d_safe)
            close = ids[close]
        self.close_pairs.update(map(tuple, close.tolist()))
        self.values[k] = distance

    def record(self, step: StepData) -> None:
        self.last_active = step.active
        if step.min_separation is not None and step.close_pairs is not None:
            self.close_pairs.update(map(tuple, step.close_pairs.tolist()))
            self.values[step.k] = step.min_separation
            return
        self._measure(step.k, step.states, step.active)

    def measured_final(self, distance: float, close: np.ndarray) -> None:
        """Take the final state's separation from an engine that measured it (then ``finish``
        does not measure again)."""
        self.values[-1] = distance
        self.close_pairs.update(map(tuple, close.tolist()))
        self.final_given = True

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        if not getattr(self, "final_given", False):
            self._measure(len(self.values) - 1, final_states, getattr(self, "last_active", None))
        return RecorderOutput({"min_separation": self.values}, {"pairs_below_d_safe": len(self.close_pairs)})


class FilterRecorder:
    """The smallest barrier at every step; statuses and neighbour counts at the recorded steps.

    The status counts of the summary (fallback, infeasible, constrained aircraft-steps) are
    summed over every step as the run goes, so memory does not grow with ``N x T`` unless
    ``record_every = 1``.
    """

    name = "filter"

    def start(self, info: RunInfo) -> None:
        self.count = info.count
        self.every = info.record_every
        recorded = len(info.recorded_steps)
        self.status = np.empty((recorded, info.count), dtype=np.int8)
        self.neighbours = np.empty((recorded, info.count), dtype=neighbour_dtype(info.count))
        self.min_barrier = np.empty(info.steps)
        self.counts = np.zeros(4, dtype=np.int64)

    def record(self, step: StepData) -> None:
        out = step.result
        self.min_barrier[step.k] = out.min_barrier
        self.counts += np.bincount(out.status, minlength=4)[:4]
        if step.k % self.every == 0:
            n = step.k // self.every
            self.status[n] = out.status
            self.neighbours[n] = out.neighbour_counts(self.count)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        stats = {
            "fallback_steps": int(self.counts[FALLBACK]),
            "infeasible_steps": int(self.counts[INFEASIBLE]),
            "constrained_steps": int(self.counts[OPTIMAL]),
        }
        arrays: dict[str, np.ndarray] = {
            "status": self.status,
            "neighbours": self.neighbours,
            "min_barrier": self.min_barrier,
        }
        return RecorderOutput(arrays, stats)


class CommandRecorder:
    """Every-step command statistics: largest per-step change and bound-to-bound flips.

    A flip is a change from (within 1% of the range of) one bound to the other in one step; the
    filter's own flips are those at steps where the clipped nominal command did not flip.
    """

    name = "commands"

    def start(self, info: RunInfo) -> None:
        count = info.count
        self.lower, self.upper = info.limits.lower, info.limits.upper
        self.span = self.upper - self.lower
        self.previous: np.ndarray | None = None
        self.previous_nominal: np.ndarray | None = None
        self.max_step = np.zeros(3)
        self.flips = np.zeros(3, dtype=np.int64)
        self.filter_flips = np.zeros(3, dtype=np.int64)
        self.streak = np.zeros((count, 3), dtype=np.int64)
        self.longest = np.zeros(3, dtype=np.int64)
        self.filter_streak = np.zeros((count, 3), dtype=np.int64)
        self.filter_longest = np.zeros(3, dtype=np.int64)
        self.actuator_violations = 0

    def record(self, step: StepData) -> None:
        u, u_hat = step.result.u, step.u_hat
        self.actuator_violations += int(np.count_nonzero((u < self.lower - 1e-9) | (u > self.upper + 1e-9)))
        nominal = np.clip(u_hat, self.lower, self.upper)
        if self.previous is not None:
            change = np.abs(u - self.previous)
            np.maximum(self.max_step, change.max(axis=0), out=self.max_step)
            flip = change >= 0.98 * self.span
            self.flips += flip.sum(axis=0)
            nominal_flip = np.abs(nominal - self.previous_nominal) >= 0.98 * self.span
            own = flip & ~nominal_flip
            self.filter_flips += own.sum(axis=0)
            self.filter_streak = np.where(own, self.filter_streak + 1, 0)
            np.maximum(self.filter_longest, self.filter_streak.max(axis=0), out=self.filter_longest)
            self.streak = np.where(flip, self.streak + 1, 0)
            np.maximum(self.longest, self.streak.max(axis=0), out=self.longest)
        self.previous = u
        self.previous_nominal = nominal

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        return RecorderOutput(
            stats={
                "max_command_step": self.max_step.copy(),
                "bound_flips": self.flips.copy(),
                "filter_bound_flips": self.filter_flips.copy(),
                "longest_filter_flip_streak": self.filter_longest.copy(),
                "longest_flip_streak": self.longest.copy(),
                "actuator_violations": self.actuator_violations,
            }
        )


class LivenessRecorder:
    """Whether aircraft get where they are going: arrivals, delays, path stretch, stuck aircraft.

    Per aircraft (saved as statistics, arrays of N): ``spawned_at_s``, ``arrived_at_s`` (first
    arrival at the final waypoint; NaN if never), ``route_length_m`` (from the start through the
    waypoints to the goal's arrival sphere), ``direct_time_s`` (that over the cruise speed),
    ``path_length_m`` (flown until the arrival; NaN if never),
    ``constrained_s`` (time with an active barrier row), ``stuck_s`` (time counted stuck: not
    arrived and less than ``mission.stuck_progress_m`` closer to its waypoint over
    ``mission.stuck_window_s``).

    The test runs once a second (every ``round(1 / dt)`` steps): at each such sample an aircraft
    in the airspace for a whole window, not arrived, that came less than ``stuck_progress_m``
    closer to its waypoint than it was one window earlier is counted stuck for the sample's
    period. With ``trace=True`` (off in :func:`default_recorders`, whose outputs it leaves
    unchanged) the recorder also hands over the samples themselves, as arrays
    (``SimResult.extras["liveness.key"]`` when passed in ``simulate(..., recorders=[...])``), S
    being the number of samples:

    ``sample_steps`` (S,) int64
        Step of each sample.
    ``goal_distance_m`` (S, N)
        Distance of each aircraft to its current waypoint at the sample, m (the distance the
        test compares).
    ``stuck`` (S, N) bool
        Counted stuck at the sample: ``stuck.sum(axis=0) * sample_period_s`` is ``stuck_s``.

    and the statistic ``sample_period_s``.

    Parameters
    ----------
    trace : bool
        Also hand over the per-sample distances and stuck flags.

    Examples
    --------
    >>> import safewing as sw
    >>> scenario = sw.load_scenario("head-on", ["sim.duration=3.0"])
    >>> result = sw.simulate(scenario, record_every=100, recorders=[LivenessRecorder(trace=True)])
    >>> result.extras["liveness.stuck"].shape, result.stats["liveness.sample_period_s"]
    ((3, 2), 1.0)
    """

    name = "liveness"

    def __init__(self, trace: bool = False):
        if not isinstance(trace, bool):
            raise ParameterError(f"trace: expected True or False, got {trace!r}")
        self.trace = trace

    def start(self, info: RunInfo) -> None:
        self.missions = info.missions
        count = info.count
        self.dt = info.dt
        self.count = count
        self.cruise = info.cruise_speed
        self.path = np.zeros(count)
        self.constrained = np.zeros(count)
        self.stuck = np.zeros(count)
        self.previous: np.ndarray | None = None
        mission = info.scenario.mission
        self.sample_every = max(1, int(round(1.0 / info.dt)))  # distance to goal once a second
        self.window = max(1, int(round(mission.stuck_window_s)))
        self.progress = mission.stuck_progress_m
        self.history: list[np.ndarray] = []
        self.start_positions = info.scenario.initial_states()[:, [0, 1, 3]]
        self.arrival_radius = mission.arrival_radius
        self.path_at_arrival = np.full(count, np.nan)
        self.trace_steps: list[int] = []
        self.trace_distance: list[np.ndarray] = []
        self.trace_stuck: list[np.ndarray] = []

    def record(self, step: StepData) -> None:
        p = step.states[:, [0, 1, 3]]
        active = np.ones(self.count, dtype=bool) if step.active is None else step.active
        if self.previous is not None:
            self.path += np.where(active, np.linalg.norm(p - self.previous, axis=1), 0.0)
        self.previous = p
        if self.missions is not None:
            new = ~np.isnan(self.missions.arrived_at) & np.isnan(self.path_at_arrival)
            self.path_at_arrival[new] = self.path[new]
        self.constrained += np.where(active & (step.result.status == OPTIMAL), self.dt, 0.0)
        if step.k % self.sample_every or self.missions is None:
            return
        distance = np.linalg.norm(p - self.missions.goals, axis=1)
        self.history.append(distance)
        stuck = np.zeros(self.count, dtype=bool)
        if len(self.history) > self.window:
            old = self.history.pop(0)
            # Stuck: in the airspace for the whole window, not arrived, too little progress.
            flying = step.t - self.missions.spawned_at >= self.window * self.sample_every * self.dt
            waiting = active & np.isnan(self.missions.arrived_at) & flying
            stuck = waiting & (old - distance < self.progress)
            self.stuck += np.where(stuck, self.sample_every * self.dt, 0.0)
        if self.trace:
            self.trace_steps.append(step.k)
            self.trace_distance.append(distance)
            self.trace_stuck.append(stuck)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        missions = self.missions
        if missions is None:
            return RecorderOutput()
        # Direct flight ends on the arrival sphere of the goal: the route less the arrival radius.
        route = np.maximum(missions.path_length(self.start_positions) - self.arrival_radius, 0.0)
        arrays: dict[str, np.ndarray] = {}
        extra: dict[str, Any] = {}
        if self.trace:
            arrays = {
                "sample_steps": np.asarray(self.trace_steps, dtype=np.int64),
                "goal_distance_m": np.asarray(self.trace_distance, dtype=float).reshape(-1, self.count),
                "stuck": np.asarray(self.trace_stuck, dtype=bool).reshape(-1, self.count),
            }
            extra = {"sample_period_s": self.sample_every * self.dt}
        return RecorderOutput(
            arrays=arrays,
            stats={
                "spawned_at_s": missions.spawned_at.copy(),
                "requested_spawn_s": missions.spawn_times.copy(),
                "arrived_at_s": missions.arrived_at.copy(),
                "route_length_m": route,
                "direct_time_s": route / self.cruise,
                "path_length_m": self.path_at_arrival.copy(),
                "constrained_s": self.constrained.copy(),
                "stuck_s": self.stuck.copy(),
                **extra,
            },
        )


def default_recorders() -> list[Recorder]:
    """The recorders behind :class:`SimResult`'s own arrays and summary, fresh for one run."""
    return [TrajectoryRecorder(), SeparationRecorder(), FilterRecorder(), CommandRecorder(), LivenessRecorder()]


# --------------------------------------------------------------------------- summary


class Summary(TypedDict):
    """The summary of a run (``summary.json``), see :func:`summarize`."""

    scenario: str
    seed: int
    aircraft: int
    steps: int
    dt: float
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
    constrained_steps: int
    max_command_step: dict[str, float]
    bound_flips: dict[str, int]
    filter_bound_flips: dict[str, int]
    longest_filter_flip_streak: dict[str, int]
    longest_flip_streak: dict[str, int]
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
    departure_delay_mean_s: float | None
    departure_delay_max_s: float | None
    never_departed: int
    wall_time_s: float


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def summarize(result: SimResult) -> Summary:
    """The summary of a run (JSON-ready).

    Keys: ``min_separation_m``, ``min_barrier``, ``separation_violations`` (states with a pair
    closer than d_safe), ``pairs_below_d_safe`` (distinct pairs that ever were),
    ``actuator_violations`` (aircraft-steps outside the box), ``fallback_steps`` /
    ``infeasible_steps`` / ``constrained_steps`` (aircraft-steps with that filter status),
    ``max_command_step`` (largest per-step change of each command), ``bound_flips`` and
    ``longest_flip_streak`` (bound-to-bound command flips on consecutive steps),
    ``filter_bound_flips`` and ``longest_filter_flip_streak`` (those at steps where the clipped
    nominal command did not flip: the filter's own), ``eps_m2`` (the amplitude smoothing flown,
    resolved from ``"auto"``), ``margin_m`` (the robustness margin flown), ``steps``,
    ``aircraft``, ``dt``, ``seed``, ``wall_time_s``, and liveness: ``arrivals`` and
    ``arrived_fraction`` (aircraft that reached their final waypoint), ``on_time_fraction``
    (arrived within 1.5 x their direct flight time + 60 s after their requested entry, over the
    ``due_aircraft`` whose deadline falls within the run; None when none is due), ``delay_mean_s`` / ``delay_p95_s`` /
    ``delay_max_s`` (flight time minus direct flight time, arrived aircraft), ``path_stretch_mean``
    (path flown over route length), ``constrained_time_mean_s``, ``throughput_per_hour``,
    ``stuck_aircraft`` (ever counted stuck), ``departure_delay_mean_s`` / ``_max_s`` (held
    spawns) and ``never_departed``.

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

    def per_component(values, kind=float):
        return {name: kind(v) for name, v in zip(COMPONENTS, np.asarray(values, dtype=float))}

    return Summary(
        scenario=scenario.name,
        seed=result.seed,
        aircraft=len(scenario.aircraft),
        steps=result.steps,
        dt=scenario.sim.dt,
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
        constrained_steps=int(stats["constrained_steps"]),
        max_command_step=per_component(stats["max_command_step"]),
        bound_flips=per_component(stats["bound_flips"], int),
        filter_bound_flips=per_component(stats["filter_bound_flips"], int),
        longest_filter_flip_streak=per_component(stats["longest_filter_flip_streak"], int),
        longest_flip_streak=per_component(stats["longest_flip_streak"], int),
        **_liveness(stats, result.steps * scenario.sim.dt),  # type: ignore[typeddict-item]
        wall_time_s=round(float(result.wall_time_s), 3),
    )


#: An aircraft is on time when it arrives within this factor of its direct flight time plus
#: :data:`ON_TIME_SLACK_S` (the liveness issue's criterion).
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
        "departure_delay_mean_s": _none_if_empty(waited, np.mean),
        "departure_delay_max_s": _none_if_empty(waited, np.max),
        "never_departed": int(np.count_nonzero(~departed)),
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
