"""Closed-loop simulation: :func:`advance` (one step) and :func:`simulate` (the loop).

``simulate(scenario, seed)`` is a pure function of its arguments: the same scenario and seed
give identical arrays. It writes no files and draws nothing (see :mod:`safewing.runs` and
:mod:`safewing.plots`). Data flow of one step: states -> nominal commands -> sensed pairs ->
barrier values and rows (vectorised over pairs) -> one small QP per aircraft (batched) ->
exact zero-order-hold integration -> recorders.

:func:`advance` is that step without the nominal controller and the recorders, for callers that
drive the loop themselves (a Gymnasium shield, a BlueSky plugin). What a run measures is decided
by recorders (:mod:`safewing.metrics`); metrics that must see every step (minimum separation,
barrier, command steps, bound-to-bound flips, statuses) are kept every step even when the
trajectory itself is only recorded every ``record_every`` steps.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from . import _validate
from .controllers import Controller
from .dynamics import FirstOrderLag, step_unchecked
from .errors import ParameterError
from .filters import FilterResult, SafetyFilterLike
from .metrics import Recorder, RecorderOutput, RunInfo, SeparationRecorder, StepData, default_recorders
from .missions import Missions
from .results import SimResult
from .scenarios import Scenario
from .scenarios.build import aircraft_speeds, build_controller, build_filter, reseed, resolve
from .sensing import positions
from .sensors import Observations, Sensor, SensorModel

__all__ = ["advance", "collect_result", "missions_of", "safe_spawn_check", "simulate"]


def advance(
    states: np.ndarray,
    u_hat: np.ndarray,
    safety_filter: SafetyFilterLike,
    dt: float,
    *,
    observations: Observations | None = None,
    cooperative: np.ndarray | None = None,
    autopilot: FirstOrderLag | None = None,
    active: np.ndarray | None = None,
) -> tuple[np.ndarray, FilterResult]:
    """One closed-loop step: filter the nominal commands, then integrate exactly for ``dt``.

    Parameters
    ----------
    states : ndarray (N, 4)
        ``[px, py, theta, pz]`` (m, m, rad, m).
    u_hat : ndarray (N, 3)
        Nominal commands ``[v, omega, zeta]``.
    safety_filter : SafetyFilterLike
        E.g. :func:`safewing.scenarios.build.build_filter` of a scenario, or ``Unfiltered``.
    dt : float
        Step, s (the command is held constant over it).
    observations : Observations, optional
        What each aircraft is told of the others (:class:`safewing.sensors.Sensor`); default:
        the exact range sensor.
    cooperative : ndarray (N,) bool, optional
        False for aircraft that ignore the others (default: all cooperative).
    autopilot : FirstOrderLag, optional
        The aircraft fly its response to the safe command instead of the command itself.
    active : ndarray (N,) bool, optional
        Aircraft in the airspace; the others are neither sensed nor moved (default: all).

    Returns
    -------
    next_states : ndarray (N, 4)
    result : FilterResult
        The safe commands that were applied and the numbers behind them.
    """
    dt = _validate.positive("dt", dt)
    if observations is None and cooperative is None and active is None:
        result = safety_filter(states, u_hat)
    else:
        result = safety_filter(states, u_hat, observations=observations, cooperative=cooperative, active=active)
    flown = result.u if autopilot is None else autopilot(result.u, dt)
    next_states = step_unchecked(states, flown, dt)
    if active is not None:
        next_states[~active] = states[~active]
    return next_states, result


def simulate(
    scenario: Scenario,
    seed: int | None = None,
    *,
    controller: Controller | None = None,
    safety_filter: SafetyFilterLike | None = None,
    record_every: int = 1,
    recorders: Sequence[Recorder] = (),
    progress: Callable[[int, int], None] | None = None,
    sensor: SensorModel | None = None,
    cooperative: np.ndarray | None = None,
    autopilot_lag_s: float | None = None,
) -> SimResult:
    """Run a scenario in closed loop.

    Parameters
    ----------
    scenario : Scenario
        Resolved first (:func:`safewing.scenarios.build.resolve`): the result records the
        numbers flown.
    seed : int, optional
        Overrides ``scenario.sim.seed``. It seeds the scenario's random generators (formation
        noise, random traffic): a scenario with a formation is re-expanded with it.
    controller : callable (t, states, goals) -> u_hat, optional
        A user's nominal controller; default: the scenario's.
    safety_filter : SafetyFilter or Unfiltered, optional
        Default: the scenario's (:func:`~safewing.scenarios.build.build_filter`).
        ``Unfiltered(limits)`` flies the nominal commands clipped to the box.
    record_every : int
        Record states and commands every this many steps (metrics still see every step).
    recorders : sequence of Recorder
        Extra per-step measurements; their arrays land in ``SimResult.extras`` as
        ``"name.key"`` and their statistics in ``SimResult.stats`` as ``"name.key"``.
    progress : callable (step, steps), optional
        Called about a hundred times during the run.
    sensor : SensorModel, optional
        Noise, missed detections, latency, update rate (:mod:`safewing.sensors`); default: the
        scenario's ``[sensing]`` keys. Its random draws are hashes of the run's seed, the step,
        the observer and the target (:class:`safewing.sensors.Sensor`). Metrics measure the truth.
    cooperative : array_like (N,) bool, optional
        False for aircraft that fly their nominal and ignore the others; default: the
        aircraft's ``cooperative`` keys.
    autopilot_lag_s : float, optional
        Time constant of a first-order autopilot between the safe command and the aircraft;
        default ``vehicle.autopilot_lag_s`` (0: none).

    Notes
    -----
    Missions (``[mission]``, the aircraft's ``waypoints`` and ``spawn_time``) decide the goal
    the controller is given at every step and which aircraft are in the airspace
    (:class:`safewing.missions.Missions`); an aircraft enters only where every pair it would
    form with the aircraft in range has ``h >= 0`` (and distance >= D_s).
    """
    if not isinstance(record_every, int) or isinstance(record_every, bool) or record_every < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {record_every!r}")
    for extra in recorders:
        if not isinstance(extra, Recorder):
            raise ParameterError(f"recorders: expected objects with name, start, record and finish, got {extra!r}")
    if seed is not None and seed != scenario.sim.seed:
        scenario = reseed(scenario, seed)
    scenario = resolve(scenario)
    filt = safety_filter if safety_filter is not None else build_filter(scenario)
    control = controller if controller is not None else build_controller(scenario)
    dt, steps = scenario.sim.dt, scenario.sim.steps
    x = scenario.initial_states()
    count = len(x)

    model = sensor if sensor is not None else scenario.sensing.model(dt)
    # A filter that senses nobody (Unfiltered) is told nothing: no sensor to run.
    senses = filt.sensing_range > 0.0
    sensing = Sensor(model, filt.sensing_range, count, scenario.sim.seed) if senses and not model.ideal else None
    if cooperative is None:
        cooperative = np.array([craft.cooperative for craft in scenario.aircraft])
    mask = np.asarray(cooperative, dtype=bool)
    if mask.shape != (count,):
        raise ParameterError(f"cooperative: expected {count} flags (one per aircraft), got shape {mask.shape}")
    flags = None if mask.all() else mask
    if autopilot_lag_s is None:
        autopilot_lag_s = scenario.vehicle.autopilot_lag_s or None
    lag = None
    missions = missions_of(scenario)
    spawn_check = safe_spawn_check(scenario.barrier.d_safe, getattr(filt, "barrier", None), filt.sensing_range)
    wants_internals = any(getattr(r, "needs_filter_result", False) for r in recorders)
    engine = _choose_engine(
        scenario.sim.engine, filt, _reference_only(sensing, flags, wants_internals), scenario.barrier.d_safe
    )
    core = default_recorders()
    separation_recorder = next(r for r in core if isinstance(r, SeparationRecorder))
    everyone = [*core, *recorders]
    info = RunInfo(scenario, count, steps, dt, record_every, scenario.vehicle, missions, aircraft_speeds(scenario))
    for recorder in everyone:
        recorder.start(info)
    report_every = max(1, steps // 100)
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt
        missions.update(t, positions(x), functools.partial(spawn_check, states=x))
        active = None if missions.active.all() else missions.active.copy()
        u_hat = np.asarray(control(t, x, missions.goals), dtype=float)
        if u_hat.shape != (count, 3):
            raise ParameterError(f"controller: expected commands of shape ({count}, 3), got {u_hat.shape}")
        if autopilot_lag_s is not None and lag is None:
            lag = FirstOrderLag(autopilot_lag_s, np.clip(u_hat, scenario.vehicle.lower, scenario.vehicle.upper))
        if engine is not None:
            x_next, out, data = _compiled_step(engine, k, t, x, u_hat, dt, active, lag)
        else:
            observed = sensing.observe(k, x) if sensing is not None else None
            x_next, out = advance(
                x, u_hat, filt, dt, observations=observed, cooperative=flags, autopilot=lag, active=active
            )
            data = StepData(k, t, x, u_hat, out, active)
        for recorder in everyone:
            recorder.record(data)
        x = x_next
        if progress is not None and (k % report_every == 0 or k == steps - 1):
            progress(k + 1, steps)
    if engine is not None:  # the final state's separation, from the engine's cell list
        world, worlds = _worlds(missions.active if not missions.active.all() else None, count)
        separations, close = engine.separation(x, world, worlds)
        separation_recorder.measured_final(float(separations[0]), close)
    result = collect_result(scenario, record_every, core, recorders, x, time.perf_counter() - start)
    result.stats["engine"] = "compiled" if engine is not None else "reference"
    return result


def collect_result(
    scenario: Scenario,
    record_every: int,
    core: Sequence[Recorder],
    recorders: Sequence[Recorder],
    final_states: np.ndarray,
    wall_time_s: float,
) -> SimResult:
    """Finish every recorder and assemble the :class:`SimResult` (for loops other than
    :func:`simulate`'s own, e.g. a comparison method with its own dynamics).

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario that was flown.
    record_every : int
    core : sequence of Recorder
        :func:`safewing.metrics.default_recorders`, started and fed by the loop.
    recorders : sequence of Recorder
        The extra recorders (their arrays land in ``extras``, their stats as ``"name.key"``).
    final_states : ndarray (N, 4)
    wall_time_s : float
    """
    outputs = [recorder.finish(final_states) for recorder in [*core, *recorders]]
    arrays: dict[str, np.ndarray] = {}
    stats: dict = {}
    for output in outputs[: len(core)]:
        arrays.update(output.arrays)
        stats.update(output.stats)
    extras = _namespaced(recorders, outputs[len(core) :], stats)
    return SimResult(
        scenario=scenario,
        seed=scenario.sim.seed,
        record_every=record_every,
        stats=stats,
        extras=extras,
        wall_time_s=wall_time_s,
        **arrays,
    )


def missions_of(scenario: Scenario) -> Missions:
    """The :class:`~safewing.missions.Missions` of a scenario's aircraft and ``[mission]`` section.

    Parameters
    ----------
    scenario : Scenario
    """
    mission = scenario.mission
    return Missions(
        [np.array(craft.route) for craft in scenario.aircraft],
        mission.arrival_radius,
        mission.on_arrival,
        np.array([craft.spawn_time for craft in scenario.aircraft]),
    )


def _reference_only(sensing, flags, wants_internals) -> list[str]:
    """What in a run only the reference pipeline does (empty: the compiled engine can run it).

    Autopilot lag is not among them: the engine computes the safe commands from the true states
    as the reference filter does, and the loop integrates the lag's response to them with
    :func:`safewing.dynamics.step_unchecked` (:func:`_compiled_step`).
    """
    reasons = []
    if sensing is not None:
        reasons.append("a sensor model")
    if flags is not None:
        reasons.append("non-cooperative aircraft")
    if wants_internals:
        reasons.append("a recorder that reads the filter's rows")
    return reasons


def _choose_engine(choice: str, filt: SafetyFilterLike, reasons: list[str], d_safe: float):
    """The compiled engine for ``sim.engine = "auto" | "compiled"`` when it can run, else None.

    Its close pairs are those closer than the scenario's ``d_safe`` (what the metrics measure),
    not the filter's barrier's, which a robustness margin inflates.
    """
    if choice == "reference":
        return None
    problem = "; ".join(reasons) if reasons else None
    engine = None
    if problem is None:
        from .engine import CompiledEngine

        try:
            engine = CompiledEngine.from_filter(filt, close_distance=d_safe)  # type: ignore[arg-type]
        except ParameterError as exc:
            problem = str(exc)
    if engine is None and choice == "compiled":
        raise ParameterError(f"sim.engine: expected a run the compiled engine supports, got one with {problem}")
    return engine


def _worlds(active: np.ndarray | None, count: int) -> tuple[np.ndarray | None, int]:
    """World ids that hide inactive aircraft: world 0 is the airspace, each other aircraft its own."""
    if active is None:
        return None, 1
    world = np.zeros(count, dtype=np.int64)
    outside = np.flatnonzero(~active)
    world[outside] = 1 + np.arange(len(outside))
    return world, 1 + len(outside)


class _CompiledResult:
    """A compiled step seen as recorders see a filter result (:class:`~safewing.metrics.StepResult`)."""

    __slots__ = ("_min_barrier", "_neighbours", "h", "pairs", "status", "u")

    def __init__(self, step):
        self.u, self.status, self.pairs, self.h = step.u, step.status, step.pairs, step.h
        self._neighbours = step.neighbours
        self._min_barrier = float(step.min_barrier[0])

    @property
    def min_barrier(self) -> float:
        """Smallest barrier value over the sensed pairs of the airspace (inf when none), m."""
        return self._min_barrier

    def neighbour_counts(self, count: int) -> np.ndarray:
        """How many aircraft each aircraft senses, (N,)."""
        return self._neighbours


def _compiled_step(engine, k, t, x, u_hat, dt, active, autopilot=None):
    """One step on the compiled engine; with ``autopilot``, the aircraft fly its response to the
    engine's safe commands (integrated as :func:`advance` does) instead of the commands."""
    world, worlds = _worlds(active, len(x))
    step = engine.step(x, u_hat, dt, world=world, n_worlds=worlds)
    x_next = step.next_states if autopilot is None else step_unchecked(x, autopilot(step.u, dt), dt)
    if active is not None:
        x_next = x_next.copy()
        x_next[~active] = x[~active]
    out = _CompiledResult(step)
    data = StepData(k, t, x, u_hat, out, active, float(step.min_separation[0]), step.close_pairs)
    return x_next, out, data


def safe_spawn_check(d_safe: float, barrier=None, sensing_range: float = math.inf):
    """``check(i, active, states)``: may aircraft ``i`` enter now? Distance >= D_s to everyone and,
    with a barrier, ``h >= 0`` in every pair it would form within sensing range.

    :func:`simulate` holds a spawn with the barrier of the filter it flies (none for a filter
    without one: the distance alone); the comparison harness holds the spawns of methods with
    their own dynamics (MVP, native ORCA) by the distance alone.

    Parameters
    ----------
    d_safe : float
        m.
    barrier : safewing.PairBarrier, optional
        Checked on the pairs the new aircraft would form within ``sensing_range``.
    sensing_range : float
        m.
    """

    def check(i: int, active: np.ndarray, states: np.ndarray) -> bool:
        others = np.flatnonzero(active)
        if not others.size:
            return True
        distance = np.linalg.norm(positions(states)[others] - positions(states)[i], axis=1)
        if np.any(distance < d_safe):
            return False
        near = others[distance <= sensing_range]
        if barrier is None or not near.size:
            return True
        first, second = np.minimum(near, i), np.maximum(near, i)
        h = barrier.for_pairs(first, second).value(states[first], states[second])
        return bool(np.all(h >= 0.0))

    return check


def _namespaced(recorders: Sequence[Recorder], outputs: list[RecorderOutput], stats: dict) -> dict:
    extras: dict[str, np.ndarray] = {}
    for recorder, output in zip(recorders, outputs):
        for key, value in output.arrays.items():
            extras[f"{recorder.name}.{key}"] = np.asarray(value)
        for key, value in output.stats.items():
            stats[f"{recorder.name}.{key}"] = value
    return extras
