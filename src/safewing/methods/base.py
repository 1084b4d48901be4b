r"""What every method shares: the ``Method`` protocol, the extra recorders (arrival, turn
smoothness) and ``fly``, the loop for methods with their own dynamics.

Every method flies the same :class:`~safewing.scenarios.Scenario`: the same aircraft, limits,
nominal guidance (the scenario's controller), time step, duration and metrics. A method returns
a :class:`MethodRun`: the run's :class:`~safewing.metrics.Summary` (same keys for every method,
from :func:`safewing.metrics.summarize` of a :class:`~safewing.results.SimResult`) plus the
comparison's own numbers (:data:`EXTRA_KEYS`).

Arrival
    An aircraft has *arrived* the first time its 3-D distance to its goal is at most
    :data:`ARRIVAL_RADIUS` = 50 m. Its *delay* is its arrival time minus the time it asked to
    enter (its ``spawn_time``, 0 unless it comes from a flow; a held entry counts as delay)
    minus its direct flight time ``(|goal - start| - 50 m) / v_cruise``: the straight line flown
    at the nominal cruise speed (``nominal.speed`` of the heading controller, its default the
    middle of ``[v_min, v_max]``; ``v_max`` for the point controller, which saturates there
    until about ``v_max / k`` from the goal). Unfiltered flight of the heading controller on a
    circle has delays of about 0.

Smoothness
    ``mean_turn_accel`` is the mean over aircraft and steps of ``|omega_k - omega_{k-1}| / dt``
    (rad/s^2) of the applied turn-rate commands: how hard a method works the turn actuator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import ParameterError
from ..filters import FilterResult, Unfiltered
from ..metrics import Summary, summarize
from ..results import SimResult
from ..scenarios import Scenario
from ..scenarios.build import aircraft_speeds, cruise_speed, plan
from ..sim import ExternalStepper, Recorder, RecorderOutput, RunInfo, StepData
from ..sim import fly as fly_plans

__all__ = [
    "ARRIVAL_RADIUS",
    "EXTRA_KEYS",
    "ArrivalRecorder",
    "Method",
    "MethodRun",
    "MethodUnavailable",
    "SmoothnessRecorder",
    "comparison_recorders",
    "cruise_speed",
    "fly",
    "peer_refusal",
    "plain_result",
    "record_every_for",
]

#: Distance to the goal at which an aircraft counts as arrived, m.
ARRIVAL_RADIUS = 50.0

#: The comparison's numbers on top of the Summary keys.
EXTRA_KEYS = ("arrival_fraction", "mean_delay_s", "max_delay_s", "mean_turn_accel", "throughput")


class MethodUnavailable(RuntimeError):
    """A method's package is not installed (the method is skipped, with this message)."""


@dataclass
class MethodRun:
    """What one method did on one scenario.

    Attributes
    ----------
    method : str
    summary : Summary
        :func:`safewing.metrics.summarize` of the run (the same keys for every method).
    extra : dict
        :data:`EXTRA_KEYS`: ``arrival_fraction`` (0..1, None without goals), ``mean_delay_s`` and
        ``max_delay_s`` over the arrived aircraft (None when none arrived), ``mean_turn_accel``
        (rad/s^2), ``throughput`` (aircraft-steps per second of wall time).
    result : SimResult
        The run's arrays (for figures).
    notes : str
        Method-specific remarks (settings, caveats).
    """

    method: str
    summary: Summary
    extra: dict[str, Any]
    result: SimResult
    notes: str = ""

    @property
    def row(self) -> dict[str, Any]:
        """The summary and the extra numbers in one flat mapping (per-component dicts kept)."""
        return {"method": self.method, **self.summary, **self.extra, "notes": self.notes}


@runtime_checkable
class Method(Protocol):
    """A collision-avoidance method the comparison and campaigns can fly.

    ``name`` is its key on the command line; ``available()`` says whether its package is
    installed (a reason string when not, None when it is); ``refuses(scenario)`` says what of
    the scenario it cannot fly (a reason string, None when it can fly all of it: a campaign's
    ``check`` and ``run`` refuse such a variant before any job); ``run(scenario)`` flies the
    resolved scenario with the scenario's nominal controller, limits, dt and duration and
    returns a :class:`MethodRun`.
    """

    name: str
    description: str

    def available(self) -> str | None: ...

    def refuses(self, scenario: Scenario) -> str | None: ...

    def run(self, scenario: Scenario) -> MethodRun: ...


def peer_refusal(scenario: Scenario, name: str, lag: bool = True) -> str | None:
    """What a peer method (its own model of the world: exact positions of cooperative aircraft)
    cannot fly in ``scenario``: a sensor model, non-cooperative aircraft and (``lag``: its own
    dynamics, which have none) an autopilot lag; None when it can fly all of it.

    Parameters
    ----------
    scenario : Scenario
    name : str
        The method's name, for the message.
    lag : bool
        Refuse ``vehicle.autopilot_lag_s > 0`` too.
    """
    sensing = scenario.sensing
    models = [
        key
        for key, on in (
            ("sensing.position_noise_m", sensing.position_noise_m > 0.0),
            ("sensing.heading_noise", sensing.heading_noise > 0.0),
            ("sensing.dropout", sensing.dropout > 0.0),
            ("sensing.falloff_m", sensing.falloff_m > 0.0 and sensing.edge_probability < 1.0),
            ("sensing.latency_s", sensing.latency_s > 0.0),
            ("sensing.update_rate_hz", math.isfinite(sensing.update_rate_hz)),
        )
        if on
    ]
    if models:
        return f"{name} senses exact states (it has no sensor model), got {', '.join(models)}"
    if not all(craft.cooperative for craft in scenario.aircraft):
        return f"{name} expects a cooperative fleet (it has no model of non-cooperative aircraft)"
    lag_s = scenario.vehicle.autopilot_lag_s
    if lag and lag_s is not None and lag_s > 0.0:
        return f"{name} flies its own dynamics (without autopilot lag), got vehicle.autopilot_lag_s = {lag_s!r}"
    return None


def record_every_for(scenario: Scenario) -> int:
    """Record the trajectory about every 0.5 s (metrics still see every step)."""
    return max(1, round(0.5 / scenario.sim.dt))


class ArrivalRecorder:
    """First time each aircraft is within :data:`ARRIVAL_RADIUS` of its goal, and its delay."""

    name = "arrival"

    def __init__(self, radius: float = ARRIVAL_RADIUS):
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise ParameterError(f"radius: expected a number > 0 (m), got {radius!r}")
        self.radius = float(radius)

    def start(self, info: RunInfo) -> None:
        scenario = info.scenario
        self.goals = scenario.goals()
        start = scenario.initial_states()
        distance = np.linalg.norm(self.goals - start[:, [0, 1, 3]], axis=1)
        self.direct = np.maximum(distance - self.radius, 0.0) / aircraft_speeds(scenario)
        self.requested = np.array([craft.spawn_time for craft in scenario.aircraft], dtype=float)
        self.arrival = np.full(info.count, np.nan)
        self.dt = info.dt
        self.steps = info.steps

    def _check(self, k: int, states: np.ndarray) -> None:
        waiting = np.isnan(self.arrival)
        if not waiting.any():
            return
        distance = np.linalg.norm(self.goals - states[:, [0, 1, 3]], axis=1)
        self.arrival[waiting & (distance <= self.radius)] = k * self.dt

    def record(self, step: StepData) -> None:
        self._check(step.k, step.states)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        self._check(self.steps, final_states)
        arrived = ~np.isnan(self.arrival)
        delay = self.arrival[arrived] - self.requested[arrived] - self.direct[arrived]
        stats = {
            "fraction": float(arrived.mean()) if len(arrived) else None,
            "mean_delay_s": float(delay.mean()) if delay.size else None,
            "max_delay_s": float(delay.max()) if delay.size else None,
        }
        return RecorderOutput({"time_s": self.arrival, "direct_s": self.direct}, stats)


class SmoothnessRecorder:
    """Mean absolute change of the applied turn-rate command per second, rad/s^2."""

    name = "smoothness"

    def start(self, info: RunInfo) -> None:
        self.dt = info.dt
        self.previous: np.ndarray | None = None
        self.total = 0.0
        self.count = 0

    def record(self, step: StepData) -> None:
        omega = step.result.u[:, 1]
        if self.previous is not None:
            self.total += float(np.abs(omega - self.previous).sum())
            self.count += omega.size
        self.previous = omega.copy()

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        mean = self.total / (self.count * self.dt) if self.count else 0.0
        return RecorderOutput(stats={"mean_turn_accel": mean})


def comparison_recorders() -> list[Recorder]:
    """Fresh arrival and smoothness recorders for one run."""
    return [ArrivalRecorder(), SmoothnessRecorder()]


def extra_numbers(result: SimResult) -> dict[str, Any]:
    """:data:`EXTRA_KEYS` of a run flown with :func:`comparison_recorders`."""
    stats = result.stats
    count = result.states.shape[1]
    wall = max(result.wall_time_s, 1e-9)
    return {
        "arrival_fraction": stats["arrival.fraction"],
        "mean_delay_s": stats["arrival.mean_delay_s"],
        "max_delay_s": stats["arrival.max_delay_s"],
        "mean_turn_accel": stats["smoothness.mean_turn_accel"],
        "throughput": count * result.steps / wall,
    }


def method_run(name: str, result: SimResult, notes: str = "") -> MethodRun:
    """Package a run flown with :func:`comparison_recorders` as a :class:`MethodRun`."""
    return MethodRun(name, summarize(result), extra_numbers(result), result, notes)


def plain_result(u: np.ndarray) -> FilterResult:
    """A :class:`FilterResult` for methods that evaluate no barrier: commands ``u``, no pairs."""
    return FilterResult.unconstrained(u)


#: ``stepper(t, states, u_hat, active) -> (next_states, applied_commands)``, shapes (N, 4), (N, 3);
#: ``active`` is None (every aircraft in the airspace) or the (N,) bool mask of those that are.
Stepper = Callable[[float, np.ndarray, np.ndarray, "np.ndarray | None"], tuple[np.ndarray, np.ndarray]]


def fly(
    scenario: Scenario,
    stepper: Stepper,
    *,
    initial_states: np.ndarray | None = None,
    record_every: int = 1,
    recorders: Sequence[Recorder] = (),
) -> SimResult:
    """Fly a scenario with a method's own dynamics: :func:`safewing.sim.fly` with an
    :class:`~safewing.sim.ExternalStepper`.

    Each step: the missions spawn, pass waypoints and remove aircraft exactly as in
    :func:`~safewing.sim.simulate` (a later spawn is held while it would be closer than D_s to
    an aircraft in the airspace: the distance alone, the rule for a filter without a barrier);
    ``u_hat`` from the scenario's controller at the current states; ``stepper(t, states, u_hat,
    active)`` returns the next states and the commands it applied (what the command recorders
    see). ``active`` is None while every aircraft is in the airspace, else the mask of those that
    are: a stepper flies and senses only those, and the states of the others are held whatever
    it returns. The recorders are simulate's own plus ``recorders``, so
    :func:`safewing.metrics.summarize` reads the result exactly as it reads a
    :func:`~safewing.sim.simulate` run.

    Parameters
    ----------
    scenario : Scenario
        Resolved here.
    stepper : callable
        ``stepper(t, states (N, 4), u_hat (N, 3), active (N,) bool or None) -> (states (N, 4), u (N, 3))``.
    initial_states : ndarray (N, 4), optional
        Default: the scenario's.
    record_every : int
    recorders : sequence of Recorder
    """
    run = plan(scenario, safety_filter=Unfiltered(scenario.vehicle))  # its own dynamics: no barrier of ours
    if initial_states is not None:
        run = replace(run, initial_states=np.array(initial_states, dtype=float))
    external = ExternalStepper(stepper, run.d_safe)
    return fly_plans([run], external, record_every=record_every, recorders=recorders)[0]
