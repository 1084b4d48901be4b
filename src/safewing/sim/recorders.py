"""What a run measures, step by step: the recorder protocol and the built-in recorders.

A recorder sees every step of :func:`safewing.sim.fly`: :meth:`Recorder.start` once with the
run's :class:`RunInfo`, :meth:`Recorder.record` with each :class:`StepData` (the state before
the step, the nominal command and what the stepper decided), and :meth:`Recorder.finish` with
the final state; it returns a :class:`RecorderOutput` (arrays and scalar statistics). The
simulator's own arrays come from the built-in recorders below; a new per-step quantity (active
rows for a replay, arrivals, sensor errors) is a new recorder passed to
``simulate(..., recorders=[...])``, not an edit of the loop. Its arrays land in
``SimResult.extras`` as ``"name.key"``.

**Worlds.** One loop flies one run or many independent runs packed as the worlds of one fleet
(:func:`safewing.sim.simulate_many`). A recorder that can measure packed worlds says so with
``worlds_aware = True`` and implements :meth:`WorldsRecorder.finish_worlds`, which hands over one
:class:`RecorderOutput` per world; it reads ``info.worlds`` (who belongs to which world) and
``step.running`` (which worlds are still within their run at this step: worlds of different
durations fly together until the longest ends) and reduces per world with segment reductions,
so the cost per step stays that of one fleet. The built-in recorders are written this way, once:
a single run is the case of one world. A recorder without ``worlds_aware`` flies single runs only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from ..filters import FilterStatus
from ..missions import Missions
from ..results import neighbour_dtype
from ..sensing import Worlds
from . import kernels

__all__ = [
    "BLOCKING_BARRIER_M",
    "BLOCKING_TIME_S",
    "COMPONENTS",
    "FLIP_FRACTION",
    "STUCK_COUPLING_MIN_S",
    "CommandRecorder",
    "FilterRecorder",
    "GeofenceRecorder",
    "LivenessRecorder",
    "NeighbourRecorder",
    "Recorder",
    "RecorderOutput",
    "RunInfo",
    "SeparationRecorder",
    "StepData",
    "StepResult",
    "TrackRecorder",
    "TrajectoryRecorder",
    "WorldsRecorder",
    "default_recorders",
    "stuck_components",
]

COMPONENTS = ("v", "omega", "zeta")

#: A change of a command by at least this fraction of its actuator range in one step counts as a
#: bound-to-bound flip (from within 1% of one bound to within 1% of the other).
FLIP_FRACTION = 0.98

#: A sensed pair is coupled while its barrier value is below this, m: there ``alpha(h) = 0.1 h^3``
#: leaves less than 100 m/s of slack to the pair, so its row binds the shared evading turn ...
BLOCKING_BARRIER_M = 10.0
#: ... and a pair coupled at consecutive samples for at least this long is a blocking episode
#: (docs/liveness.md, "Blocking").
BLOCKING_TIME_S = 30.0

#: Coupled time, during the stuck time of either aircraft, that joins two aircraft into one stuck
#: group, s (docs/liveness.md, "Stuck groups: the definitions").
STUCK_COUPLING_MIN_S = 10.0


def stuck_components(
    count: int,
    stuck_s: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    first_stuck: np.ndarray,
    second_stuck: np.ndarray,
    together: np.ndarray,
    distance: np.ndarray,
    coupling_distance_m: float,
    period_s: float,
    coupling_min_s: float = STUCK_COUPLING_MIN_S,
) -> tuple[dict[tuple[int, int], dict[str, float]], list[set[int]]]:
    """The stuck groups of one world from its pair samples: the joined pairs and the groups.

    The one implementation of the grouping (docs/liveness.md, "Stuck groups: the definitions"):
    :class:`LivenessRecorder` calls it on its once-a-second samples for the summary's
    ``stuck_groups``, ``safewing diagnose`` (:func:`safewing.experiments.stuck.stuck_groups`)
    on every recorded step. Each sample of a sensed pair (``first < second``, local indices)
    taken while one of its aircraft was stuck stands for ``period_s`` seconds and is coupled
    when both aircraft were constrained (filter status optimal) or closer than
    ``coupling_distance_m``; a pair is joined when it was coupled for ``coupling_min_s`` during
    the stuck time of either of its aircraft (and at least once); the groups are the connected
    components of the joined pairs that hold a stuck aircraft, seeded from the aircraft stuck
    longest.

    Parameters
    ----------
    count : int
        Aircraft of the world.
    stuck_s : ndarray (count,)
        Time each aircraft was counted stuck, s (> 0: stuck).
    first, second : ndarray (P,) int
        The pair of each sample, ``first < second``.
    first_stuck, second_stuck, together : ndarray (P,) bool
        At the sample: each aircraft counted stuck; both constrained.
    distance : ndarray (P,)
        The pair's 3-D distance at the sample, m.
    coupling_distance_m : float
        Closer than this is coupled, m.
    period_s : float
        Time one sample stands for, s.
    coupling_min_s : float

    Returns
    -------
    edges : dict
        ``(i, j) -> {"coupled_s", "constrained_together_s", "closest_m"}`` for the joined pairs.
    groups : list of set
        The aircraft of each group (every stuck aircraft is in one; a group of one was stuck
        alone), the group of the aircraft stuck longest first.

    Examples
    --------
    >>> import numpy as np
    >>> yes, no = np.ones(20, dtype=bool), np.zeros(20, dtype=bool)
    >>> edges, groups = stuck_components(3, np.array([20.0, 0.0, 5.0]), np.zeros(20, int), np.ones(20, int),
    ...                                  yes, no, no, np.full(20, 60.0), 100.0, 1.0)
    >>> sorted(edges), groups
    ([(0, 1)], [{0, 1}, {2}])
    """
    first, second = np.asarray(first, dtype=np.int64), np.asarray(second, dtype=np.int64)
    together, distance = np.asarray(together, dtype=bool), np.asarray(distance, dtype=float)
    coupled = together | (distance < coupling_distance_m)
    codes, which = np.unique(first * count + second, return_inverse=True)
    size = len(codes)
    during_first = np.bincount(which, weights=coupled & first_stuck, minlength=size) * period_s
    during_second = np.bincount(which, weights=coupled & second_stuck, minlength=size) * period_s
    coupled_s = np.bincount(which, weights=coupled, minlength=size) * period_s
    together_s = np.bincount(which, weights=together, minlength=size) * period_s
    nearest = np.full(size, np.inf)
    np.minimum.at(nearest, which, distance)
    edges: dict[tuple[int, int], dict[str, float]] = {}
    for n in np.flatnonzero(np.maximum(during_first, during_second) + 1e-9 >= coupling_min_s).tolist():
        if coupled_s[n] <= 0:
            continue  # coupling_min_s = 0 joins pairs coupled at least once, not every sensed pair
        i, j = divmod(int(codes[n]), count)
        edges[(i, j)] = {
            "coupled_s": float(coupled_s[n]),
            "constrained_together_s": float(together_s[n]),
            "closest_m": float(nearest[n]),
        }
    neighbours: dict[int, set[int]] = {}
    for i, j in edges:
        neighbours.setdefault(i, set()).add(j)
        neighbours.setdefault(j, set()).add(i)
    stuck_s = np.asarray(stuck_s, dtype=float)
    order = sorted(np.flatnonzero(stuck_s > 0).tolist(), key=lambda a: (-stuck_s[a], a))
    placed: set[int] = set()
    groups: list[set[int]] = []
    for seed in order:
        if seed in placed:
            continue
        component, todo = {seed}, [seed]
        while todo:
            for other in neighbours.get(todo.pop(), ()):
                if other not in component:
                    component.add(other)
                    todo.append(other)
        placed |= component
        groups.append(component)
    return edges, groups


@dataclass(frozen=True)
class RunInfo:
    """What a recorder knows of a run before it starts (``missions`` is updated as it runs).

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario being flown (of packed worlds: the first world's; they share every
        setting but their aircraft, seed and duration).
    count : int
        Number of aircraft ``N`` (of every world).
    steps : int
        Number of steps ``T`` (of packed worlds: the longest run's).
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
    d_safe : float, optional
        D_s, m, the separation the metrics measure (default: the scenario's ``barrier.d_safe``).
    worlds : Worlds, optional
        Which aircraft form which world (default: one world of ``count`` aircraft).
    world_steps : ndarray (W,) int, optional
        Steps of each world's run (default: ``steps``).
    start_states : ndarray (N, 4), optional
        The states at step 0 (default: the scenario's initial states).
    scenarios : tuple of Scenario, optional
        Each world's scenario (default: ``(scenario,)``).
    regions : tuple of safewing.barriers.geofence.Region, optional
        The geofence regions the metrics measure (:attr:`safewing.scenarios.build.Plan.regions`;
        default none).
    """

    scenario: Any
    count: int
    steps: int
    dt: float
    record_every: int
    limits: FixedWingLimits
    missions: Missions | None = None
    cruise_speed: float | np.ndarray = 20.0
    # Filled in __post_init__ when not given (a hand-made RunInfo of one world).
    d_safe: float = None  # type: ignore[assignment]
    worlds: Worlds = None  # type: ignore[assignment]
    world_steps: Any = None
    start_states: Any = None
    scenarios: tuple = ()
    regions: tuple = ()

    def __post_init__(self) -> None:
        if self.d_safe is None:
            object.__setattr__(self, "d_safe", float(self.scenario.barrier.d_safe))
        if self.worlds is None:
            object.__setattr__(self, "worlds", Worlds([self.count]))
        if self.world_steps is None:
            object.__setattr__(self, "world_steps", np.full(len(self.worlds), self.steps, dtype=np.int64))
        if self.start_states is None:
            object.__setattr__(self, "start_states", self.scenario.initial_states())
        if not self.scenarios:
            object.__setattr__(self, "scenarios", (self.scenario,))

    @property
    def recorded_steps(self) -> range:
        """The steps whose state and commands are recorded (every ``record_every``)."""
        return range(0, self.steps, self.record_every)


@runtime_checkable
class StepResult(Protocol):
    """What every stepper reports of a step: :class:`~safewing.filters.FilterResult` (the
    reference pipeline) and :class:`safewing.sim.StepOutcome` (every stepper) both meet it."""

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
        The safety filter's answer (commands, statuses, sensed pairs): the reference pipeline's
        :class:`~safewing.filters.FilterResult` (with its rows), else the stepper's outcome.
    active : ndarray (N,) bool or None
        Aircraft in the airspace (None: all).
    min_separation : float or None
        Smallest distance in the airspace (of the first world) at ``states``, m.
    close_pairs : ndarray (C, 2) int or None
        Pairs closer than D_s at ``states`` (fleet indices).
    outcome : StepOutcome or None
        What the stepper reported, per world (:class:`safewing.sim.StepOutcome`); None in a
        hand-made step.
    running : ndarray (W,) bool or None
        Worlds still within their run at this step (None: all).
    """

    k: int
    t: float
    states: np.ndarray
    u_hat: np.ndarray
    result: StepResult
    active: np.ndarray | None = None
    min_separation: float | None = None
    close_pairs: np.ndarray | None = None
    outcome: Any = None
    running: np.ndarray | None = None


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


@runtime_checkable
class WorldsRecorder(Recorder, Protocol):
    """A recorder that measures packed worlds (``worlds_aware = True``)."""

    worlds_aware: bool

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        """End the run of every world: ``final_states[w]`` is world ``w``'s state after its last
        step (its aircraft only); one output per world."""
        ...


class _WorldsBase:
    """``finish`` of a single run as the one-world case of ``finish_worlds``."""

    worlds_aware = True

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        raise NotImplementedError

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        return self.finish_worlds([final_states])[0]


def _running(step: StepData, worlds: int) -> np.ndarray:
    return np.ones(worlds, dtype=bool) if step.running is None else step.running


class TrajectoryRecorder(_WorldsBase):
    """States, commands and sensed pairs at the recorded steps (and the final state)."""

    name = "trajectory"

    def start(self, info: RunInfo) -> None:
        recorded = info.recorded_steps
        self.every = info.record_every
        self.dt = info.dt
        self.worlds = info.worlds
        self.world_steps = info.world_steps
        self.states = np.empty((len(recorded), info.count, 4))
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
            self.pair_log.append(np.column_stack([np.full(len(pairs), step.k), pairs]).astype(np.int64))

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        worlds = self.worlds
        pairs = np.concatenate(self.pair_log) if self.pair_log else np.empty((0, 3), dtype=np.int64)
        if len(worlds) > 1:  # each world's rows in their order (a stable sort by world), found by bisection
            owner = worlds.world[pairs[:, 1]]
            order = np.argsort(owner, kind="stable")
            pairs, bounds = pairs[order], np.searchsorted(owner[order], np.arange(len(worlds) + 1))
        outputs = []
        for w, final in enumerate(final_states):
            block = worlds.block(w)
            steps = int(self.world_steps[w])
            own = range(0, steps, self.every)
            rows = len(own)
            if len(worlds) == 1:
                mine = pairs
            else:
                base = int(worlds.offsets[w])
                own_pairs = pairs[bounds[w] : bounds[w + 1]]
                mine = own_pairs[own_pairs[:, 0] < steps] - np.array([0, base, base])
            outputs.append(
                RecorderOutput(
                    {
                        "times": np.append(np.array(own, dtype=float) * self.dt, steps * self.dt),
                        "states": np.concatenate([self.states[:rows, block], final[None]]),
                        "u_nominal": self.u_nominal[:rows, block].copy(),
                        "u_safe": self.u_safe[:rows, block].copy(),
                        "sensed_pairs": np.asarray(mine, dtype=np.int32).reshape(-1, 3),
                    }
                )
            )
        return outputs


class SeparationRecorder(_WorldsBase):
    """Smallest 3-D distance in each world at every state, and the distinct pairs below D_s.

    The stepper measures them on the way (:class:`safewing.sim.StepOutcome`); the loop hands
    over the final state's separation with :meth:`measured_final`.
    """

    name = "separation"

    def start(self, info: RunInfo) -> None:
        self.worlds = info.worlds
        self.world_steps = info.world_steps
        self.values = np.full((info.steps + 1, len(info.worlds)), np.inf)
        self.close: list[set[tuple[int, int]]] = [set() for _ in range(len(info.worlds))]
        self.single = len(info.worlds) == 1

    def _add(self, close: np.ndarray, running: np.ndarray) -> None:
        if not len(close):
            return
        worlds = self.worlds
        if len(worlds) == 1:
            self.close[0].update(map(tuple, close.tolist()))
            return
        for i, j in close.tolist():
            w = int(worlds.world[i])
            if running[w]:
                base = int(worlds.offsets[w])
                self.close[w].add((i - base, j - base))

    def record(self, step: StepData) -> None:
        outcome = step.outcome
        if outcome is None:
            raise ParameterError("step: expected the stepper's outcome (a step of safewing.sim.fly)")
        running = _running(step, len(self.worlds))
        if self.single:  # one world: no mask
            if running[0]:
                self.values[step.k, 0] = outcome.world_min_separation[0]
        elif running.all():  # every world within its run: the row (a mask costs 3x more)
            self.values[step.k] = outcome.world_min_separation
        else:
            self.values[step.k, running] = outcome.world_min_separation[running]
        if len(outcome.close_pairs):
            self._add(outcome.close_pairs, running)

    def measured_final(self, w: int, step: int, distance: float, close: np.ndarray) -> None:
        """World ``w``'s separation after its last step (``close`` in its own indices)."""
        self.values[step, w] = distance
        self.close[w].update(map(tuple, close.tolist()))

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        return [
            RecorderOutput(
                {"min_separation": self.values[: int(self.world_steps[w]) + 1, w].copy()},
                {"pairs_below_d_safe": len(self.close[w])},
            )
            for w in range(len(final_states))
        ]


class FilterRecorder(_WorldsBase):
    """The smallest barrier at every step; statuses and neighbour counts at the recorded steps.

    The status counts of the summary (fallback, infeasible, recovery, constrained aircraft-steps) are
    summed over every step as the run goes, so memory does not grow with ``N x T`` unless
    ``record_every = 1``.
    """

    name = "filter"

    def start(self, info: RunInfo) -> None:
        self.count = info.count
        self.every = info.record_every
        self.worlds = info.worlds
        self.world_steps = info.world_steps
        recorded = len(info.recorded_steps)
        self.status = np.empty((recorded, info.count), dtype=np.int8)
        self.neighbours = np.empty((recorded, info.count), dtype=neighbour_dtype(int(self.worlds.counts.max())))
        self.min_barrier = np.full((info.steps, len(info.worlds)), np.inf)
        self.counts = np.zeros((len(info.worlds), len(FilterStatus)), dtype=np.int64)
        self.world = np.ascontiguousarray(info.worlds.world, dtype=np.int64)
        self.single = len(info.worlds) == 1

    def record(self, step: StepData) -> None:
        out = step.result
        running = _running(step, len(self.worlds))
        if self.single:
            self.min_barrier[step.k, 0] = out.min_barrier
        elif running.all():
            self.min_barrier[step.k] = step.outcome.world_min_barrier
        else:
            self.min_barrier[step.k, running] = step.outcome.world_min_barrier[running]
        # Compiled: each running world's count of every status (the bincount of the same).
        kernels.status_step(np.ascontiguousarray(out.status), self.world, running, self.counts)
        if step.k % self.every == 0:
            n = step.k // self.every
            self.status[n] = out.status
            self.neighbours[n] = out.neighbour_counts(self.count)

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        outputs = []
        for w in range(len(final_states)):
            block = self.worlds.block(w)
            steps = int(self.world_steps[w])
            rows = len(range(0, steps, self.every))
            counts = self.counts[w]
            stats = {
                "fallback_steps": int(counts[FilterStatus.FALLBACK]),
                "infeasible_steps": int(counts[FilterStatus.INFEASIBLE]),
                "recovery_steps": int(counts[FilterStatus.RECOVERY]),
                "constrained_steps": int(counts[FilterStatus.OPTIMAL]),
            }
            arrays: dict[str, np.ndarray] = {
                "status": self.status[:rows, block].copy(),
                "neighbours": self.neighbours[:rows, block].astype(neighbour_dtype(block.stop - block.start)),
                "min_barrier": self.min_barrier[:steps, w].copy(),
            }
            outputs.append(RecorderOutput(arrays, stats))
        return outputs


class GeofenceRecorder(_WorldsBase):
    """Geofence metrics of every step (nothing at all for a run without geofences).

    Stats: ``geofence_violations`` (aircraft-steps of aircraft in the airspace with a negative
    :meth:`~safewing.barriers.geofence.Region.clearance` to some region: inside a keep-out zone,
    outside the keep-in area or its altitude bounds), ``min_geofence_distance_m`` (the smallest
    clearance over the aircraft, the regions and the steps; None when no aircraft flew),
    ``min_geofence_distance_by_region_m`` (the same per region), ``geofence_constrained_steps``
    (aircraft-steps with an active geofence row) and ``geofence_infeasible_steps`` (aircraft-steps
    whose QP, with geofence rows, was infeasible; the aircraft flew the fallback).
    """

    name = "geofence"

    def start(self, info: RunInfo) -> None:
        self.regions = tuple(info.regions)
        if self.regions:
            from ..engine import fence_kernel  # numba: imported when a run has geofences

            self.packed = fence_kernel.pack_regions(self.regions)
        self.worlds = info.worlds
        count = len(info.worlds)
        self.world = np.ascontiguousarray(info.worlds.world, dtype=np.int64)
        self.violations = np.zeros(count, dtype=np.int64)
        self.closest = np.full((count, len(self.regions)), np.inf)
        self.constrained = np.zeros(count, dtype=np.int64)
        self.infeasible = np.zeros(count, dtype=np.int64)

    def record(self, step: StepData) -> None:
        if not self.regions:
            return
        flying = _running(step, len(self.worlds))[self.world]
        if step.active is not None:
            flying = flying & step.active
        ids = np.flatnonzero(flying)
        if not ids.size:
            return
        # Region.clearance of every aircraft and region, compiled (the same operations).
        from ..engine import fence_kernel

        fence_kernel.record_clearances(np.ascontiguousarray(step.states, dtype=np.float64), ids, self.world,
                                       self.packed, self.violations, self.closest)  # fmt: skip
        result = step.result
        rows = getattr(result, "rows", None)
        static = getattr(result, "geofence", None)
        if rows is not None and static is not None and len(static.owner):
            bound = rows.neighbour < 0
            active = np.asarray(getattr(result, "row_active", ()), dtype=np.bool_)
            constrained = np.unique(rows.owner[bound & active])
            np.add.at(self.constrained, self.world[constrained], 1)
            owners = np.unique(static.owner)
            failed = owners[np.isin(result.status[owners], (FilterStatus.FALLBACK, FilterStatus.INFEASIBLE,
                                                             FilterStatus.RECOVERY))]  # fmt: skip
            np.add.at(self.infeasible, self.world[failed], 1)
        elif getattr(result, "geofence_rows", None) is not None:  # the compiled engine's, per aircraft
            constrained = np.flatnonzero(getattr(result, "geofence_active"))  # noqa: B009 (StepOutcome's)
            np.add.at(self.constrained, self.world[constrained], 1)
            owners = np.flatnonzero(getattr(result, "geofence_rows"))  # noqa: B009
            failed = owners[np.isin(result.status[owners], (FilterStatus.FALLBACK, FilterStatus.INFEASIBLE,
                                                             FilterStatus.RECOVERY))]  # fmt: skip
            np.add.at(self.infeasible, self.world[failed], 1)

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        if not self.regions:
            return [RecorderOutput() for _ in final_states]
        outputs = []
        for w in range(len(final_states)):
            closest = self.closest[w]
            by_region = [float(value) if math.isfinite(value) else None for value in closest]
            smallest = float(closest.min())
            stats = {
                "geofence_violations": int(self.violations[w]),
                "min_geofence_distance_m": smallest if math.isfinite(smallest) else None,
                "min_geofence_distance_by_region_m": by_region,
                "geofence_constrained_steps": int(self.constrained[w]),
                "geofence_infeasible_steps": int(self.infeasible[w]),
            }
            outputs.append(RecorderOutput({}, stats))
        return outputs


class CommandRecorder(_WorldsBase):
    """Every-step command statistics: largest per-step change and bound-to-bound flips.

    A flip is a change from (within 1% of the range of) one bound to the other in one step
    (:data:`FLIP_FRACTION`); the filter's own flips are those at steps where the clipped nominal
    command did not flip.
    """

    name = "commands"

    def start(self, info: RunInfo) -> None:
        count, worlds = info.count, len(info.worlds)
        self.worlds = info.worlds
        self.lower, self.upper = info.limits.lower, info.limits.upper
        self.span = self.upper - self.lower
        self.threshold = FLIP_FRACTION * self.span
        self.bounds = (self.lower - 1e-9, self.upper + 1e-9)
        self.world = np.ascontiguousarray(info.worlds.world, dtype=np.int64)
        self.has_previous = False
        self.previous = np.zeros((count, 3))
        self.previous_nominal = np.zeros((count, 3))
        self.nominal = np.zeros((count, 3))  # the step's clipped nominal (scratch of the kernel)
        self.max_step = np.zeros((worlds, 3))
        self.flips = np.zeros((worlds, 3), dtype=np.int64)
        self.filter_flips = np.zeros((worlds, 3), dtype=np.int64)
        self.streak = np.zeros((count, 3), dtype=np.int64)
        self.longest = np.zeros((worlds, 3), dtype=np.int64)
        self.filter_streak = np.zeros((count, 3), dtype=np.int64)
        self.filter_longest = np.zeros((worlds, 3), dtype=np.int64)
        self.violations = np.zeros(worlds, dtype=np.int64)

    def record(self, step: StepData) -> None:
        # The numpy statistics, compiled (safewing.sim.kernels.command_step): the change of every
        # command since the last step, its per-world maximum, the flips (a change of at least
        # FLIP_FRACTION of the range), the filter's own flips (where the clipped nominal did not
        # flip), their streaks and the commands outside the box.
        running = _running(step, len(self.worlds))
        kernels.command_step(
            np.ascontiguousarray(step.result.u, dtype=float), np.ascontiguousarray(step.u_hat, dtype=float),
            self.lower, self.upper, self.nominal, self.previous, self.previous_nominal,
            self.threshold, self.bounds[0], self.bounds[1], self.world, running, self.has_previous,
            self.max_step, self.flips, self.filter_flips, self.streak, self.longest, self.filter_streak,
            self.filter_longest, self.violations,
        )  # fmt: skip
        self.has_previous = True

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        return [
            RecorderOutput(
                stats={
                    "max_command_step": self.max_step[w].copy(),
                    "bound_flips": self.flips[w].copy(),
                    "filter_bound_flips": self.filter_flips[w].copy(),
                    "longest_filter_flip_streak": self.filter_longest[w].copy(),
                    "longest_flip_streak": self.longest[w].copy(),
                    "actuator_violations": int(self.violations[w]),
                }
            )
            for w in range(len(final_states))
        ]


class LivenessRecorder(_WorldsBase):
    """Whether aircraft get where they are going: arrivals, delays, path stretch, stuck aircraft.

    Per aircraft (saved as statistics, arrays of N): ``spawned_at_s``, ``arrived_at_s`` (first
    arrival at the final waypoint; NaN if never), ``airborne_s`` (time in the airspace while the
    run lasts), ``final_goal_distance_m`` (where an aircraft that did not arrive ended: its 3-D
    distance to its final waypoint, m; NaN for those that arrived), ``route_length_m`` (from the start through the
    waypoints to the goal's arrival sphere), ``direct_time_s`` (that over the cruise speed),
    ``path_length_m`` (flown until the arrival; NaN if never),
    ``constrained_s`` (time with an active barrier row), ``stuck_s`` (time counted stuck: not
    arrived and less than ``mission.stuck_progress_m`` closer to its waypoint over
    ``mission.stuck_window_s``).

    The test runs once a second (every ``round(1 / dt)`` steps): at each such sample an aircraft
    in the airspace for a whole window, not arrived, that came less than ``stuck_progress_m``
    closer to its waypoint than it was one window earlier is counted stuck for the sample's
    period. At the same samples it measures *blocking* (docs/liveness.md): a sensed pair is
    coupled at a sample when both aircraft are in the airspace of a running world and the pair's
    barrier value, as the filter computed it, is below :data:`BLOCKING_BARRIER_M` (its row holds
    the two to the shared evading turn); a run of consecutive coupled samples of one pair lasting
    at least :data:`BLOCKING_TIME_S` is one blocking episode. Statistics per world:
    ``blocking_episodes``, ``blocking_s`` (their summed duration), ``longest_blocking_s``.
    At the samples with a stuck aircraft it keeps the sensed pairs with a stuck aircraft and at
    the end groups them (:func:`stuck_components`, as ``safewing diagnose`` does): per world
    ``stuck_groups`` (groups of two or more aircraft) and ``stuck_group_aircraft`` (their members).
    With ``trace=True`` (off in :func:`default_recorders`, whose outputs it leaves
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
        self.worlds = info.worlds
        count = info.count
        self.dt = info.dt
        self.count = count
        self.cruise = info.cruise_speed
        self.path = np.zeros(count)
        self.constrained = np.zeros(count)
        self.stuck = np.zeros(count)
        self.previous = np.zeros((count, 3))
        self.has_previous = False
        self.world = np.ascontiguousarray(info.worlds.world, dtype=np.int64)
        self.everyone = np.ones(count, dtype=bool)
        self.no_arrivals = np.full(count, np.nan)
        mission = info.scenario.mission
        self.sample_every = max(1, int(round(1.0 / info.dt)))  # distance to goal once a second
        self.window = max(1, int(round(mission.stuck_window_s)))
        self.progress = mission.stuck_progress_m
        self.history: list[np.ndarray] = []
        self.start_positions = info.start_states[:, [0, 1, 3]]
        self.arrival_radius = mission.arrival_radius
        self.arrived_at = np.full(count, np.nan)  # arrivals while the aircraft's world runs
        self.path_at_arrival = np.full(count, np.nan)
        self.trace_steps: list[int] = []
        self.trace_distance: list[np.ndarray] = []
        self.trace_stuck: list[np.ndarray] = []
        self.airborne = np.zeros(count)
        worlds = len(info.worlds)
        self.blocking_samples = max(1, int(math.ceil(BLOCKING_TIME_S / (self.sample_every * self.dt) - 1e-9)))
        self.coupled_keys = np.zeros(0, dtype=np.int64)  # pairs coupled at the last sample (i * N + j, i < j)
        self.coupled_runs = np.zeros(0, dtype=np.int64)  # for how many consecutive samples
        self.episodes = np.zeros(worlds, dtype=np.int64)
        self.blocking = np.zeros(worlds)
        self.longest_blocking = np.zeros(worlds)
        vehicle = info.scenario.vehicle
        self.coupling_distance = 2.0 * vehicle.v_max / vehicle.omega_max  # as safewing diagnose's default
        self.stuck_pair_log: list[np.ndarray] = []  # per sample: first, second, first/second stuck, together
        self.stuck_pair_distance: list[np.ndarray] = []

    def _couple(self, step: StepData, running: np.ndarray) -> None:
        """Carry the coupled pairs' runs to this sample; close the runs that ended (vectorised)."""
        pairs = np.asarray(step.result.pairs, dtype=np.int64).reshape(-1, 2)
        keys = np.zeros(0, dtype=np.int64)
        if len(pairs):
            first, second = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
            coupled = (np.asarray(step.result.h) < BLOCKING_BARRIER_M) & running[self.world[first]]
            if step.active is not None:
                coupled &= step.active[first] & step.active[second]
            keys = np.unique(first[coupled] * self.count + second[coupled])
        previous, runs = self.coupled_keys, self.coupled_runs
        if len(previous):
            where = np.minimum(np.searchsorted(previous, keys), len(previous) - 1)
            carried = runs[where] + 1
            self.coupled_runs = np.where(previous[where] == keys, carried, 1).astype(np.int64)
            ended = ~np.isin(previous, keys, assume_unique=True)
            self._close(runs[ended], previous[ended])
        else:
            self.coupled_runs = np.ones(len(keys), dtype=np.int64)
        self.coupled_keys = keys

    def _close(self, runs: np.ndarray, keys: np.ndarray) -> None:
        """Count the runs of coupled samples that ended as episodes when long enough."""
        long = runs >= self.blocking_samples
        if not np.any(long):
            return
        world = self.world[keys[long] // self.count]
        seconds = runs[long] * self.sample_every * self.dt
        np.add.at(self.episodes, world, 1)
        np.add.at(self.blocking, world, seconds)
        np.maximum.at(self.longest_blocking, world, seconds)

    def _stuck_pairs(self, step: StepData, stuck: np.ndarray) -> None:
        """Keep this sample's sensed pairs with a stuck aircraft, for the stuck groups."""
        pairs = np.asarray(step.result.pairs, dtype=np.int64).reshape(-1, 2)
        first, second = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
        keep = stuck[first] | stuck[second]
        if not keep.any():
            return
        first, second = first[keep], second[keep]
        optimal = np.asarray(step.result.status) == FilterStatus.OPTIMAL
        p = step.states[:, [0, 1, 3]]
        self.stuck_pair_log.append(np.column_stack([first, second, stuck[first], stuck[second],
                                                    optimal[first] & optimal[second]]))  # fmt: skip
        self.stuck_pair_distance.append(np.linalg.norm(p[first] - p[second], axis=1))

    def _stuck_group_stats(self, block: slice) -> dict[str, int]:
        """``stuck_groups`` (groups of two or more, docs/liveness.md) and their aircraft, of one world."""
        if not self.stuck_pair_log:
            return {"stuck_groups": 0, "stuck_group_aircraft": 0}
        log = np.concatenate(self.stuck_pair_log)
        distance = np.concatenate(self.stuck_pair_distance)
        mine = (log[:, 0] >= block.start) & (log[:, 0] < block.stop)
        log, distance = log[mine], distance[mine]
        _, groups = stuck_components(
            block.stop - block.start, self.stuck[block], log[:, 0] - block.start, log[:, 1] - block.start,
            log[:, 2].astype(bool), log[:, 3].astype(bool), log[:, 4].astype(bool), distance,
            self.coupling_distance, self.sample_every * self.dt,
        )  # fmt: skip
        shared = [group for group in groups if len(group) > 1]
        return {"stuck_groups": len(shared), "stuck_group_aircraft": sum(len(group) for group in shared)}

    def record(self, step: StepData) -> None:
        running = _running(step, len(self.worlds))
        missions = self.missions
        # Compiled (safewing.sim.kernels.liveness_step): arrivals while the world runs (arrivals
        # after a world's end are not its arrivals), the path flown, the path at arrival and the
        # time constrained, for the aircraft in the airspace of running worlds.
        kernels.liveness_step(
            step.states, self.previous, self.has_previous, self.everyone if step.active is None else step.active,
            np.ascontiguousarray(step.result.status), int(FilterStatus.OPTIMAL), self.dt,
            self.no_arrivals if missions is None else missions.arrived_at, self.world, running,
            self.arrived_at, self.path, self.path_at_arrival, self.constrained, self.airborne,
        )  # fmt: skip
        self.has_previous = True
        if step.k % self.sample_every:
            return
        self._couple(step, running)
        if missions is None:
            return
        live = running[self.worlds.world] if len(self.worlds) > 1 else np.full(self.count, bool(running[0]))
        active = live if step.active is None else live & step.active
        p = step.states[:, [0, 1, 3]]
        distance = np.linalg.norm(p - missions.goals, axis=1)
        self.history.append(distance)
        stuck = np.zeros(self.count, dtype=bool)
        if len(self.history) > self.window:
            old = self.history.pop(0)
            # Stuck: in the airspace for the whole window, not arrived, too little progress.
            flying = step.t - missions.spawned_at >= self.window * self.sample_every * self.dt
            waiting = active & np.isnan(self.arrived_at) & flying
            stuck = waiting & (old - distance < self.progress)
            self.stuck += np.where(stuck, self.sample_every * self.dt, 0.0)
            if stuck.any():
                self._stuck_pairs(step, stuck)
        if self.trace:
            self.trace_steps.append(step.k)
            self.trace_distance.append(distance)
            self.trace_stuck.append(stuck)

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        self._close(self.coupled_runs, self.coupled_keys)  # the runs still open at the end
        self.coupled_keys, self.coupled_runs = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        missions = self.missions
        if missions is None:
            return [RecorderOutput(stats=self._blocking_stats(w)) for w in range(len(final_states))]
        # Direct flight ends on the arrival sphere of the goal: the route less the arrival radius.
        route = np.maximum(missions.path_length(self.start_positions) - self.arrival_radius, 0.0)
        direct = route / self.cruise
        finals = missions.final_waypoints
        outputs = []
        for w in range(len(final_states)):
            block = self.worlds.block(w)
            goal = finals[block]
            arrays: dict[str, np.ndarray] = {}
            extra: dict[str, Any] = {}
            # Where the aircraft that did not arrive ended: 3-D distance to their final waypoint.
            final = np.asarray(final_states[w], dtype=float)[:, [0, 1, 3]]
            ended = np.where(np.isnan(self.arrived_at[block]), np.linalg.norm(final - goal, axis=1), np.nan)
            if self.trace:
                size = block.stop - block.start
                arrays = {
                    "sample_steps": np.asarray(self.trace_steps, dtype=np.int64),
                    "goal_distance_m": np.asarray(self.trace_distance, dtype=float).reshape(-1, self.count)[:, block],
                    "stuck": np.asarray(self.trace_stuck, dtype=bool).reshape(-1, self.count)[:, block],
                }
                if len(self.worlds) > 1:
                    arrays = {
                        key: value.reshape(-1, size) if value.ndim > 1 else value for key, value in arrays.items()
                    }
                extra = {"sample_period_s": self.sample_every * self.dt}
            outputs.append(
                RecorderOutput(
                    arrays=arrays,
                    stats={
                        "spawned_at_s": missions.spawned_at[block].copy(),
                        "requested_spawn_s": missions.spawn_times[block].copy(),
                        "arrived_at_s": self.arrived_at[block].copy(),
                        "route_length_m": route[block].copy(),
                        "direct_time_s": direct[block].copy(),
                        "path_length_m": self.path_at_arrival[block].copy(),
                        "constrained_s": self.constrained[block].copy(),
                        "stuck_s": self.stuck[block].copy(),
                        "airborne_s": self.airborne[block].copy(),
                        "final_goal_distance_m": ended,
                        **self._stuck_group_stats(block),
                        **self._blocking_stats(w),
                        **extra,
                    },
                )
            )
        return outputs

    def _blocking_stats(self, w: int) -> dict[str, Any]:
        return {
            "blocking_episodes": int(self.episodes[w]),
            "blocking_s": float(self.blocking[w]),
            "longest_blocking_s": float(self.longest_blocking[w]),
        }


class NeighbourRecorder(_WorldsBase):
    """The sensing load: the most aircraft any one aircraft sensed at once, over every step.

    ``max_neighbours`` (the summary's) bounds the rows of any aircraft's QP; it is measured at
    every step, whatever ``record_every`` is (the recorded ``neighbours`` array holds only the
    recorded steps).
    """

    name = "neighbours"

    def start(self, info: RunInfo) -> None:
        self.count = info.count
        self.worlds = info.worlds
        self.most = np.zeros(len(info.worlds), dtype=np.int64)
        self.world = np.ascontiguousarray(info.worlds.world, dtype=np.int64)

    def record(self, step: StepData) -> None:
        running = _running(step, len(self.worlds))
        counts = np.ascontiguousarray(step.result.neighbour_counts(self.count), dtype=np.int64)
        kernels.neighbour_step(counts, self.world, running, self.most)  # compiled: the per-world maximum

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        return [RecorderOutput(stats={"max_neighbours": int(self.most[w])}) for w in range(len(final_states))]


class TrackRecorder(_WorldsBase):
    """What the track layer did (:mod:`safewing.sensing.tracks`), over every step of a run with
    tracks; nothing for a run without (its summary is unchanged).

    Stats: ``tracks_lost_close`` (tracks dropped after their coast time while the target was
    within ``tracks_lost_close_m``, true distance), ``tracks_dropped`` (all drops),
    ``tracks_mean_buffer_m`` (the mean buffer over every track-step handed to the filter).
    """

    name = "tracks"

    def start(self, info: RunInfo) -> None:
        self.worlds = info.worlds
        self.seen = False
        size = len(info.worlds)
        self.lost, self.dropped = np.zeros(size, dtype=np.int64), np.zeros(size, dtype=np.int64)
        self.tracks, self.buffer = np.zeros(size, dtype=np.int64), np.zeros(size)
        self.lost_close_m = 0.0

    def record(self, step: StepData) -> None:
        tracks = getattr(step.outcome, "tracks", None)
        if tracks is None:
            return
        self.seen = True
        running = _running(step, len(self.worlds))
        self.lost += np.where(running, tracks.lost_close, 0)
        self.dropped += np.where(running, tracks.dropped, 0)
        self.tracks += np.where(running, tracks.tracks, 0)
        self.buffer += np.where(running, tracks.buffer_sum, 0.0)
        self.lost_close_m = tracks.lost_close_m

    def finish_worlds(self, final_states: list[np.ndarray]) -> list[RecorderOutput]:
        if not self.seen:
            return [RecorderOutput() for _ in final_states]
        return [
            RecorderOutput(
                stats={
                    "tracks_lost_close": int(self.lost[w]),
                    "tracks_lost_close_m": float(self.lost_close_m),
                    "tracks_dropped": int(self.dropped[w]),
                    "tracks_mean_buffer_m": float(self.buffer[w] / self.tracks[w]) if self.tracks[w] else 0.0,
                }
            )
            for w in range(len(final_states))
        ]


def default_recorders() -> list[Recorder]:
    """The recorders behind :class:`SimResult`'s own arrays and summary, fresh for one run."""
    return [
        TrajectoryRecorder(),
        SeparationRecorder(),
        FilterRecorder(),
        GeofenceRecorder(),
        CommandRecorder(),
        LivenessRecorder(),
        NeighbourRecorder(),
        TrackRecorder(),
    ]
