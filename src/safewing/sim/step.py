"""How a fleet advances one step: the stepper seam and its implementations.

A stepper advances every aircraft of every world by one step of ``dt`` and reports what it did as
a :class:`StepOutcome` (the safe commands, statuses, sensed pairs and barrier values, and per world
the smallest separation and barrier and the pairs closer than D_s). Three implementations:

* :class:`ReferenceStepper`: the readable numpy pipeline, the oracle (the safety filter's call,
  :func:`advance`, with each world's pairs through the filter's ``pairs=`` seam); any filter, sensor
  model, non-cooperative aircraft, autopilot lag;
* :class:`CompiledStepper`: the compiled engine (``safewing.engine``), the same bits, for the
  decentralised turn barrier with an ideal sensor and cooperative aircraft;
* :class:`ExternalStepper`: a method with its own dynamics (native ORCA, anything that maps states
  and nominal commands to next states and applied commands);
* :class:`WindStepper`: either of the first two in a moving air mass (``[wind]``): the filter
  and the integration in the air, the drift of the wind and the gusts added on the ground.

:func:`stepper_for` is the one rule that says which of the first two flies a run: a new compiled
path is one stepper here plus one line there.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, cast, runtime_checkable

import numpy as np

from .. import _validate
from ..dynamics import ChannelLag, FirstOrderLag, step_unchecked
from ..errors import ParameterError
from ..filters import FilterResult, SafetyFilter, SafetyFilterLike
from ..sensing import Observations, Sensor, Worlds, nearest_distance
from ..sensing.tracks import Tracker, TrackStep

if TYPE_CHECKING:  # the plan's type only; the simulator reads plans, never scenarios
    from ..scenarios.build import Plan

__all__ = [
    "CompiledStepper",
    "ExternalStepper",
    "ReferenceStepper",
    "StepOutcome",
    "Stepper",
    "WindStepper",
    "advance",
    "stepper_for",
]


def advance(
    states: np.ndarray,
    u_hat: np.ndarray,
    safety_filter: SafetyFilterLike,
    dt: float,
    *,
    observations: Observations | None = None,
    cooperative: np.ndarray | None = None,
    autopilot: FirstOrderLag | ChannelLag | _Measured | None = None,
    active: np.ndarray | None = None,
    pairs: np.ndarray | None = None,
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
        What each aircraft is told of the others (:class:`safewing.sensing.models.Sensor`); default:
        the exact range sensor.
    cooperative : ndarray (N,) bool, optional
        False for aircraft that ignore the others (default: all cooperative).
    autopilot : FirstOrderLag or ChannelLag, optional
        The aircraft fly its response to the safe command instead of the command itself; a filter
        with ``lags`` reads the inputs it flies (``autopilot.actual``) before the step.
    active : ndarray (N,) bool, optional
        Aircraft in the airspace; the others are neither sensed nor moved (default: all).
    pairs : ndarray (P, 2) int, optional
        The pairs that can see each other (the filter's sensing seam); default: the filter's
        own range sensor.

    Returns
    -------
    next_states : ndarray (N, 4)
    result : FilterResult
        The safe commands that were applied and the numbers behind them.
    """
    dt = _validate.positive("dt", dt)
    if isinstance(safety_filter, SafetyFilter) and safety_filter.lags is not None:  # h_lag: the actual inputs
        if autopilot is None:
            raise ParameterError("lags: expected an autopilot (the lagged plant) to read the actual inputs from")
        result = safety_filter(
            states, u_hat, observations=observations, cooperative=cooperative, active=active, pairs=pairs,
            inputs=autopilot.actual,
        )  # fmt: skip
    elif observations is None and cooperative is None and active is None and pairs is None:
        result = safety_filter(states, u_hat)
    elif pairs is None:
        result = safety_filter(states, u_hat, observations=observations, cooperative=cooperative, active=active)
    elif isinstance(safety_filter, SafetyFilter):
        result = safety_filter(
            states, u_hat, observations=observations, cooperative=cooperative, active=active, pairs=pairs
        )
    else:
        raise ParameterError(f"pairs: expected a SafetyFilter to take them, got {type(safety_filter).__name__}")
    flown = result.u if autopilot is None else autopilot(result.u, dt)
    next_states = step_unchecked(states, flown, dt)
    if active is not None:
        next_states[~active] = states[~active]
    return next_states, result


@dataclass(frozen=True)
class StepOutcome:
    """What a stepper reports of one step of W worlds (N aircraft, P sensed pairs).

    It meets :class:`safewing.sim.StepResult` for a single world (``min_barrier`` is the first
    world's), so recorders read it as they read a filter result.

    Attributes
    ----------
    next_states : ndarray (N, 4)
        States after the step (aircraft outside the airspace held).
    u : ndarray (N, 3)
        The commands applied.
    status : ndarray (N,) int8
        :class:`~safewing.filters.FilterStatus` codes.
    pairs : ndarray (P, 2) int
        Sensed pairs (fleet indices).
    h : ndarray (P,)
        Barrier value of each sensed pair, m.
    neighbours : ndarray (N,) int
        How many aircraft each aircraft senses.
    world_min_separation : ndarray (W,)
        Smallest distance between two aircraft of each world in the airspace at the states
        before the step, m (inf for fewer than two).
    world_min_barrier : ndarray (W,)
        Smallest barrier value over each world's sensed pairs (inf when none), m.
    close_pairs : ndarray (C, 2) int
        Pairs closer than D_s at the states before the step (fleet indices).
    result : FilterResult or None
        The reference pipeline's full result (rows, gamma), for recorders that read it.
    tracks : TrackStep or None
        What the track layer did (tracks, buffers, drops per world); None without tracks.
    geofence_rows, geofence_active : ndarray (N,) or None
        The compiled engine's geofence rows of each aircraft (how many it kept, whether one is
        active; :class:`safewing.engine.EngineStep`); None otherwise (the reference pipeline's
        are in ``result``).
    """

    next_states: np.ndarray
    u: np.ndarray
    status: np.ndarray
    pairs: np.ndarray
    h: np.ndarray
    neighbours: np.ndarray
    world_min_separation: np.ndarray
    world_min_barrier: np.ndarray
    close_pairs: np.ndarray
    result: FilterResult | None = None
    tracks: TrackStep | None = None
    geofence_rows: np.ndarray | None = None
    geofence_active: np.ndarray | None = None

    @property
    def min_barrier(self) -> float:
        """Smallest barrier value of the first world (inf when it senses no pair), m."""
        return float(self.world_min_barrier[0])

    def neighbour_counts(self, count: int) -> np.ndarray:
        """How many aircraft each aircraft senses, (N,)."""
        return self.neighbours


@runtime_checkable
class Stepper(Protocol):
    """Advances a fleet of W worlds by one step (see the module docstring).

    ``name`` is what ``SimResult.stats["engine"]`` records. :meth:`step` gets the step index,
    its time, the states (N, 4), the nominal commands (N, 3) and the aircraft in the airspace
    (None: all); :meth:`final` measures the separation of one world's final state alone (its
    aircraft only, ``active`` of them when not None): ``(distance, close pairs in its indices)``.
    """

    name: str

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        """One step of every world."""
        ...

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        """Separation of one world's final state."""
        ...


def _nearest(states: np.ndarray, active: np.ndarray | None, d_safe: float) -> tuple[float, np.ndarray]:
    """:func:`~safewing.sensing.nearest_distance` of the aircraft in the airspace (fleet indices)."""
    if active is None:
        return nearest_distance(states, d_safe)
    ids = np.flatnonzero(active)
    distance, close = nearest_distance(states[ids], d_safe)
    return distance, ids[close]


class _Lagged:
    """The autopilot between the safe command and the aircraft: a :class:`FirstOrderLag` (one
    lag) or a :class:`ChannelLag` (``[vehicle]``'s per-channel lags) started at the first step
    from the clipped nominal command."""

    def __init__(self, lag_s: float | None, limits, channels=None):
        self.lag_s, self.limits, self.channels = lag_s, limits, channels
        self.lag: FirstOrderLag | ChannelLag | None = None

    def start(self, u_hat: np.ndarray) -> FirstOrderLag | ChannelLag | None:
        if self.lag is None and (self.channels is not None or self.lag_s is not None):
            initial = np.clip(u_hat, self.limits.lower, self.limits.upper)
            if self.channels is not None:
                self.lag = ChannelLag(self.channels, initial)
            elif self.lag_s is not None:
                self.lag = FirstOrderLag(self.lag_s, initial)
        return self.lag


class _Measured:
    """The inputs another plant reports it flies (``actual``), for a filter with ``lags``; the
    commands pass unchanged (that plant integrates them)."""

    def __init__(self, actual: np.ndarray):
        self.actual = actual

    def __call__(self, command: np.ndarray, dt: float) -> np.ndarray:
        return command


class ReferenceStepper:
    """Every world in one call of the numpy pipeline (:func:`advance`), with sensing and metrics
    restricted to each world.

    A single world senses as its filter does alone; packed worlds give the filter each world's
    pairs (:meth:`safewing.sensing.worlds.Worlds.pairs`) through its ``pairs=`` seam, or each world's
    observations (a sensor model, non-cooperative aircraft), so no aircraft senses another world.

    Parameters
    ----------
    plans : sequence of Plan
        One per world; they share the filter, sensor model and lag (equal packing keys).
    """

    name = "reference"

    def __init__(self, plans: Sequence[Plan]):
        first = plans[0]
        self.filt = first.safety_filter
        self.dt = first.dt
        self.d_safe = first.d_safe
        self.worlds = Worlds([p.count for p in plans])
        senses = self.filt.sensing_range > 0.0 and not first.sensor_model.ideal
        counts = [p.count for p in plans]
        tracking = first.tracking if senses else None
        self.tracker = Tracker(tracking, counts) if tracking is not None else None
        self.flown: np.ndarray | None = None  # what every aircraft was commanded last step (tracks)
        wants = {"with_inputs": True} if self.tracker is not None else {}
        if not senses:
            self.sensor = None
        elif len(plans) == 1:
            self.sensor = Sensor(first.sensor_model, self.filt.sensing_range, counts[0], first.seed, **wants)
        else:
            seeds = [p.seed for p in plans]
            self.sensor = Sensor(first.sensor_model, self.filt.sensing_range, counts, seeds, **wants)
            self.worlds = self.sensor.worlds  # one Worlds: the sensor's search and the metrics share distances
        cooperative = np.concatenate([p.cooperative for p in plans])
        self.cooperative = None if cooperative.all() else cooperative
        self.lagged = _Lagged(first.autopilot_lag_s, first.limits, first.channel_lags)
        # A plant that flies the commands itself (JSBSim) and reports the inputs it flies: () -> (N, 3).
        self.measured: Callable[[], np.ndarray] | None = None
        # The packed paths: the filter's own (paper) path with each world's pairs, each aircraft's
        # rows from its observations, or nothing to sense.
        self.paper = isinstance(self.filt, SafetyFilter) and self.sensor is None and self.cooperative is None

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        filt, worlds = self.filt, self.worlds
        lag: FirstOrderLag | ChannelLag | _Measured | None = self.lagged.start(u_hat)
        if self.measured is not None:  # another plant flies the commands and reports its inputs
            lag = _Measured(self.measured())
        observed: Observations | None
        if self.tracker is not None:  # the tracks between the sensor and the filter
            reports = self.sensor.observe(k, states, self.flown)  # type: ignore[union-attr]
            observed = self.tracker.update(k, reports, states)
        else:
            observed = self.sensor.observe(k, states) if self.sensor is not None else None
        if len(worlds) == 1:
            x_next, out = advance(
                states, u_hat, filt, self.dt, observations=observed, cooperative=self.cooperative, autopilot=lag,
                active=active,
            )  # fmt: skip
            separation, close = _nearest(states, active, self.d_safe)
            separations = np.array([separation])
        else:
            if active is not None:
                raise ParameterError("active: packed worlds fly every aircraft (spawns and removals fly alone)")
            if filt.sensing_range <= 0.0:  # senses nobody (Unfiltered)
                x_next, out = advance(states, u_hat, filt, self.dt, autopilot=lag)
            elif self.paper:
                pairs = worlds.pairs(states, filt.sensing_range)
                x_next, out = advance(states, u_hat, filt, self.dt, autopilot=lag, pairs=pairs)
            else:
                reports = observed if self.sensor is not None else self._exact(states)
                x_next, out = advance(
                    states, u_hat, filt, self.dt, observations=reports, cooperative=self.cooperative, autopilot=lag
                )
            separations, close = worlds.nearest(states, self.d_safe)
        barrier = np.full(len(worlds), np.inf)
        if len(out.pairs):
            np.minimum.at(barrier, worlds.world[out.pairs[:, 0]], out.h)
        neighbours = out.neighbour_counts(len(states))
        tracks = None
        if self.tracker is not None:
            self.flown, tracks = out.u, self.tracker.last
        return StepOutcome(
            x_next, out.u, out.status, out.pairs, out.h, neighbours, separations, barrier, close, out, tracks
        )

    def _exact(self, states: np.ndarray) -> Observations:
        """The exact range sensor of each world (what the filter computes alone without a sensor)."""
        pairs = self.worlds.pairs(states, self.filt.sensing_range)
        observer = np.concatenate([pairs[:, 0], pairs[:, 1]])
        target = np.concatenate([pairs[:, 1], pairs[:, 0]])
        order = np.lexsort((target, observer))
        observer, target = observer[order], target[order]
        return Observations(observer, target, states[target])

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        return _nearest(states, active, self.d_safe)


def _plain(array: np.ndarray, width: int) -> bool:
    """A C-contiguous float64 array of shape (N, width)."""
    return (
        type(array) is np.ndarray
        and array.dtype == np.float64
        and array.ndim == 2
        and array.shape[1] == width
        and array.flags.c_contiguous
    )


def _hidden_worlds(worlds: Worlds, active: np.ndarray | None) -> tuple[np.ndarray | None, int]:
    """World ids for the engine: each world's, and one world of its own for every aircraft outside
    the airspace (so it is neither sensed nor measured)."""
    if active is None:
        return (None, 1) if len(worlds) == 1 else (worlds.world, len(worlds))
    world = worlds.world.copy()
    outside = np.flatnonzero(~active)
    world[outside] = len(worlds) + np.arange(len(outside))
    return world, len(worlds) + len(outside)


class CompiledStepper:
    """Every world in one call of the compiled engine (with autopilot lag, the lag's response to
    its safe commands integrated for every aircraft at once).

    Parameters
    ----------
    plans : sequence of Plan
        One per world (equal packing keys), flown with the first plan's filter.

    Raises
    ------
    ParameterError
        When the engine does not support the filter (``safewing.engine.SUPPORTED``).
    """

    name = "compiled"

    def __init__(self, plans: Sequence[Plan]):
        from ..engine import CompiledEngine  # numba: imported when a compiled run starts

        first = plans[0]
        # from_filter refuses what it cannot fly (another filter, barrier or class-K function).
        # Close pairs below the plan's D_s (what the metrics measure), which is the barrier's.
        self.engine = CompiledEngine.from_filter(cast(SafetyFilter, first.safety_filter), close_distance=first.d_safe)
        self.worlds = Worlds([p.count for p in plans])
        self.dt = first.dt
        self.lagged = _Lagged(first.autopilot_lag_s, first.limits, first.channel_lags)
        self.one_world = np.zeros(self.worlds.total, dtype=np.int64)  # the world ids of one world

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        lag = self.lagged.start(u_hat)
        world, count = _hidden_worlds(self.worlds, active)
        if _plain(states, 4) and _plain(u_hat, 3) and len(u_hat) == len(states) and math.isfinite(u_hat.sum()):
            # The loop's own states (the plan's, then the engine's) and finite commands: the
            # engine's step without its checks, the same result.
            ids = self.one_world if world is None else world
            if len(ids) != len(states):
                ids = self.one_world = np.zeros(len(states), dtype=np.int64)
            fenced = None if active is None else np.ascontiguousarray(active, dtype=np.bool_)
            out = self.engine.step_unchecked(states, u_hat, self.dt, ids, count, fenced)
        else:  # anything else through the checks (their one-line message)
            out = self.engine.step(states, u_hat, self.dt, world=world, n_worlds=count, fenced=active)
        x_next = out.next_states if lag is None else step_unchecked(states, lag(out.u, self.dt), self.dt)
        if active is not None:
            x_next = x_next.copy()
            x_next[~active] = states[~active]
        worlds = len(self.worlds)
        return StepOutcome(
            x_next,
            out.u,
            out.status,
            out.pairs,
            out.h,
            out.neighbours,
            out.min_separation[:worlds],
            out.min_barrier[:worlds],
            out.close_pairs,
            geofence_rows=out.geofence_rows,
            geofence_active=out.geofence_active,
        )

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        world, count = _hidden_worlds(Worlds([len(states)]), active)
        separations, close = self.engine.separation(states, world, count)
        return float(separations[0]), close

    def final_worlds(self, states: list[np.ndarray]) -> list[tuple[float, np.ndarray]]:
        """:meth:`final` of several worlds whose aircraft are all in the airspace, in one call
        (each world's pairs alone, as the packed steps measure them)."""
        worlds = Worlds([len(s) for s in states])
        separations, close = self.engine.separation(np.concatenate(states), worlds.world, len(worlds))
        owner = worlds.world[close[:, 0]] if len(close) else np.empty(0, dtype=np.int64)
        return [(float(separations[w]), close[owner == w] - worlds.offsets[w]) for w in range(len(states))]


#: ``dynamics(t, states, u_hat, active) -> (next_states, applied_commands)``, shapes (N, 4), (N, 3);
#: ``active`` is None (every aircraft in the airspace) or the (N,) bool mask of those that are.
Dynamics = Callable[[float, np.ndarray, np.ndarray, "np.ndarray | None"], tuple[np.ndarray, np.ndarray]]


class ExternalStepper:
    """A method with its own dynamics as a stepper: it maps states and nominal commands to the
    next states and the commands it applied; it evaluates no barrier (statuses unconstrained).

    Parameters
    ----------
    dynamics : callable
        ``dynamics(t, states, u_hat, active) -> (next_states, u)`` with states (N, 4), nominal
        commands (N, 3) and ``active`` the (N,) bool mask of the aircraft in the airspace (None:
        all); it flies and senses only those, the others are held here.
    d_safe : float
        D_s, m (the close pairs the metrics count).
    name : str
        What ``SimResult.stats["engine"]`` records.
    """

    def __init__(self, dynamics: Dynamics, d_safe: float, name: str = "external"):
        if not callable(dynamics):
            raise ParameterError(f"dynamics: expected a callable (t, states, u_hat, active), got {dynamics!r}")
        self.dynamics = dynamics
        self.d_safe = _validate.positive("d_safe", d_safe)
        self.name = name

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        x_next, u = self.dynamics(t, states, u_hat, active)
        x_next = np.array(x_next, dtype=float)
        if x_next.shape != states.shape:
            raise ParameterError(f"dynamics: expected next states of shape {states.shape}, got {x_next.shape}")
        if active is not None:
            x_next[~active] = states[~active]
        result = FilterResult.unconstrained(u)
        separation, close = _nearest(states, active, self.d_safe)
        neighbours = np.zeros(len(states), dtype=np.int64)
        return StepOutcome(
            x_next, result.u, result.status, result.pairs, result.h, neighbours, np.array([separation]),
            np.array([math.inf]), close, result,
        )  # fmt: skip

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        return _nearest(states, active, self.d_safe)


def stepper_for(plans: Sequence[Plan], wants_internals: bool = False) -> Stepper:
    """The stepper that flies these plans (one run, or worlds with equal packing keys).

    The compiled engine flies every run it supports (``sim.engine = "auto"``: a decentralised
    :class:`~safewing.filters.SafetyFilter` with the turn barrier, an ideal sensor, cooperative
    aircraft, no recorder that reads the filter's rows); the reference pipeline the rest.
    ``sim.engine = "compiled"`` refuses a run the engine cannot fly, ``"reference"`` never uses it.
    A plan with a wind (``plan.wind``) flies the chosen stepper inside a :class:`WindStepper`
    (the drift added on the ground, the same on both engines); a JSBSim plant flies its own wind.

    Parameters
    ----------
    plans : sequence of Plan
    wants_internals : bool
        A recorder reads the filter's rows (only the reference pipeline has them).
    """
    first = plans[0]
    if first.plant is not None:  # JSBSim flies the safe commands of the kinematic stepper's filter (and its wind)
        calm = [dataclasses.replace(p, plant=None, wind=None) for p in plans]
        return _jsbsim(plans, stepper_for(calm, wants_internals))
    if first.wind is not None:  # the filter and the integration in the air, the drift on the ground
        return WindStepper(plans, stepper_for([dataclasses.replace(p, wind=None) for p in plans], wants_internals))
    choice = first.engine
    if choice == "reference":
        return ReferenceStepper(plans)
    reasons = []
    if first.safety_filter.sensing_range > 0.0 and not first.sensor_model.ideal:
        reasons.append("a sensor model")
    if not all(p.cooperative.all() for p in plans):
        reasons.append("non-cooperative aircraft")
    if wants_internals:
        reasons.append("a recorder that reads the filter's rows")
    problem = "; ".join(reasons) if reasons else None
    if problem is None:
        try:
            return CompiledStepper(plans)
        except ParameterError as exc:
            problem = str(exc)
    if choice == "compiled":
        raise ParameterError(f"sim.engine: expected a run the compiled engine supports, got one with {problem}")
    return ReferenceStepper(plans)


class WindStepper:
    """A kinematic stepper in a moving air mass: ``W`` uniform, plus each aircraft's gusts.

    The states hold ground positions and air headings. The inner stepper (reference or compiled,
    the same bits) filters and integrates the commands in the air; this one adds the drift of
    the step, ``(W + g_i) dt`` with the gust ``g_i`` of :class:`safewing.plants.wind.DrydenGusts`
    held over the step, to every aircraft in the airspace. A uniform ``W`` moves every aircraft
    alike, so relative positions, headings and barrier values are those of calm air: the
    barrier is exact in the air-mass frame, while goals and arrivals stay on the ground
    (docs/real-aircraft.md). Gusts differ between aircraft; ``robustness.margin = "auto"`` covers
    them (:func:`safewing.scenarios.build.gust_margin`).

    Parameters
    ----------
    plans : sequence of Plan
        One per world (equal packing keys, so one wind), with ``wind`` set.
    inner : Stepper
        The stepper of the same plans in calm air.
    """

    def __init__(self, plans: Sequence[Plan], inner: Stepper):
        from ..plants.wind import DrydenGusts

        first = plans[0]
        if first.wind is None:
            raise ParameterError("plans: expected plans with a wind, got calm ones")
        self.inner = inner
        self.name = inner.name
        self.dt = first.dt
        self.velocity = np.asarray(first.wind.velocity, dtype=float)
        self.gusts = None
        if first.wind.gusty:
            speeds = np.clip(np.concatenate([p.cruise_speeds for p in plans]), first.limits.v_min, first.limits.v_max)
            speeds = np.maximum(speeds, 1e-3)  # v_min = 0 (straight barrier): the spectra need V > 0
            seeds = [p.seed for p in plans]
            self.gusts = DrydenGusts(
                first.wind.turbulence, first.wind.height_m, speeds, first.dt, seeds, [p.count for p in plans]
            )

    def step(self, k: int, t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None) -> StepOutcome:
        outcome = self.inner.step(k, t, states, u_hat, active)
        drift = np.broadcast_to(self.velocity, (len(states), 3))
        if self.gusts is not None:
            drift = drift + self.gusts.velocity(states[:, 2])
            self.gusts.advance()
        moved = outcome.next_states.copy()
        moved[:, [0, 1, 3]] += drift * self.dt
        if active is not None:
            moved[~active] = states[~active]
        return dataclasses.replace(outcome, next_states=moved)

    def final(self, states: np.ndarray, active: np.ndarray | None) -> tuple[float, np.ndarray]:
        return self.inner.final(states, active)


def _jsbsim(plans: Sequence[Plan], inner: Stepper) -> Stepper:
    """:class:`safewing.sim.jsbsim.JSBSimStepper` (jsbsim imported when a JSBSim run starts)."""
    from .jsbsim import JSBSimStepper

    return JSBSimStepper(plans, inner)
