"""Many independent worlds in one call per step: :func:`simulate_many`.

Monte Carlo studies fly thousands of small encounters (2 to 20 aircraft). Stepping each alone
pays the fixed cost of a step (a few hundred Python calls) once per encounter and step; packed
together, every world is advanced at once and no aircraft senses another world. Two packed
paths exist:

* the compiled engine (:mod:`safewing.engine`) for runs it supports (ideal sensor, cooperative
  aircraft, a turn barrier), with or without autopilot lag (the engine's safe commands are fed
  through :class:`safewing.dynamics.FirstOrderLag` and the response integrated exactly, as
  :func:`safewing.sim.simulate` does);
* the vectorised numpy pipeline (:func:`safewing.sim.advance`) for the rest: a sensor model
  (:class:`safewing.sensors.Sensor` over :class:`~safewing.sensors.Worlds`, whose random draws
  are hashes of each world's own seed), non-cooperative aircraft, other barriers,
  ``sim.engine = "reference"``, and unfiltered runs (``filtered=False``, the nominal clipped to
  the box).

The per-step measurements are vectorised over the worlds (segment reductions over each world's
block of aircraft), so the cost per step stays that of one large fleet.

``simulate_many(scenarios)[i]`` equals ``simulate(scenarios[i])`` (with ``Unfiltered`` when
``filtered[i]`` is False), array for array and number for number (``wall_time_s`` aside). Scenarios
that cannot be packed (another dt, filter, controller, sensor or mission setting than their group,
spawns or removals, a centralised filter, more than :data:`MAX_PACKED_AIRCRAFT` aircraft) are run
alone with :func:`safewing.sim.simulate`; :attr:`SimResult.stats` says ``"engine"`` for each.
"""

from __future__ import annotations

import dataclasses
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from .dynamics import FirstOrderLag, step_unchecked
from .engine import CompiledEngine
from .errors import ParameterError
from .filters import SafetyFilter, Unfiltered
from .filters.rows import pair_terms
from .filters.safety_filter import _fleet_gamma
from .missions import Missions
from .results import SimResult
from .scenarios import Scenario
from .scenarios.build import aircraft_speeds, build_controller, build_filter, reseed, resolve
from .sensing import nearest_distance
from .sensors import Observations, Sensor, Worlds
from .sim import advance, simulate

__all__ = ["MAX_PACKED_AIRCRAFT", "simulate_many"]

#: Worlds larger than this run alone (the packed metrics look at every pair of a world).
MAX_PACKED_AIRCRAFT = 200


def simulate_many(
    scenarios: Sequence[Scenario],
    seeds: Sequence[int | None] | None = None,
    *,
    record_every: int = 1,
    filtered: bool | Sequence[bool] = True,
) -> list[SimResult]:
    """Run independent scenarios together; the results are those of running each alone.

    Parameters
    ----------
    scenarios : sequence of Scenario
    seeds : sequence of int or None, optional
        One per scenario (overrides its ``sim.seed``, as :func:`~safewing.sim.simulate` does).
    record_every : int
        As for :func:`~safewing.sim.simulate`.
    filtered : bool or sequence of bool
        One for all or one per scenario. False flies the nominal commands clipped to the box
        (``simulate(scenario, safety_filter=Unfiltered(scenario.vehicle))``).

    Returns
    -------
    list of SimResult
        In the order of ``scenarios``.
    """
    scenarios = list(scenarios)
    if seeds is None:
        seeds = [None] * len(scenarios)
    seeds = list(seeds)
    if len(seeds) != len(scenarios):
        raise ParameterError(f"seeds: expected one per scenario ({len(scenarios)}), got {len(seeds)}")
    if not isinstance(record_every, int) or isinstance(record_every, bool) or record_every < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {record_every!r}")
    flags = [filtered] * len(scenarios) if isinstance(filtered, bool) else list(filtered)
    if len(flags) != len(scenarios) or not all(isinstance(flag, (bool, np.bool_)) for flag in flags):
        raise ParameterError(
            f"filtered: expected True, False or one bool per scenario ({len(scenarios)}), got {filtered!r}"
        )
    prepared = []
    for index, (scenario, seed) in enumerate(zip(scenarios, seeds)):
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenarios[{index}]: expected a Scenario, got {type(scenario).__name__}")
        if seed is not None and seed != scenario.sim.seed:
            scenario = reseed(scenario, seed)
        prepared.append(resolve(scenario))
    results: list[SimResult | None] = [None] * len(prepared)

    def alone(index: int) -> None:
        scenario = prepared[index]
        chosen = None if flags[index] else Unfiltered(scenario.vehicle)
        results[index] = simulate(scenario, safety_filter=chosen, record_every=record_every)

    groups: dict[tuple, list[int]] = defaultdict(list)
    for index, scenario in enumerate(prepared):
        key = _group_key(scenario, bool(flags[index]))
        if key is None:
            alone(index)
        else:
            groups[key].append(index)
    for key, members in groups.items():
        if len(members) == 1:
            alone(members[0])
            continue
        batch = [prepared[i] for i in members]
        stepper = _stepper(key, batch)
        if stepper is None:
            for index in members:
                alone(index)
            continue
        for index, result in zip(members, _run_packed(batch, record_every, stepper)):
            results[index] = result
    return [result for result in results if result is not None]


def _group_key(scenario: Scenario, filtered: bool) -> tuple | None:
    """What worlds packed together must share (and which path flies them); None: run alone."""
    if (
        scenario.mission.on_arrival != "loiter"
        or any(craft.spawn_time > 0 for craft in scenario.aircraft)
        or scenario.count > MAX_PACKED_AIRCRAFT
    ):
        return None
    dt = scenario.sim.dt
    # Aircraft with their own cruise speed get a speed wrapper on the nominal controller (which
    # caps every aircraft of the scenario); a world without one must not be packed under it.
    own_speeds = any(craft.speed is not None for craft in scenario.aircraft)
    if not filtered:  # the nominal clipped: no barrier, sensor or cooperation is involved
        if scenario.sim.engine == "compiled":
            return None  # alone, this is refused
        return (
            "unfiltered",
            scenario.vehicle,
            scenario.barrier.d_safe,
            scenario.nominal,
            dt,
            scenario.mission,
            own_speeds,
        )
    if scenario.filter.mode != "decentralized":
        return None
    sensing = scenario.sensing
    ideal = sensing.model(dt).ideal
    cooperative = all(craft.cooperative for craft in scenario.aircraft)
    shared = (
        scenario.vehicle,
        scenario.barrier,
        scenario.alpha,
        sensing,
        scenario.filter,
        scenario.nominal,
        dt,
        scenario.mission,
        scenario.robustness,
        own_speeds,
    )
    compiled = scenario.sim.engine != "reference" and ideal and cooperative and scenario.barrier.kind == "turn"
    if compiled:
        return ("compiled", scenario.sim.engine, *shared)
    if scenario.sim.engine == "compiled":
        return None  # alone, this is refused
    return ("observed" if not ideal or not cooperative else "paper", *shared)


def _stepper(key: tuple, scenarios: list[Scenario]):
    """The packed path for a group (None: the compiled engine refuses its filter, run alone)."""
    if key[0] == "compiled":
        try:
            # Close pairs below the scenario's D_s (the metrics'), not the margin-inflated barrier's.
            engine = CompiledEngine.from_filter(build_filter(scenarios[0]), close_distance=scenarios[0].barrier.d_safe)
            return _CompiledStepper(engine, scenarios)
        except ParameterError:
            return None if key[1] == "compiled" else _ReferenceStepper(scenarios, "paper")
    return _ReferenceStepper(scenarios, key[0])


@dataclass
class _Step:
    """One packed step as the loop needs it (the fields of :class:`safewing.engine.EngineStep`)."""

    u: np.ndarray
    status: np.ndarray
    pairs: np.ndarray
    neighbours: np.ndarray
    min_separation: np.ndarray
    min_barrier: np.ndarray
    close_pairs: np.ndarray
    next_states: np.ndarray


class _CompiledStepper:
    """Every world in one call of the compiled engine (and, with autopilot lag, the lag's
    response to its safe commands integrated for every aircraft at once)."""

    name = "compiled"

    def __init__(self, engine: CompiledEngine, scenarios: list[Scenario]):
        self.engine = engine
        self.segments = _Segments([s.count for s in scenarios])
        self.vehicle = scenarios[0].vehicle  # shared by the group (its key holds it)
        self.lag: FirstOrderLag | None = None

    def step(self, k: int, x: np.ndarray, u_hat: np.ndarray, dt: float):
        segments, vehicle = self.segments, self.vehicle
        if vehicle.autopilot_lag_s > 0 and self.lag is None:  # as simulate: the clipped nominal at the first step
            self.lag = FirstOrderLag(vehicle.autopilot_lag_s, np.clip(u_hat, vehicle.lower, vehicle.upper))
        out = self.engine.step(x, u_hat, dt, world=segments.world, n_worlds=len(segments.counts))
        if self.lag is None:
            return out
        return dataclasses.replace(out, next_states=step_unchecked(x, self.lag(out.u, dt), dt))

    def final(self, states: np.ndarray) -> tuple[float, np.ndarray]:
        last, pairs = self.engine.separation(states)
        return float(last[0]), pairs


class _ReferenceStepper:
    """Every world in one call of the numpy pipeline (the path :func:`safewing.sim.simulate`
    takes alone for these runs), with sensing and metrics restricted to each world.

    ``path``: ``"paper"`` (exact sensing, every aircraft cooperative: split rows),
    ``"observed"`` (each aircraft's rows from its observations), ``"unfiltered"``.
    """

    name = "reference"

    def __init__(self, scenarios: list[Scenario], path: str):
        first = self.first = scenarios[0]
        self.path = path
        self.dt = first.sim.dt
        self.filt = Unfiltered(first.vehicle) if path == "unfiltered" else build_filter(first)
        self.worlds = Worlds([s.count for s in scenarios])
        self.d_safe = first.barrier.d_safe
        model = first.sensing.model(self.dt)
        senses = path == "observed" and self.filt.sensing_range > 0.0 and not model.ideal
        seeds = [s.sim.seed for s in scenarios]
        self.sensor = Sensor(model, self.filt.sensing_range, self.worlds.counts.tolist(), seeds) if senses else None
        if self.sensor is not None:  # one Worlds: the sensor's search and the metrics share a step's distances
            self.worlds = self.sensor.worlds
        cooperative = np.array([craft.cooperative for s in scenarios for craft in s.aircraft], dtype=bool)
        self.cooperative = None if cooperative.all() else cooperative
        self.lag_s = first.vehicle.autopilot_lag_s if first.vehicle.autopilot_lag_s > 0 else None
        self.lag: FirstOrderLag | None = None

    def step(self, k: int, x: np.ndarray, u_hat: np.ndarray, dt: float) -> _Step:
        filt, worlds = self.filt, self.worlds
        vehicle = self.first.vehicle
        if self.lag_s is not None and self.lag is None:
            self.lag = FirstOrderLag(self.lag_s, np.clip(u_hat, vehicle.lower, vehicle.upper))
        if self.path == "unfiltered":
            x_next, out = advance(x, u_hat, filt, dt, autopilot=self.lag)
        elif self.path == "observed":
            observed = self.sensor.observe(k, x) if self.sensor is not None else self._exact(x)
            x_next, out = advance(
                x, u_hat, filt, dt, observations=observed, cooperative=self.cooperative, autopilot=self.lag
            )
        else:  # SafetyFilter.__call__'s own path, with each world's pairs
            filt = cast(SafetyFilter, filt)  # the paper path is only chosen for a SafetyFilter
            nominal = np.clip(u_hat, filt.limits.lower, filt.limits.upper) if filt.clip_nominal else u_hat
            terms = pair_terms(filt.barrier, filt.alpha, x, worlds.pairs(x, filt.sensing_range))
            out = filt._decentralized(nominal, terms, _fleet_gamma(terms, len(x)))
            flown = out.u if self.lag is None else self.lag(out.u, dt)
            x_next = step_unchecked(x, flown, dt)
        separation, close = worlds.nearest(x, self.d_safe)
        barrier = np.full(len(worlds), np.inf)
        if len(out.pairs):
            np.minimum.at(barrier, worlds.world[out.pairs[:, 0]], out.h)
        return _Step(out.u, out.status, out.pairs, out.neighbour_counts(len(x)), separation, barrier, close, x_next)

    def _exact(self, x: np.ndarray) -> Observations:
        """The exact range sensor of each world (what the filter computes alone without a sensor)."""
        pairs = self.worlds.pairs(x, self.filt.sensing_range)
        observer = np.concatenate([pairs[:, 0], pairs[:, 1]])
        target = np.concatenate([pairs[:, 1], pairs[:, 0]])
        order = np.lexsort((target, observer))
        observer, target = observer[order], target[order]
        return Observations(observer, target, x[target])

    def final(self, states: np.ndarray) -> tuple[float, np.ndarray]:
        return nearest_distance(states, self.d_safe)


class _Segments:
    """Worlds as contiguous blocks of the packed fleet, with per-world reductions."""

    def __init__(self, counts: list[int]):
        self.counts = np.array(counts, dtype=np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(np.int64)
        self.world = np.repeat(np.arange(len(counts)), self.counts)

    def max(self, values: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(values, self.offsets, axis=0)

    def sum(self, values: np.ndarray) -> np.ndarray:
        return np.add.reduceat(values, self.offsets, axis=0)

    def block(self, w: int) -> slice:
        return slice(int(self.offsets[w]), int(self.offsets[w] + self.counts[w]))


def _run_packed(scenarios: list[Scenario], record_every: int, stepper) -> list[SimResult]:
    """Run scenarios that share every setting but their aircraft, seed and duration."""
    first = scenarios[0]
    own_speeds = any(craft.speed is not None for s in scenarios for craft in s.aircraft)
    control = build_controller(first, np.concatenate([aircraft_speeds(s) for s in scenarios]) if own_speeds else None)
    limits = first.vehicle
    dt = first.sim.dt
    segments = _Segments([s.count for s in scenarios])
    worlds = len(scenarios)
    steps = np.array([s.steps for s in scenarios])
    horizon = int(steps.max())
    x = np.concatenate([s.initial_states() for s in scenarios])
    count = len(x)
    missions = Missions(
        [np.array(craft.route) for s in scenarios for craft in s.aircraft],
        first.mission.arrival_radius,
        first.mission.on_arrival,
    )
    # Every-step series (T_max (+1), W) and recorded-step arrays of the packed fleet.
    separation = np.full((horizon + 1, worlds), np.inf)
    barrier = np.full((horizon, worlds), np.inf)
    recorded = list(range(0, horizon, record_every))
    states = np.empty((len(recorded) + 1, count, 4))
    u_nominal = np.empty((len(recorded), count, 3))
    u_safe = np.empty((len(recorded), count, 3))
    status = np.empty((len(recorded), count), dtype=np.int8)
    neighbours = np.empty((len(recorded), count), dtype=np.int16)
    pair_log: list[np.ndarray] = []
    final_states = [np.empty((0, 4))] * worlds
    close: list[set] = [set() for _ in range(worlds)]
    counts = np.zeros((worlds, 4), dtype=np.int64)
    commands = _PackedCommands(limits, count, segments)
    liveness = _PackedLiveness(first, scenarios, missions, segments, dt)
    start = time.perf_counter()
    for k in range(horizon):
        t = k * dt
        missions.update(t, x[:, [0, 1, 3]])
        u_hat = np.asarray(control(t, x, missions.goals), dtype=float)
        running = k < steps  # (W,) worlds still flying at this step
        step = stepper.step(k, x, u_hat, dt)
        separation[k, running] = step.min_separation[running]
        barrier[k, running] = step.min_barrier[running]
        if len(step.close_pairs):
            for i, j in step.close_pairs.tolist():
                w = int(segments.world[i])
                if running[w]:
                    base = int(segments.offsets[w])
                    close[w].add((i - base, j - base))
        live = running[segments.world]
        counts[running] += np.bincount(segments.world[live] * 4 + step.status[live], minlength=4 * worlds).reshape(
            worlds, 4
        )[running]
        commands.record(step.u, u_hat, running)
        liveness.record(k, x, step.status, running)
        if k % record_every == 0:
            n = k // record_every
            states[n], u_nominal[n], u_safe[n] = x, u_hat, step.u
            status[n], neighbours[n] = step.status, step.neighbours
            if len(step.pairs):
                pair_log.append(np.column_stack([np.full(len(step.pairs), k), step.pairs]).astype(np.int64))
        x = step.next_states
        for w in np.flatnonzero(steps == k + 1).tolist():
            block = segments.block(w)
            final_states[w] = x[block].copy()
            last, pairs = stepper.final(final_states[w])
            separation[k + 1, w] = last
            close[w].update(map(tuple, pairs.tolist()))
    wall = time.perf_counter() - start
    all_pairs = np.concatenate(pair_log) if pair_log else np.empty((0, 3), dtype=np.int64)
    results = []
    for w, scenario in enumerate(scenarios):
        block = segments.block(w)
        own = range(0, int(steps[w]), record_every)
        rows = len(own)
        base = int(segments.offsets[w])
        mine = (segments.world[all_pairs[:, 1]] == w) & (all_pairs[:, 0] < steps[w]) if len(all_pairs) else []
        pairs = all_pairs[mine] - np.array([0, base, base]) if len(all_pairs) else all_pairs
        stats = {
            "pairs_below_d_safe": len(close[w]),
            "fallback_steps": int(counts[w, 2]),
            "infeasible_steps": int(counts[w, 3]),
            "constrained_steps": int(counts[w, 1]),
            **commands.stats(w),
            **liveness.stats(w),
            "engine": stepper.name,
        }
        results.append(
            SimResult(
                scenario=scenario,
                seed=scenario.sim.seed,
                record_every=record_every,
                times=np.append(np.array(own, dtype=float) * dt, steps[w] * dt),
                states=np.concatenate([states[:rows, block], final_states[w][None]]),
                u_nominal=u_nominal[:rows, block].copy(),
                u_safe=u_safe[:rows, block].copy(),
                status=status[:rows, block].copy(),
                min_separation=separation[: steps[w] + 1, w].copy(),
                min_barrier=barrier[: steps[w], w].copy(),
                neighbours=neighbours[:rows, block].copy(),
                sensed_pairs=np.asarray(pairs, dtype=np.int32).reshape(-1, 3),
                stats=stats,
                wall_time_s=wall * scenario.count / count,
            )
        )
    return results


class _PackedCommands:
    """:class:`safewing.metrics.CommandRecorder` vectorised over the worlds of a packed fleet."""

    def __init__(self, limits, count: int, segments: _Segments):
        self.lower, self.upper = limits.lower, limits.upper
        self.span = self.upper - self.lower
        self.segments = segments
        worlds = len(segments.counts)
        self.previous: np.ndarray | None = None
        self.previous_nominal: np.ndarray | None = None
        self.max_step = np.zeros((worlds, 3))
        self.flips = np.zeros((worlds, 3), dtype=np.int64)
        self.filter_flips = np.zeros((worlds, 3), dtype=np.int64)
        self.streak = np.zeros((count, 3), dtype=np.int64)
        self.longest = np.zeros((worlds, 3), dtype=np.int64)
        self.filter_streak = np.zeros((count, 3), dtype=np.int64)
        self.filter_longest = np.zeros((worlds, 3), dtype=np.int64)
        self.violations = np.zeros(worlds, dtype=np.int64)

    def record(self, u: np.ndarray, u_hat: np.ndarray, running: np.ndarray) -> None:
        segments = self.segments
        outside = ((u < self.lower - 1e-9) | (u > self.upper + 1e-9)).sum(axis=1)
        self.violations += np.where(running, segments.sum(outside), 0)
        nominal = np.clip(u_hat, self.lower, self.upper)
        if self.previous is not None:
            change = np.abs(u - self.previous)
            self.max_step = np.where(running[:, None], np.maximum(self.max_step, segments.max(change)), self.max_step)
            flip = change >= 0.98 * self.span
            nominal_flip = np.abs(nominal - self.previous_nominal) >= 0.98 * self.span
            own = flip & ~nominal_flip
            self.flips += np.where(running[:, None], segments.sum(flip.astype(np.int64)), 0)
            self.filter_flips += np.where(running[:, None], segments.sum(own.astype(np.int64)), 0)
            self.filter_streak = np.where(own, self.filter_streak + 1, 0)
            self.streak = np.where(flip, self.streak + 1, 0)
            self.filter_longest = np.where(
                running[:, None], np.maximum(self.filter_longest, segments.max(self.filter_streak)), self.filter_longest
            )
            self.longest = np.where(running[:, None], np.maximum(self.longest, segments.max(self.streak)), self.longest)
        self.previous = u
        self.previous_nominal = nominal

    def stats(self, w: int) -> dict:
        return {
            "max_command_step": self.max_step[w].copy(),
            "bound_flips": self.flips[w].copy(),
            "filter_bound_flips": self.filter_flips[w].copy(),
            "longest_filter_flip_streak": self.filter_longest[w].copy(),
            "longest_flip_streak": self.longest[w].copy(),
            "actuator_violations": int(self.violations[w]),
        }


class _PackedLiveness:
    """:class:`safewing.metrics.LivenessRecorder` over a packed fleet (aircraft-wise, then split)."""

    def __init__(self, first: Scenario, scenarios: list[Scenario], missions: Missions, segments, dt: float):
        self.missions, self.segments, self.dt = missions, segments, dt
        count = int(segments.counts.sum())
        self.cruise = np.concatenate([aircraft_speeds(s) for s in scenarios])
        self.path = np.zeros(count)
        self.constrained = np.zeros(count)
        self.stuck = np.zeros(count)
        self.previous: np.ndarray | None = None
        self.sample_every = max(1, int(round(1.0 / dt)))
        self.window = max(1, int(round(first.mission.stuck_window_s)))
        self.progress = first.mission.stuck_progress_m
        self.history: list[np.ndarray] = []
        self.start = np.concatenate([s.initial_states()[:, [0, 1, 3]] for s in scenarios])
        self.arrival_radius = first.mission.arrival_radius
        self.routes: np.ndarray | None = None  # every aircraft's route length, once at the end
        self.path_at_arrival = np.full(count, np.nan)
        self.arrived_at = np.full(count, np.nan)

    def record(self, k: int, states: np.ndarray, status: np.ndarray, running: np.ndarray) -> None:
        live = running[self.segments.world]
        missions = self.missions
        # Arrivals after a world's end are not its arrivals.
        fresh = np.isnan(self.arrived_at) & ~np.isnan(missions.arrived_at) & live
        self.arrived_at[fresh] = missions.arrived_at[fresh]
        p = states[:, [0, 1, 3]]
        if self.previous is not None:
            self.path += np.where(live, np.linalg.norm(p - self.previous, axis=1), 0.0)
        self.previous = p
        new = ~np.isnan(self.arrived_at) & np.isnan(self.path_at_arrival)
        self.path_at_arrival[new] = self.path[new]
        self.constrained += np.where(live & (status == 1), self.dt, 0.0)
        if k % self.sample_every:
            return
        distance = np.linalg.norm(p - missions.goals, axis=1)
        self.history.append(distance)
        if len(self.history) > self.window:
            old = self.history.pop(0)
            flying = k * self.dt - missions.spawned_at >= self.window * self.sample_every * self.dt
            waiting = live & np.isnan(self.arrived_at) & flying
            self.stuck += np.where(waiting & (old - distance < self.progress), self.sample_every * self.dt, 0.0)

    def stats(self, w: int) -> dict:
        block = self.segments.block(w)
        if self.routes is None:  # one pass over the packed fleet (not one per world)
            self.routes = np.maximum(self.missions.path_length(self.start) - self.arrival_radius, 0.0)
        routes = self.routes[block]
        return {
            "spawned_at_s": np.zeros(block.stop - block.start),
            "requested_spawn_s": np.zeros(block.stop - block.start),
            "arrived_at_s": self.arrived_at[block].copy(),
            "route_length_m": routes,
            "direct_time_s": routes / self.cruise[block],
            "path_length_m": self.path_at_arrival[block].copy(),
            "constrained_s": self.constrained[block].copy(),
            "stuck_s": self.stuck[block].copy(),
        }
