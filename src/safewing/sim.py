"""Closed-loop simulation: nominal controllers, the range sensor, the safety filter, exact steps.

``simulate(scenario, seed)`` is a pure function of its arguments: the same scenario and seed
give identical arrays. It writes no files and draws nothing (see :mod:`safewing.cli` and
:mod:`safewing.plots`). Data flow of one step: states -> nominal commands -> sensed pairs ->
barrier values and rows (vectorised over pairs) -> one small QP per aircraft (batched) ->
exact zero-order-hold integration -> record.

Per-step arrays are preallocated. Metrics that must see every step (minimum separation,
barrier, command steps, bound-to-bound flips, statuses) are kept every step even when the
trajectory itself is only recorded every ``record_every`` steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .alpha import Cubic, Linear
from .barriers import PairBarrier, SensorCompatible, StraightBarrier, TurnBarrier
from .barriers.turn import recommended_eps
from .controllers import HeadingController, PointController
from .dynamics import step
from .errors import ParameterError
from .filters import FALLBACK, INFEASIBLE, OPTIMAL, SafetyFilter
from .scenarios import Scenario
from .sensing import nearest_distance

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def build_barrier(scenario: Scenario) -> PairBarrier:
    """The pair barrier a scenario describes (h~ around h_turn when sensor compatible)."""
    config, limits = scenario.barrier, scenario.vehicle
    if config.kind == "straight":
        speed = limits.v_min + config.margin * (limits.v_max - limits.v_min)
        speeds = StraightBarrier.speed_schedule(speed, len(scenario.aircraft), config.straight_speed_offset)
        return StraightBarrier(config.d_safe, fleet_speeds=speeds)
    turn = TurnBarrier(limits, d_safe=config.d_safe, delta=config.delta, margin=config.margin, sigma=config.sigma)
    if config.eps == "auto":
        sensing = scenario.sensing.range if config.sensor_compatible else math.inf
        turn = replace(turn, eps=recommended_eps(turn, scenario.sim.dt, sensing))
    elif config.eps:
        turn = replace(turn, eps=config.eps)
    if config.sensor_compatible and not scenario.sensing.unlimited:
        return SensorCompatible(turn, sensing_range=scenario.sensing.range, beta=config.beta)
    return turn


def build_alpha(scenario: Scenario) -> Linear | Cubic:
    """The class-K function of a scenario."""
    return (Cubic if scenario.alpha.kind == "cubic" else Linear)(scenario.alpha.gain)


def build_filter(scenario: Scenario) -> SafetyFilter:
    """The safety filter of a scenario."""
    return SafetyFilter(
        build_barrier(scenario),
        alpha=build_alpha(scenario),
        limits=scenario.vehicle,
        mode=scenario.filter.mode,
        sensing_range=scenario.sensing.range,
        weights=scenario.filter.weights,
        clip_nominal=scenario.filter.clip_nominal,
    )


def build_controller(scenario: Scenario) -> Controller:
    """The nominal controller of a scenario."""
    nominal = scenario.nominal
    if nominal.kind == "point":
        return PointController(gain=nominal.gain, offset=nominal.offset)
    limits = scenario.vehicle
    speed = nominal.speed if nominal.speed is not None else 0.5 * (limits.v_min + limits.v_max)
    return HeadingController(gain=nominal.gain, speed=speed)


@dataclass
class SimResult:
    """The arrays of one run (time-major: axis 0 is the step).

    Attributes
    ----------
    scenario : Scenario
    seed : int
    times : ndarray (K,)
        Times of the recorded states, s.
    states : ndarray (K, N, 4)
        Recorded states (every ``record_every`` steps, and the final state).
    u_nominal, u_safe : ndarray (K - 1, N, 3)
        Commands applied from each recorded state.
    status : ndarray (T, N) int8
        Filter status of every aircraft at every step.
    min_separation : ndarray (T + 1,)
        Smallest 3-D distance between any two aircraft at every state, m.
    min_barrier : ndarray (T,)
        Smallest barrier value over the sensed pairs at every step (inf when none), m.
    neighbours : ndarray (T, N) int16
        How many aircraft each one senses at every step.
    sensed_pairs : ndarray (M, 3) int32
        ``(step, i, j)`` of every sensed pair at the recorded steps.
    stats : dict
        Every-step statistics (command steps, flips, close pairs), see :func:`metrics.summarize`.
    """

    scenario: Scenario
    seed: int
    record_every: int
    times: np.ndarray
    states: np.ndarray
    u_nominal: np.ndarray
    u_safe: np.ndarray
    status: np.ndarray
    min_separation: np.ndarray
    min_barrier: np.ndarray
    neighbours: np.ndarray
    sensed_pairs: np.ndarray
    stats: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    ARRAYS = (
        "times",
        "states",
        "u_nominal",
        "u_safe",
        "status",
        "min_separation",
        "min_barrier",
        "neighbours",
        "sensed_pairs",
    )

    def save(self, path: str | Path) -> None:
        """Write the arrays and every-step statistics to an ``.npz`` file."""
        stats = {f"stat_{key}": np.asarray(value) for key, value in self.stats.items()}
        np.savez_compressed(
            path,
            seed=self.seed,
            record_every=self.record_every,
            wall_time_s=self.wall_time_s,
            **{name: getattr(self, name) for name in self.ARRAYS},
            **stats,
        )

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario) -> SimResult:
        """Read a result written by :meth:`save` (the scenario comes from ``scenario.toml``)."""
        with np.load(path) as data:
            arrays = {name: data[name] for name in cls.ARRAYS}
            stats = {key[5:]: data[key] for key in data.files if key.startswith("stat_")}
            stats = {key: (value.item() if value.ndim == 0 else value) for key, value in stats.items()}
            return cls(
                scenario=scenario,
                seed=int(data["seed"]),
                record_every=int(data["record_every"]),
                stats=stats,
                wall_time_s=float(data["wall_time_s"]),
                **arrays,
            )


def simulate(
    scenario: Scenario,
    seed: int | None = None,
    *,
    controller: Controller | None = None,
    safety_filter: SafetyFilter | None = None,
    record_every: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Run a scenario in closed loop.

    Parameters
    ----------
    scenario : Scenario
    seed : int, optional
        Overrides ``scenario.sim.seed``. It seeds the scenario's random generators (formation
        noise, random traffic): a scenario with a formation is re-expanded with it.
    controller : callable (t, states, goals) -> u_hat, optional
        A user's nominal controller; default: the scenario's.
    safety_filter : SafetyFilter or Unfiltered, optional
        Default: the scenario's (:func:`build_filter`). ``Unfiltered(limits)`` flies the
        nominal commands clipped to the box (no collision avoidance).
    record_every : int
        Record states and commands every this many steps (metrics still see every step).
    progress : callable (step, steps), optional
        Called about a hundred times during the run.
    """
    if not isinstance(record_every, int) or isinstance(record_every, bool) or record_every < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {record_every!r}")
    if seed is not None and seed != scenario.sim.seed:
        scenario = _reseed(scenario, seed)
    seed = scenario.sim.seed
    filt = safety_filter if safety_filter is not None else build_filter(scenario)
    control = controller if controller is not None else build_controller(scenario)
    limits = scenario.vehicle
    dt, steps = scenario.sim.dt, scenario.sim.steps
    x = scenario.initial_states()
    goals = scenario.goals()
    count = len(x)
    d_safe = scenario.barrier.d_safe

    recorded = list(range(0, steps, record_every))
    slots = {k: n for n, k in enumerate(recorded)}
    states = np.empty((len(recorded) + 1, count, 4))
    u_nominal = np.empty((len(recorded), count, 3))
    u_safe = np.empty((len(recorded), count, 3))
    status = np.empty((steps, count), dtype=np.int8)
    min_separation = np.empty(steps + 1)
    min_barrier = np.empty(steps)
    neighbours = np.empty((steps, count), dtype=np.int16)
    pair_log: list[np.ndarray] = []

    tracker = _StepTracker(limits, count)
    close_pairs: set[tuple[int, int]] = set()
    report_every = max(1, steps // 100)
    start = time.perf_counter()
    for k in range(steps):
        u_hat = np.asarray(control(k * dt, x, goals), dtype=float)
        if u_hat.shape != (count, 3):
            raise ParameterError(f"controller: expected commands of shape ({count}, 3), got {u_hat.shape}")
        out = filt(x, u_hat)
        min_separation[k] = _separation(x, d_safe, close_pairs)
        min_barrier[k] = out.min_barrier
        status[k] = out.status
        neighbours[k] = np.bincount(out.pairs.ravel(), minlength=count)
        tracker.update(out.u, u_hat)
        if k in slots:
            n = slots[k]
            states[n], u_nominal[n], u_safe[n] = x, u_hat, out.u
            if len(out.pairs):
                pair_log.append(np.column_stack([np.full(len(out.pairs), k), out.pairs]).astype(np.int32))
        x = step(x, out.u, dt)
        if progress is not None and (k % report_every == 0 or k == steps - 1):
            progress(k + 1, steps)
    min_separation[steps] = _separation(x, d_safe, close_pairs)
    states[-1] = x
    times = np.append(np.array(recorded, dtype=float) * dt, steps * dt)
    stats = tracker.summary()
    stats["pairs_below_d_safe"] = len(close_pairs)
    stats["fallback_steps"] = int(np.count_nonzero(status == FALLBACK))
    stats["infeasible_steps"] = int(np.count_nonzero(status == INFEASIBLE))
    stats["constrained_steps"] = int(np.count_nonzero(status == OPTIMAL))
    return SimResult(
        scenario=scenario,
        seed=seed,
        record_every=record_every,
        times=times,
        states=states,
        u_nominal=u_nominal,
        u_safe=u_safe,
        status=status,
        min_separation=min_separation,
        min_barrier=min_barrier,
        neighbours=neighbours,
        sensed_pairs=np.concatenate(pair_log) if pair_log else np.empty((0, 3), dtype=np.int32),
        stats=stats,
        wall_time_s=time.perf_counter() - start,
    )


def _reseed(scenario: Scenario, seed: int) -> Scenario:
    from .scenarios import expand_formation

    sim = replace(scenario.sim, seed=seed)
    if scenario.formation is None:
        return replace(scenario, sim=sim)
    return replace(scenario, sim=sim, aircraft=expand_formation(scenario.formation, seed))


def _separation(x: np.ndarray, d_safe: float, close_pairs: set) -> float:
    """Smallest 3-D distance in the fleet; pairs closer than d_safe are added to ``close_pairs``."""
    distance, close = nearest_distance(x, d_safe)
    close_pairs.update(map(tuple, close.tolist()))
    return distance


class _StepTracker:
    """Every-step command statistics: largest per-step change and bound-to-bound flips."""

    def __init__(self, limits, count: int):
        self.lower, self.upper = limits.lower, limits.upper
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

    def update(self, u: np.ndarray, u_hat: np.ndarray) -> None:
        self.actuator_violations += int(np.count_nonzero((u < self.lower - 1e-9) | (u > self.upper + 1e-9)))
        if self.previous is not None:
            change = np.abs(u - self.previous)
            np.maximum(self.max_step, change.max(axis=0), out=self.max_step)
            # A flip: from (within 1% of the range of) one bound to the other in one step.
            flip = change >= 0.98 * self.span
            self.flips += flip.sum(axis=0)
            # Flips the filter causes: the clipped nominal command did not flip at that step.
            nominal = np.clip(u_hat, self.lower, self.upper)
            nominal_flip = np.abs(nominal - self.previous_nominal) >= 0.98 * self.span
            own = flip & ~nominal_flip
            self.filter_flips += own.sum(axis=0)
            self.filter_streak = np.where(own, self.filter_streak + 1, 0)
            np.maximum(self.filter_longest, self.filter_streak.max(axis=0), out=self.filter_longest)
            self.streak = np.where(flip, self.streak + 1, 0)
            np.maximum(self.longest, self.streak.max(axis=0), out=self.longest)
        self.previous = u
        self.previous_nominal = np.clip(u_hat, self.lower, self.upper)

    def summary(self) -> dict:
        return {
            "max_command_step": self.max_step.copy(),
            "bound_flips": self.flips.copy(),
            "filter_bound_flips": self.filter_flips.copy(),
            "longest_filter_flip_streak": self.filter_longest.copy(),
            "longest_flip_streak": self.longest.copy(),
            "actuator_violations": self.actuator_violations,
        }
