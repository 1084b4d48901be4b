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
from .filters import FALLBACK, INFEASIBLE, OPTIMAL, FilterResult
from .results import SimResult
from .scenarios import Scenario
from .sensing import nearest_distance

__all__ = [
    "COMPONENTS",
    "CommandRecorder",
    "FilterRecorder",
    "Recorder",
    "RecorderOutput",
    "RunInfo",
    "SeparationRecorder",
    "StepData",
    "Summary",
    "TrajectoryRecorder",
    "flat_summary",
    "summarize",
]

COMPONENTS = ("v", "omega", "zeta")


@dataclass(frozen=True)
class RunInfo:
    """What a recorder knows of a run before it starts.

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
    """

    scenario: Scenario
    count: int
    steps: int
    dt: float
    record_every: int
    limits: FixedWingLimits

    @property
    def d_safe(self) -> float:
        """Safe distance D_s of the scenario, m."""
        return self.scenario.barrier.d_safe

    @property
    def recorded_steps(self) -> range:
        """The steps whose state and commands are recorded (every ``record_every``)."""
        return range(0, self.steps, self.record_every)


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
    result : FilterResult
        The safety filter's answer (commands, statuses, sensed pairs).
    """

    k: int
    t: float
    states: np.ndarray
    u_hat: np.ndarray
    result: FilterResult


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

    def _measure(self, k: int, states: np.ndarray) -> None:
        distance, close = nearest_distance(states, self.d_safe)
        self.close_pairs.update(map(tuple, close.tolist()))
        self.values[k] = distance

    def record(self, step: StepData) -> None:
        self._measure(step.k, step.states)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        self._measure(len(self.values) - 1, final_states)
        return RecorderOutput({"min_separation": self.values}, {"pairs_below_d_safe": len(self.close_pairs)})


class FilterRecorder:
    """Every step: each aircraft's filter status and neighbour count, and the smallest barrier."""

    name = "filter"

    def start(self, info: RunInfo) -> None:
        self.count = info.count
        self.status = np.empty((info.steps, info.count), dtype=np.int8)
        self.neighbours = np.empty((info.steps, info.count), dtype=np.int16)
        self.min_barrier = np.empty(info.steps)

    def record(self, step: StepData) -> None:
        out = step.result
        self.min_barrier[step.k] = out.min_barrier
        self.status[step.k] = out.status
        self.neighbours[step.k] = out.neighbour_counts(self.count)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        stats = {
            "fallback_steps": int(np.count_nonzero(self.status == FALLBACK)),
            "infeasible_steps": int(np.count_nonzero(self.status == INFEASIBLE)),
            "constrained_steps": int(np.count_nonzero(self.status == OPTIMAL)),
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


def default_recorders() -> list[Recorder]:
    """The recorders behind :class:`SimResult`'s own arrays, fresh for one run."""
    return [TrajectoryRecorder(), SeparationRecorder(), FilterRecorder(), CommandRecorder()]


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
    resolved from ``"auto"``), ``steps``, ``aircraft``, ``dt``, ``seed``, ``wall_time_s``.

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
        wall_time_s=round(float(result.wall_time_s), 3),
    )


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
