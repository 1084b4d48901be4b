r"""ORCA (optimal reciprocal collision avoidance, van den Berg et al.) through pyrvo's RVO2.

Two ways of flying it, both on the scenario's nominal commands:

``orca`` (:class:`OrcaFilter`, projected onto the fixed-wing limits)
    A safety filter in the sense of :class:`safewing.filters.SafetyFilterLike`. Each step every
    aircraft's *preferred velocity* is where its nominal command would take it: speed
    ``clip(v_hat, v_min, v_max)`` along ``theta + clip(omega_hat, +-omega_max) dt``. RVO2 is given
    the true positions and current velocities, computes the ORCA velocities, and each is
    projected onto what a fixed-wing aircraft can fly in one step: speed clipped to
    ``[v_min, v_max]``, heading change clipped to ``+-omega_max dt`` (a velocity shorter than
    1e-6 m/s, ORCA asking to stop, keeps the heading). The command ``[v, dtheta / dt, zeta_hat]``
    is integrated by the same exact unicycle step as every other method.

``orca-native`` (:func:`native_stepper`, holonomic)
    The peer as it is: RVO2 owns the positions and moves each agent along its ORCA velocity
    (any direction, any speed up to ``v_max``, no minimum speed). The preferred velocity points
    at the goal with the speed the scenario's controller would command if the aircraft already
    faced its goal, clipped to ``[0, v_max]`` (the point controller: ``min(k |goal - p|, v_max)``).
    The heading recorded is the direction of the velocity; the commands recorded are the speed
    and the heading change per second, so the actuator-violation count says how far it is from
    flyable. ORCA is planar: altitude follows the nominal climb command clipped to the box.

Parameters shared by both (documented choices, :class:`OrcaSettings`): agent radius
``d_safe / 2 + radius_margin`` (margin 0.5 m: two agents keep 6 m apart, 1 m above D_s = 5 m),
time horizon 10 s (at the head-on closing speed of 40 m/s ORCA reacts 400 m out, about the
sensing range), neighbour distance = the sensing range (350 m when unlimited), at most 16
neighbours. RVO2 computes in 32-bit floats: at 10 km from the origin positions are good to
about 1 mm.

Geofences (``[[geofence]]`` tables, docs/geofences.md): both are given the regions as RVO2's
static obstacles (``add_obstacle``, :func:`rvo_obstacles`), with the obstacle time horizon equal
to the agents' one: a keep-out polygon as it is (counter-clockwise), a keep-out circle as the
regular 32-gon around it (its edges touch the circle: the obstacle covers the disc), the keep-in
area as a clockwise boundary (RVO2 keeps agents inside a clockwise obstacle; a keep-in circle as
the 32-gon inside it). ORCA is planar: altitude bounds and keep-out volumes' floors and tops are
not given (a keep-out volume is an obstacle at every altitude). The geofence metrics of the
summary measure the true regions.

Spawns and removals (traffic flows, ``on_arrival = "remove"``): RVO2 cannot add an agent to a
running simulation's neighbour structure cheaply nor remove one, so every aircraft is an agent
from the start and an aircraft outside the airspace is *parked*: placed at rest far from the
airspace and from every other parked agent (:func:`park_position`, beyond any neighbour
distance), with a zero preferred velocity. An aircraft that spawns is moved to its entry state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate
from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from ..filters import FilterResult
from ..scenarios import Scenario
from ..scenarios.build import build_controller, resolve
from ..sim import simulate
from .base import (
    MethodRun,
    MethodUnavailable,
    comparison_recorders,
    fly,
    method_run,
    peer_refusal,
    plain_result,
    record_every_for,
)

__all__ = [
    "OrcaFilter",
    "OrcaMethod",
    "OrcaNativeMethod",
    "OrcaSettings",
    "native_stepper",
    "orca_available",
    "park_position",
    "project",
    "rvo_obstacles",
]

#: Where parked agents sit: this far out along +x, m (float32 keeps about 1 m there).
PARK_DISTANCE = 1.0e7


def orca_available() -> str | None:
    """None when pyrvo imports, else the reason."""
    try:
        import pyrvo  # noqa: F401
    except ImportError as exc:
        return f"pyrvo is not installed ({exc}); pip install 'safewing[compare]'"
    return None


def _rvo():
    reason = orca_available()
    if reason is not None:
        raise MethodUnavailable(reason)
    import pyrvo

    return pyrvo


@dataclass(frozen=True)
class OrcaSettings:
    """RVO2 agent settings (see the module docstring for the choices).

    Parameters
    ----------
    radius_margin : float
        Added to ``d_safe / 2`` for the agent radius, m, >= 0.
    time_horizon : float
        ORCA's time horizon tau, s, > 0.
    neighbour_distance : float or None
        m; None: the scenario's sensing range (350 m when unlimited).
    max_neighbours : int
    """

    radius_margin: float = 0.5
    time_horizon: float = 10.0
    neighbour_distance: float | None = None
    max_neighbours: int = 16

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius_margin", _validate.nonnegative("radius_margin", self.radius_margin))
        object.__setattr__(self, "time_horizon", _validate.positive("time_horizon", self.time_horizon))
        if self.neighbour_distance is not None:
            object.__setattr__(
                self, "neighbour_distance", _validate.positive("neighbour_distance", self.neighbour_distance)
            )
        if isinstance(self.max_neighbours, bool) or not isinstance(self.max_neighbours, int) or self.max_neighbours < 1:
            raise ParameterError(f"max_neighbours: expected an integer >= 1, got {self.max_neighbours!r}")

    def radius(self, scenario: Scenario) -> float:
        """Agent radius, m."""
        return 0.5 * scenario.barrier.d_safe + self.radius_margin

    def neighbours_within(self, scenario: Scenario) -> float:
        """Neighbour distance, m."""
        if self.neighbour_distance is not None:
            return self.neighbour_distance
        return 350.0 if math.isinf(scenario.sensing.range) else scenario.sensing.range


def park_position(i: int, neighbour_distance: float) -> tuple[float, float]:
    """Where agent ``i`` waits while its aircraft is outside the airspace, m.

    ``PARK_DISTANCE`` out along +x, the agents ``10 x neighbour_distance`` apart, so that no
    parked agent is anyone's neighbour.
    """
    return PARK_DISTANCE + 10.0 * float(neighbour_distance) * i, 0.0


def _park(simulator, ids: np.ndarray, neighbour_distance: float) -> None:
    """Park the agents ``ids`` (aircraft that left the airspace or are not in it yet): at rest,
    nowhere near anyone. Once parked they stay there (no velocity, no neighbour) until moved."""
    for i in ids:
        simulator.set_agent_position(int(i), park_position(int(i), neighbour_distance))
        simulator.set_agent_velocity(int(i), (0.0, 0.0))
        simulator.set_agent_pref_velocity(int(i), (0.0, 0.0))


#: Sides of the polygon that stands for a circular region in RVO2.
CIRCLE_SIDES = 32


def rvo_obstacles(scenario: Scenario) -> list[list[tuple[float, float]]]:
    """The scenario's geofences as RVO2 obstacles: vertex lists, counter-clockwise for a keep-out
    zone (a circle as the regular polygon around it), clockwise for the keep-in area (a circle
    as the regular polygon inside it). Regions without a shape (altitude bounds) give none."""
    obstacles = []
    angles = 2.0 * np.pi * np.arange(CIRCLE_SIDES) / CIRCLE_SIDES
    for item in scenario.geofences:
        region = item.region
        if region.shape is None:
            continue
        keep_in = region.kind == "keep_in"
        if region.shape == "circle":
            assert region.center is not None and region.radius is not None
            # around the circle for a zone (edges tangent), inside it for the keep-in area
            reach = region.radius if keep_in else region.radius / math.cos(math.pi / CIRCLE_SIDES)
            vertices = np.column_stack([np.cos(angles), np.sin(angles)]) * reach + np.asarray(region.center)
        else:
            vertices = np.asarray(region.vertices)  # counter-clockwise (Region stores them so)
        if keep_in:
            vertices = vertices[::-1]
        obstacles.append([(float(x), float(y)) for x, y in vertices])
    return obstacles


def _new_simulator(pyrvo, dt: float, positions: np.ndarray, velocities: np.ndarray, settings: OrcaSettings,
                   scenario: Scenario, max_speed: float):  # fmt: skip
    simulator = pyrvo.RVOSimulator()
    simulator.set_time_step(float(dt))
    radius = settings.radius(scenario)
    neighbours = settings.neighbours_within(scenario)
    for p, v in zip(positions, velocities, strict=True):
        simulator.add_agent(
            (float(p[0]), float(p[1])),
            float(neighbours),
            settings.max_neighbours,
            float(settings.time_horizon),
            float(settings.time_horizon),
            float(radius),
            float(max_speed),
            (float(v[0]), float(v[1])),
        )
    obstacles = rvo_obstacles(scenario)
    for vertices in obstacles:
        simulator.add_obstacle(vertices)
    if obstacles:
        simulator.process_obstacles()
    return simulator


class OrcaFilter:
    """ORCA velocities projected onto the fixed-wing limits, as a safety filter.

    ``filter(states, u_hat) -> FilterResult`` (commands inside the box, no barrier pairs).
    Stateful: it remembers each aircraft's last applied speed (its current velocity for RVO2);
    use one filter per run.

    Parameters
    ----------
    scenario : Scenario
        For the limits, dt, D_s and sensing range.
    settings : OrcaSettings
    """

    def __init__(self, scenario: Scenario, settings: OrcaSettings | None = None):
        self.pyrvo = _rvo()
        self.scenario = scenario
        self.limits: FixedWingLimits = scenario.vehicle
        self.dt = scenario.sim.dt
        self.settings = settings or OrcaSettings()
        self.sensing_range = self.settings.neighbours_within(scenario)
        self.simulator: Any = None  # pyrvo's simulator, made at the first call
        self.speed: np.ndarray | None = None
        self.parked: np.ndarray | None = None  # agents parked outside the airspace

    def __call__(self, states, u_hat, observations=None, cooperative=None, active=None) -> FilterResult:
        if observations is not None or cooperative is not None:
            raise ParameterError("orca: expected the exact sensor and a cooperative fleet (ORCA has no such model)")
        states = _validate.state_array("states", states, 4)
        u_hat = _validate.state_array("u_hat", u_hat, 3)
        limits, dt = self.limits, self.dt
        nominal = limits.clip(u_hat)
        theta = states[:, 2]
        if self.speed is None:
            self.speed = nominal[:, 0].copy()
        velocity = self.speed[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
        preferred_heading = theta + nominal[:, 1] * dt
        preferred = nominal[:, :1] * np.column_stack([np.cos(preferred_heading), np.sin(preferred_heading)])
        if self.simulator is None:
            self.simulator = _new_simulator(
                self.pyrvo, dt, states[:, :2], velocity, self.settings, self.scenario, limits.v_max
            )
        simulator = self.simulator
        inside = np.ones(len(states), dtype=bool) if active is None else np.asarray(active, dtype=bool)
        if self.parked is None:
            self.parked = np.zeros(len(states), dtype=bool)
        for i in np.flatnonzero(inside):  # the aircraft in the airspace; the parked agents stay put
            simulator.set_agent_position(int(i), (float(states[i, 0]), float(states[i, 1])))
            simulator.set_agent_velocity(int(i), (float(velocity[i, 0]), float(velocity[i, 1])))
            simulator.set_agent_pref_velocity(int(i), (float(preferred[i, 0]), float(preferred[i, 1])))
        _park(simulator, np.flatnonzero(~inside & ~self.parked), self.sensing_range)
        self.parked = ~inside
        simulator.do_step()
        wanted = np.array([simulator.get_agent_velocity(i).to_tuple() for i in range(len(states))])
        u = project(states, wanted, nominal[:, 2], limits, dt)
        self.speed = u[:, 0].copy()
        return plain_result(u)


def project(
    states: np.ndarray, velocity: np.ndarray, zeta: np.ndarray, limits: FixedWingLimits, dt: float
) -> np.ndarray:
    """Fixed-wing commands closest to planar velocities: speed and one step's heading change clipped.

    Parameters
    ----------
    states : ndarray (N, 4)
    velocity : ndarray (N, 2)
        Wanted planar velocities, m/s.
    zeta : ndarray (N,)
        Climb commands, m/s (clipped to the box).
    limits : FixedWingLimits
    dt : float
        s.

    Returns
    -------
    ndarray (N, 3)
        ``[clip(|v|, v_min, v_max), clip(wrap(atan2(v) - theta), +-omega_max dt) / dt, zeta]``.
    """
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    wanted = np.arctan2(velocity[:, 1], velocity[:, 0])
    change = np.arctan2(np.sin(wanted - states[:, 2]), np.cos(wanted - states[:, 2]))
    change = np.where(speed > 1e-6, change, 0.0)
    omega = np.clip(change / dt, -limits.omega_max, limits.omega_max)
    return np.column_stack(
        [np.clip(speed, limits.v_min, limits.v_max), omega, np.clip(zeta, -limits.zeta_max, limits.zeta_max)]
    )


def native_stepper(scenario: Scenario, settings: OrcaSettings | None = None):
    """The holonomic ORCA step for :func:`safewing.methods.base.fly` (see the module docstring)."""
    pyrvo = _rvo()
    settings = settings or OrcaSettings()
    limits, dt = scenario.vehicle, scenario.sim.dt
    goals = scenario.goals()
    control = build_controller(scenario)
    start = scenario.initial_states()
    simulator = _new_simulator(pyrvo, dt, start[:, :2], np.zeros((len(start), 2)), settings, scenario, limits.v_max)
    count = len(start)
    reach = settings.neighbours_within(scenario)
    parked = np.zeros(count, dtype=bool)

    def stepper(t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None):
        offset = goals[:, :2] - states[:, :2]
        distance = np.hypot(offset[:, 0], offset[:, 1])
        bearing = np.arctan2(offset[:, 1], offset[:, 0])
        facing = states.copy()
        facing[:, 2] = bearing
        speed = np.clip(np.asarray(control(t, facing, goals), dtype=float)[:, 0], 0.0, limits.v_max)
        speed = np.where(distance > 1e-9, speed, 0.0)
        inside = np.ones(count, dtype=bool) if active is None else active
        for i in np.flatnonzero(inside):  # the parked agents keep a zero preferred velocity
            simulator.set_agent_pref_velocity(int(i), (float(speed[i] * math.cos(bearing[i])),
                                                       float(speed[i] * math.sin(bearing[i]))))  # fmt: skip
        for j in np.flatnonzero(parked & inside):  # spawned: from its entry state
            simulator.set_agent_position(int(j), (float(states[j, 0]), float(states[j, 1])))
        _park(simulator, np.flatnonzero(~inside & ~parked), reach)
        parked[:] = ~inside
        simulator.do_step()
        position = np.array([simulator.get_agent_position(i).to_tuple() for i in range(count)])
        velocity = np.array([simulator.get_agent_velocity(i).to_tuple() for i in range(count)])
        moving = np.hypot(velocity[:, 0], velocity[:, 1])
        heading = np.where(moving > 1e-6, np.arctan2(velocity[:, 1], velocity[:, 0]), states[:, 2])
        change = np.arctan2(np.sin(heading - states[:, 2]), np.cos(heading - states[:, 2]))
        zeta = np.clip(u_hat[:, 2], -limits.zeta_max, limits.zeta_max)
        following = np.column_stack([position, states[:, 2] + change, states[:, 3] + zeta * dt])
        applied = np.column_stack([moving, change / dt, zeta])
        applied[~inside] = limits.clip(u_hat[~inside])  # parked: the clipped nominal (as simulate's)
        return following, applied

    return stepper


def _refuse(method, scenario: Scenario) -> None:
    reason = method.refuses(scenario)
    if reason is not None:
        raise ParameterError(f"method: {reason}")


class OrcaMethod:
    """ORCA projected onto the fixed-wing limits (:class:`OrcaFilter`).

    Parameters
    ----------
    settings : OrcaSettings, optional
    """

    name = "orca"
    description = "RVO2 ORCA (pyrvo), velocities projected onto the fixed-wing limits"

    def __init__(self, settings: OrcaSettings | None = None):
        self.settings = settings or OrcaSettings()

    def available(self) -> str | None:
        return orca_available()

    def refuses(self, scenario: Scenario) -> str | None:
        return peer_refusal(scenario, self.name, lag=False)  # simulate lags its commands

    def run(self, scenario: Scenario) -> MethodRun:
        scenario = resolve(scenario)
        _refuse(self, scenario)
        result = simulate(
            scenario,
            safety_filter=OrcaFilter(scenario, self.settings),
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        s = self.settings
        reach = s.neighbours_within(scenario)
        notes = f"radius={s.radius(scenario):g} m, tau={s.time_horizon:g} s, neighbours<={reach:g} m"
        return method_run(self.name, result, notes)


class OrcaNativeMethod(OrcaMethod):
    """Holonomic ORCA (:func:`native_stepper`).

    Parameters
    ----------
    settings : OrcaSettings, optional
    """

    name = "orca-native"
    description = "RVO2 ORCA (pyrvo), holonomic agents (no fixed-wing limits)"

    def refuses(self, scenario: Scenario) -> str | None:
        return peer_refusal(scenario, self.name)

    def run(self, scenario: Scenario) -> MethodRun:
        scenario = resolve(scenario)
        _refuse(self, scenario)
        result = fly(
            scenario,
            native_stepper(scenario, self.settings),
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        s = self.settings
        notes = f"holonomic; radius={s.radius(scenario):g} m, tau={s.time_horizon:g} s"
        return method_run(self.name, result, notes)
