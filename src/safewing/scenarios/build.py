"""Scenario -> objects: the one place a :class:`Scenario` becomes barriers, filters and controllers.

:func:`plan` turns a scenario into a :class:`Plan`, everything a run needs (filter, controller,
sensor model, cooperative mask, autopilot lag, routes, spawn times, arrival rule, initial
states, steps, dt, D_s and the key that says which runs may be packed together): the simulator
(:mod:`safewing.sim`) reads the plan and never a scenario section.

:func:`resolve` turns every derived setting into numbers once (``barrier.eps = "auto"`` becomes
the m^2 value of :func:`safewing.barriers.turn.recommended_eps` for the scenario's dt and range),
so the scenario a run records is the scenario it flew: re-running a run folder's
``scenario.toml`` gives the same result even if the rule changes later. The builders take a
resolved scenario (they resolve an unresolved one themselves) and look kinds up in the
registries of :mod:`safewing.scenarios.registry`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .. import _validate
from ..barriers import PairBarrier, SensorCompatible, TurnBarrier, evading_speed
from ..barriers.geofence import GeofenceBarrier, Region
from ..barriers.lag import ChannelLags
from ..barriers.turn import recommended_eps
from ..controllers import AltitudeLayers, Arrive, Controller, CruiseSpeeds, GoAround, WindCorrection
from ..errors import ParameterError, ScenarioError
from ..filters import SafetyFilter, SafetyFilterLike, Unfiltered
from ..plants.config import JSBSimConfig
from ..plants.wind import Wind, gust_bound, wind_velocity
from ..sensing import SensorModel
from ..sensing.tracks import TrackModel
from .generators import expand_flows, expand_formation
from .registry import ALPHAS, BARRIERS, CONTROLLERS
from .schema import Scenario, aircraft_columns
from .schema import cruise_speed as schema_cruise_speed

__all__ = [
    "MAX_PACKED_AIRCRAFT",
    "PAPER_SETTINGS",
    "Plan",
    "aircraft_speeds",
    "alpha_lag",
    "auto_alpha",
    "build_alpha",
    "build_barrier",
    "build_controller",
    "build_filter",
    "certain_range",
    "cruise_speed",
    "gust_margin",
    "packed_controller",
    "plan",
    "reseed",
    "resolve",
    "robust_margin",
    "track_model",
]


#: The overrides that turn a scenario's product defaults into the paper's exact settings
#: (docs/discrete-time.md, docs/liveness.md): the continuous-time barrier, the SI metric, the
#: unclipped nominal, the fallback that holds ``h`` (docs/real-aircraft.md), level flight, the
#: nominal's own turn near the goal.
PAPER_SETTINGS = (
    "barrier.eps=0",
    "filter.weights=identity",
    "filter.clip_nominal=false",
    "filter.fallback=hold",
    "nominal.layer_spacing=0",
    "nominal.approach=direct",
)


def resolve(scenario: Scenario) -> Scenario:
    """The same scenario with every ``"auto"`` replaced by the number it stands for.

    * ``barrier.eps = "auto"`` becomes ``recommended_eps`` of the turn barrier at ``sim.dt`` and
      the sensing range (unlimited when the barrier is not sensor compatible), and 0 for barrier
      kinds other than ``"turn"`` (no amplitude to smooth);
    * ``robustness.margin = "auto"`` becomes :func:`robust_margin` of the declared bounds;
    * ``alpha.kind`` / ``alpha.gain = "auto"`` become the class-K function :func:`auto_alpha`
      chooses for the declared lag.
    * ``sensing.tracks = "auto"`` becomes ``"on"`` with a sensor model (it stays ``"auto"``, off,
      with the ideal sensor, so those scenarios read and write as before).

    A resolved scenario is returned unchanged (the same object).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Scenario
        With numbers only (what a run folder records).
    """
    if scenario.robustness.margin == "auto":
        scenario = replace(scenario, robustness=replace(scenario.robustness, margin=robust_margin(scenario)))
    if scenario.alpha.kind == "auto" or scenario.alpha.gain == "auto":
        kind, gain = auto_alpha(scenario)
        scenario = replace(scenario, alpha=replace(scenario.alpha, kind=kind, gain=gain))
    if scenario.sensing.tracks == "auto" and scenario.sensing.tracked(scenario.sim.dt):
        scenario = replace(scenario, sensing=replace(scenario.sensing, tracks="on"))
    config = scenario.barrier
    if config.eps != "auto":
        return scenario
    if config.kind != "turn":
        return replace(scenario, barrier=replace(config, eps=0.0))
    plain = BARRIERS.build("turn", replace(scenario, barrier=replace(config, eps=0.0)))
    if float(scenario.robustness.margin) > 0.0:  # the cap keeps xi > 0 for the distance certified
        plain = plain.with_buffer(float(scenario.robustness.margin))
    sensing = scenario.sensing.range if config.sensor_compatible else math.inf
    return replace(scenario, barrier=replace(config, eps=recommended_eps(plain, scenario.sim.dt, sensing)))


#: The turn lag the class-K rule assumes on the JSBSim plant when ``[vehicle]`` declares none, s
#: (the package's UAV behind its autopilot: a 13 deg/s turn-rate step reaches 63 % in 0.6-1.0 s;
#: docs/real-aircraft.md). ``safewing identify`` measures an aircraft's own.
JSBSIM_TURN_LAG_S = 0.7

#: The linear class-K gain for a turn lag ``tau`` is ``LAG_GAIN / tau`` (1/s; docs/real-aircraft.md).
LAG_GAIN = 0.5


def channel_lags(scenario: Scenario) -> ChannelLags | None:
    """The lag of each channel the kinematic plant flies (:class:`~safewing.barriers.lag.ChannelLags`).

    Each per-channel key of ``[vehicle]`` that is set, else ``vehicle.autopilot_lag_s``; the
    dead time ``vehicle.dead_time_s`` (0 when not set). None when neither lags.
    """
    plant, tau = scenario.plant, float(scenario.vehicle.autopilot_lag_s)

    def pick(value: float | None) -> float:
        return tau if value is None else float(value)

    lags = ChannelLags(
        turn_s=pick(plant.turn_lag_s),
        speed_up_s=pick(plant.speed_up_lag_s),
        slow_down_s=pick(plant.slow_down_lag_s),
        climb_s=pick(plant.climb_lag_s),
        dead_time_s=0.0 if plant.dead_time_s is None else float(plant.dead_time_s),
    )
    return lags if lags.any else None


def alpha_lag(scenario: Scenario) -> float:
    """The turn lag the class-K rule is chosen for, s: ``vehicle.turn_lag_s`` when set, else
    ``vehicle.autopilot_lag_s``, or ``JSBSIM_TURN_LAG_S`` on the JSBSim plant when none is
    declared (0: the kinematic model)."""
    turn = scenario.plant.turn_lag_s
    tau = float(scenario.vehicle.autopilot_lag_s if turn is None else turn)
    if tau == 0.0 and scenario.plant.model == "jsbsim":
        return JSBSIM_TURN_LAG_S
    return tau


def auto_alpha(scenario: Scenario) -> tuple[str, float]:
    """``(alpha.kind, alpha.gain)`` for ``"auto"`` (docs/real-aircraft.md, "The class-K function").

    With no lag (:func:`alpha_lag` = 0) the paper's cubic ``0.1 h^3``. With a lag ``tau > 0``,
    ``kind = "auto"`` and ``gain = "auto"``: the linear ``alpha(h) = (0.5 / tau) h``, whose slope
    stays below the rate ``1 / tau`` at which the aircraft follows its command (the cubic's
    slope ``0.3 h^2`` is 7-25 1/s where it engages, at h = 5-9 m). A given kind keeps it (gain
    ``"auto"``: 0.1 for the cubic, ``0.5 / tau`` for the linear, 1 without a lag); a given gain
    with ``kind = "auto"`` is the cubic's (what such a file meant before the rule).
    """
    config = scenario.alpha
    tau = alpha_lag(scenario)
    kind = config.kind
    if kind == "auto":
        kind = "linear" if tau > 0.0 and config.gain == "auto" else "cubic"
    if config.gain != "auto":
        return kind, float(config.gain)
    if kind == "cubic":
        return kind, 0.1
    return kind, (LAG_GAIN / tau if tau > 0.0 else 1.0)


def robust_margin(scenario: Scenario) -> float:
    """The margin (m added to D_s inside the barrier) that covers the scenario's declared errors.

    ``m = e_p + 2 r e_th`` (docs/robustness.md), with ``r`` the evading turn radius and

    * ``e_p = k sqrt(3) s_p + v_max a + v_max dt + 2 (v_max - v_min) tau``,
    * ``e_th = k s_th + w_max a + w_max dt + 2 (2 w_max) tau``,

    ``k = robustness.noise_sigmas``, ``s_p``/``s_th`` the sensor's noise, ``a = latency_s +
    1 / update_rate_hz`` the largest age of a report, ``dt`` the held step and ``tau`` the
    autopilot lag (counted for both aircraft of a pair; with the per-channel keys the slower
    speed lag in ``e_p`` and the turn lag in ``e_th``, each plus ``dead_time_s``; with
    ``barrier.lag = "states"`` the dead time alone, the lags being in ``h_lag``); plus
    :func:`gust_margin` with turbulence (``wind.turbulence``; a uniform wind needs none).
    """
    limits, sensing, sim = scenario.vehicle, scenario.sensing, scenario.sim
    k = scenario.robustness.noise_sigmas
    age = sensing.latency_s + (0.0 if math.isinf(sensing.update_rate_hz) else 1.0 / sensing.update_rate_hz)
    tau_v = tau_w = limits.autopilot_lag_s
    lags = channel_lags(scenario)
    if lags is not None and scenario.plant.has_channel_lags:  # each channel's lag, plus the dead time
        tau_v = max(lags.speed_up_s, lags.slow_down_s) + lags.dead_time_s
        tau_w = lags.turn_s + lags.dead_time_s
    if scenario.barrier.lag == "states":  # h_lag has the lags in it: the dead time remains
        tau_v = tau_w = 0.0 if lags is None else lags.dead_time_s
    position = k * math.sqrt(3.0) * sensing.position_noise_m + limits.v_max * (age + sim.dt)
    position += 2.0 * (limits.v_max - limits.v_min) * tau_v
    heading = k * sensing.heading_noise + limits.omega_max * (age + sim.dt) + 4.0 * limits.omega_max * tau_w
    speed = evading_speed(limits, scenario.barrier.margin)
    radius = speed / ((1.0 - scenario.barrier.margin) * limits.omega_max)
    return position + 2.0 * radius * heading + gust_margin(scenario)


def gust_margin(scenario: Scenario) -> float:
    """The margin (m) that covers the scenario's gusts: ``alpha^-1(2 G)``, 0 without turbulence.

    ``G`` is one aircraft's gust bound at ``robustness.noise_sigmas`` standard deviations per
    axis (:func:`safewing.plants.wind.gust_bound`), so two aircraft's gusts differ by at most
    ``2 G``; the barrier is 1-Lipschitz in the relative position, so the gusts change it by at
    most ``2 G`` per second, and ``h >= -alpha^-1(2 G)`` holds while the filter's condition
    does (input-to-state safety, docs/robustness.md). ``alpha`` is the scenario's class-K
    function, inverted by bisection.
    """
    wind = scenario.wind
    if wind.turbulence == "none":
        return 0.0
    rate = 2.0 * gust_bound(wind.turbulence, wind.height_m, scenario.robustness.noise_sigmas)
    alpha = build_alpha(scenario)
    low, high = 0.0, 1.0
    while float(alpha(high)) < rate:
        high *= 2.0
    for _ in range(200):
        middle = 0.5 * (low + high)
        if float(alpha(middle)) < rate:
            low = middle
        else:
            high = middle
        if high - low <= 1e-12 * high:
            break
    return high


def reseed(scenario: Scenario, seed: int) -> Scenario:
    """The scenario with ``sim.seed = seed``; a formation and flows are expanded again with it."""
    sim = replace(scenario.sim, seed=seed)
    if scenario.formation is None and not scenario.flows:
        return replace(scenario, sim=sim)
    speed = cruise_speed(scenario)
    from_flows = len(expand_flows(scenario.flows, scenario.sim.duration, speed, scenario.sim.seed))
    base = scenario.aircraft[: len(scenario.aircraft) - from_flows]
    if scenario.formation is not None:
        base = expand_formation(scenario.formation, seed)
    aircraft = (*base, *expand_flows(scenario.flows, scenario.sim.duration, speed, seed))
    return replace(scenario, sim=sim, aircraft=aircraft)


def build_barrier(scenario: Scenario) -> PairBarrier:
    """The pair barrier a scenario describes: its kind's barrier, wrapped into ``h~`` when asked.

    The sensor-compatible wrapper applies to barriers that have a sensing bound (the turn
    barrier's ``xi_for_range``); with an unlimited range ``h~ = h`` and the plain barrier is used.
    """
    return _barrier(resolve(scenario))


def _barrier(scenario: Scenario) -> PairBarrier:
    """:func:`build_barrier` of a resolved scenario."""
    margin = float(scenario.robustness.margin)
    barrier = BARRIERS.build(scenario.barrier.kind, scenario)
    if margin > 0.0:  # the barrier certifies D_s + margin; D_s stays what the metrics measure
        barrier = barrier.with_buffer(margin)
    if scenario.barrier.sensor_compatible and scenario.barrier.kind == "turn" and not scenario.sensing.unlimited:
        band = certain_range(scenario)
        if band < scenario.sensing.range and not band > barrier.min_sensing_range():
            sensing = scenario.sensing
            raise ScenarioError(
                f"sensing.falloff_m: expected sensing.range - sensing.falloff_m (the range within which "
                f"every neighbour is reported, which h~ is built for when robustness.margin > 0) above "
                f"R_min = {barrier.min_sensing_range():.4f} m, got {sensing.range!r} - {sensing.falloff_m!r}"
            )
        if not band > barrier.min_sensing_range():
            raise ScenarioError(
                f"sensing.range: expected a range above R_min = {barrier.min_sensing_range():.4f} m (the turn "
                f"barrier's with robustness.margin = {margin!r} m added to D_s), got {scenario.sensing.range!r}"
            )
        return SensorCompatible(barrier, sensing_range=band, beta=scenario.barrier.beta)
    return barrier


def certain_range(scenario: Scenario) -> float:
    """The range ``h~`` is built for, m: ``sensing.range``, or ``sensing.range - sensing.falloff_m``
    when ``robustness.margin > 0`` and detection falls off near the range limit
    (``falloff_m > 0``, ``edge_probability < 1``).

    Every neighbour within ``range - falloff_m`` is reported, so ``h~`` built for that range is
    constant wherever a report may be missed, and the guarantee holds as for an ideal sensor of
    that range (docs/robustness.md); reports beyond it add constant rows (zero gradient).
    """
    sensing = scenario.sensing
    # "auto" is a margin > 0 whatever the bounds (the held step alone gives v_max dt): no need
    # to resolve the scenario to know.
    if scenario.robustness.margin == 0.0 or sensing.falloff_m == 0.0 or sensing.edge_probability == 1.0:
        return sensing.range
    return sensing.range - sensing.falloff_m


def build_alpha(scenario: Scenario):
    """The class-K function of a scenario (``[alpha] kind`` and ``gain``; ``"auto"``:
    :func:`auto_alpha`)."""
    kind, gain = auto_alpha(scenario)
    return ALPHAS.build(kind, gain)


def build_filter(scenario: Scenario) -> SafetyFilter:
    """The safety filter of a scenario.

    Parameters
    ----------
    scenario : Scenario
        Resolved or not (``"auto"`` values are resolved here).

    Returns
    -------
    SafetyFilter
        Its barrier (``h~`` around the plain barrier when ``barrier.sensor_compatible``), class-K
        function, limits, mode, sensing range, metric and nominal clipping.
    """
    return _filter(resolve(scenario))


def _filter(scenario: Scenario) -> SafetyFilter:
    """:func:`build_filter` of a resolved scenario."""
    return SafetyFilter(
        _barrier(scenario),
        alpha=build_alpha(scenario),
        limits=scenario.vehicle,
        mode=scenario.filter.mode,
        sensing_range=scenario.sensing.range,
        weights=scenario.filter.weights,
        clip_nominal=scenario.filter.clip_nominal,
        fallback=str(scenario.filter.fallback),
        lags=channel_lags(scenario) if scenario.barrier.lag == "states" else None,
        geofences=geofence_barriers(scenario) if scenario.filter.geofence_rows else (),
        dt=scenario.sim.dt if scenario.geofences and scenario.filter.geofence_rows else 0.0,
    )


def geofence_barriers(scenario: Scenario) -> tuple[GeofenceBarrier, ...]:
    """The barrier of each ``[[geofence]]`` region, built on the pair barrier's evading turn."""
    return tuple(
        GeofenceBarrier(item.region, scenario.vehicle, margin=scenario.barrier.margin) for item in scenario.geofences
    )


def cruise_speed(scenario: Scenario) -> float:
    """The speed direct flight is timed at, m/s (:func:`safewing.scenarios.schema.cruise_speed`)."""
    return schema_cruise_speed(scenario.nominal, scenario.vehicle)


def aircraft_speeds(scenario: Scenario) -> np.ndarray:
    """Each aircraft's cruise speed, (N,) m/s: its ``speed``, else :func:`cruise_speed`."""
    default = cruise_speed(scenario)
    own = aircraft_columns(scenario.aircraft).speeds
    return np.where(np.isnan(own), default, own)


def build_controller(scenario: Scenario, speeds: np.ndarray | None = None):
    """The nominal controller of a scenario (``[nominal] kind``).

    Aircraft with their own ``speed`` fly it (:class:`safewing.controllers.CruiseSpeeds`: the
    heading controller's speed set to it, other kinds' speed command capped at it), flying
    straight while the goal is inside the turning circle when ``nominal.go_around``
    (:class:`safewing.controllers.GoAround`), with an approach that cannot orbit the goal when
    ``nominal.approach = "arc"`` (:class:`safewing.controllers.Arrive`), on altitude layers when
    ``nominal.layer_spacing > 0`` (:class:`safewing.controllers.AltitudeLayers`).

    Parameters
    ----------
    scenario : Scenario
    speeds : ndarray (M,), optional
        The cruise speeds to use instead of the scenario's (:func:`aircraft_speeds` of several
        packed scenarios, :func:`safewing.simulate_many`); None: the scenario's, and no speed
        wrapper when no aircraft has its own.
    """
    controller = CONTROLLERS.build(scenario.nominal.kind, scenario)
    if speeds is None and not np.isnan(aircraft_columns(scenario.aircraft).speeds).all():
        speeds = aircraft_speeds(scenario)
    if speeds is not None:
        controller = CruiseSpeeds(controller, speeds, cap=scenario.nominal.kind != "heading")
    nominal = scenario.nominal
    if nominal.go_around:
        controller = GoAround(controller, scenario.vehicle)
    if nominal.approach == "arc":
        controller = Arrive(controller, scenario.vehicle)
    if nominal.layer_spacing > 0.0:
        controller = AltitudeLayers(controller, nominal.layer_spacing, nominal.layer_sectors, nominal.layer_handover)
    if scenario.wind.speed_mps > 0.0:  # steer the ground track: the crab into the wind
        own = aircraft_speeds(scenario) if speeds is None else speeds
        crab_speeds = np.clip(own, scenario.vehicle.v_min, scenario.vehicle.v_max)
        if speeds is None and not any(craft.speed is not None for craft in scenario.aircraft):
            crab_speeds = float(crab_speeds[0])  # one speed: the controller flies any fleet (packed worlds)
        controller = WindCorrection(controller, _wind(scenario).velocity, crab_speeds, scenario.vehicle.v_min)
    return controller


def _wind(scenario: Scenario) -> Wind:
    """The :class:`~safewing.plants.wind.Wind` of a scenario's ``[wind]`` section."""
    wind = scenario.wind
    return Wind(wind_velocity(wind.speed_mps, wind.direction_from), wind.turbulence, wind.height_m)


#: Runs larger than this fly alone (the packed metrics look at every pair of a world).
MAX_PACKED_AIRCRAFT = 200


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything a run needs, built once from a scenario by :func:`plan`.

    The simulator (:func:`safewing.sim.fly`, its steppers and recorders) reads a plan and never
    a scenario section; ``scenario`` is kept for the result (what was flown) and for user
    recorders.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario (numbers only).
    safety_filter : SafetyFilterLike
        The filter flown (:func:`build_filter`, or the caller's).
    controller : Controller
        The nominal controller (:func:`build_controller`, or the caller's).
    sensor_model : SensorModel
        What each aircraft is told of the others (``[sensing]`` at ``dt``, or the caller's).
    cooperative : ndarray (N,) bool
        False for aircraft that ignore the others.
    autopilot_lag_s : float or None
        First-order autopilot time constant, s (None: the command acts at once).
    routes : tuple of ndarray (K_i, 3)
        Each aircraft's waypoints, m (the last is its goal).
    spawn_times : ndarray (N,)
        Requested entry times, s.
    arrival_radius, stuck_window_s, stuck_progress_m : float
        The ``[mission]`` numbers (m, s, m).
    on_arrival : str
        ``"loiter"``, ``"remove"`` or ``"next"``.
    initial_states : ndarray (N, 4)
    cruise_speeds : ndarray (N,)
        The speed each aircraft's direct flight is timed at, m/s.
    steps : int
    dt : float
        s.
    d_safe : float
        D_s, m: what the metrics measure (the filter's barrier may add a robustness buffer).
    seed : int
    engine : str
        ``sim.engine``: ``"auto"``, ``"compiled"`` or ``"reference"``.
    spawn_barrier : PairBarrier or None
        A later spawn is held until every pair it would form within ``sensing_range`` has
        ``h >= 0`` for this barrier (None: the distance to D_s alone).
    packing_key : tuple or None
        Plans with equal keys may fly packed as worlds of one fleet
        (:func:`safewing.sim.simulate_many`); None: this run flies alone.
    plant : safewing.plants.config.JSBSimConfig or None
        The JSBSim plant that flies the safe commands (``[vehicle] model = "jsbsim"``,
        :class:`safewing.sim.jsbsim.JSBSimStepper`); None: the kinematic model.
    wind : safewing.plants.wind.Wind or None
        The wind and gusts the aircraft fly in (``[wind]``; :class:`safewing.sim.WindStepper`
        on the kinematic plant, JSBSim's atmosphere on the JSBSim plant); None: calm air.
    tracking : safewing.sensing.tracks.TrackModel or None
        The track layer between the sensor and the filter (``sensing.tracks``,
        :func:`track_model`); None: the filter takes the raw reports.
    regions : tuple of Region
        The ``[[geofence]]`` regions the metrics measure (with or without a filter that
        knows them); empty without geofences.
    channel_lags : safewing.barriers.lag.ChannelLags or None
        The per-channel lags the kinematic plant flies (:class:`safewing.dynamics.ChannelLag`)
        when ``[vehicle]`` sets a per-channel lag key (:func:`channel_lags`); None: the one
        ``autopilot_lag_s``.
    """

    scenario: Scenario
    safety_filter: SafetyFilterLike
    controller: Controller
    sensor_model: SensorModel
    cooperative: np.ndarray
    autopilot_lag_s: float | None
    routes: tuple[np.ndarray, ...]
    spawn_times: np.ndarray
    arrival_radius: float
    on_arrival: str
    stuck_window_s: float
    stuck_progress_m: float
    initial_states: np.ndarray
    cruise_speeds: np.ndarray
    steps: int
    dt: float
    d_safe: float
    seed: int
    engine: str
    spawn_barrier: PairBarrier | None
    packing_key: tuple | None
    plant: JSBSimConfig | None = None
    wind: Wind | None = None
    tracking: TrackModel | None = None
    regions: tuple[Region, ...] = ()
    channel_lags: ChannelLags | None = None

    @property
    def count(self) -> int:
        """Number of aircraft N."""
        return len(self.initial_states)

    @property
    def limits(self):
        """The actuator box (:class:`~safewing.dynamics.FixedWingLimits`)."""
        return self.scenario.vehicle

    @property
    def sensing_range(self) -> float:
        """The filter's sensing range, m (0 for a filter that senses nobody)."""
        return float(self.safety_filter.sensing_range)


def plan(
    scenario: Scenario,
    seed: int | None = None,
    *,
    controller: Controller | None = None,
    safety_filter: SafetyFilterLike | None = None,
    sensor: SensorModel | None = None,
    cooperative=None,
    autopilot_lag_s: float | None = None,
) -> Plan:
    """The :class:`Plan` of a run: the scenario resolved once and every object built from it.

    Parameters
    ----------
    scenario : Scenario
    seed : int, optional
        Overrides ``sim.seed`` (a formation and flows are expanded again with it, :func:`reseed`).
    controller, safety_filter, sensor, cooperative, autopilot_lag_s : optional
        The caller's replacements for the scenario's nominal controller, filter, sensor model,
        cooperative flags ((N,) bool) and autopilot lag (s; 0 or None: the scenario's), as
        :func:`safewing.sim.simulate` documents them. A run with a caller's controller, sensor,
        flags or lag, or a filter other than ``Unfiltered`` of the scenario's limits, flies alone.
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: expected a Scenario (safewing.load_scenario), got {type(scenario).__name__}")
    if seed is not None and seed != scenario.sim.seed:
        scenario = reseed(scenario, seed)
    scenario = resolve(scenario)
    filt = safety_filter if safety_filter is not None else _filter(scenario)
    control = controller if controller is not None else build_controller(scenario)
    dt = scenario.sim.dt
    x = scenario.initial_states()
    count = len(x)
    model = sensor if sensor is not None else scenario.sensing.model(dt)
    if cooperative is None:
        mask = aircraft_columns(scenario.aircraft).cooperative.copy()
    else:  # booleans only: a word such as "no" is not read as True
        mask = _validate.flags("cooperative", cooperative, count)
    lag = scenario.vehicle.autopilot_lag_s if autopilot_lag_s is None else autopilot_lag_s
    mission = scenario.mission
    own = controller is None and sensor is None and cooperative is None and autopilot_lag_s is None
    if safety_filter is None:
        key = _packing_key(scenario, True) if own else None
    else:
        plain = isinstance(safety_filter, Unfiltered) and safety_filter.limits == scenario.vehicle
        key = _packing_key(scenario, False) if own and plain else None
    return Plan(
        scenario=scenario,
        safety_filter=filt,
        controller=control,
        sensor_model=model,
        cooperative=mask,
        autopilot_lag_s=lag or None,
        routes=_routes(scenario),
        spawn_times=aircraft_columns(scenario.aircraft).spawn_times.copy(),
        arrival_radius=mission.arrival_radius,
        on_arrival=mission.on_arrival,
        stuck_window_s=mission.stuck_window_s,
        stuck_progress_m=mission.stuck_progress_m,
        initial_states=x,
        cruise_speeds=aircraft_speeds(scenario),
        steps=scenario.sim.steps,
        dt=dt,
        d_safe=scenario.barrier.d_safe,
        seed=scenario.sim.seed,
        engine=scenario.sim.engine,
        spawn_barrier=getattr(filt, "barrier", None) if isinstance(filt, SafetyFilter) else None,
        packing_key=key,
        plant=scenario.plant.jsbsim if scenario.plant.model == "jsbsim" else None,
        wind=None if scenario.wind.calm else _wind(scenario),
        tracking=track_model(scenario, filt, model),
        regions=tuple(item.region for item in scenario.geofences),
        channel_lags=channel_lags(scenario) if scenario.plant.has_channel_lags and autopilot_lag_s is None else None,
    )


def track_model(scenario: Scenario, safety_filter: SafetyFilterLike, model: SensorModel) -> TrackModel | None:
    """The track layer of a run (``sensing.tracks``), or None for the raw reports.

    ``"auto"`` keeps tracks whenever the sensor model is not ideal, ``"on"`` needs one, ``"off"``
    never. The reports' own error bounds are those of the margin (``k`` sigmas of the noise,
    ``k = robustness.noise_sigmas``) plus half a quantum; a track dropped within the barrier's
    R_min of its observer (the range within which a pair can leave its plateau) is counted as
    lost close. With a sensor-compatible barrier a track is also dropped once its buffer
    reaches 0.9 xi (the barrier has no room for more: ``h~`` needs ``xi - b > 0``).
    """
    sensing = scenario.sensing
    if sensing.tracks == "off" or (sensing.tracks == "auto" and model.ideal):
        return None
    if model.ideal:
        raise ScenarioError(
            'sensing.tracks: expected "auto" or "off" with an ideal sensor (no report to track), got "on"'
        )
    if not isinstance(safety_filter, SafetyFilter) or safety_filter.sensing_range <= 0.0:
        return None
    limits, k = scenario.vehicle, scenario.robustness.noise_sigmas
    speed = evading_speed(limits, scenario.barrier.margin)
    radius = speed / ((1.0 - scenario.barrier.margin) * limits.omega_max)
    barrier = safety_filter.barrier
    try:
        close = float(barrier.min_sensing_range())
    except ParameterError:
        close = float(safety_filter.sensing_range)
    room = 0.9 * barrier.level if isinstance(barrier, SensorCompatible) else math.inf
    return TrackModel(
        limits,
        radius,
        scenario.sim.dt,
        sensing.coast_s,
        position_error_m=k * math.sqrt(2.0) * model.position_noise_m + model.position_quantum_m / math.sqrt(2.0),
        altitude_error_m=k * model.position_noise_m + 0.5 * model.altitude_quantum_m,
        heading_error=k * model.heading_noise + 0.5 * model.heading_quantum,
        lost_close_m=min(close, float(safety_filter.sensing_range)),
        max_buffer_m=room,
        bounded=sensing.track_buffer,
        barrier=barrier if _on_turn(barrier) else None,
    )


def _on_turn(barrier: PairBarrier) -> bool:
    """Whether the tracks' barrier bound applies: a turn barrier, or a sensor-compatible one on it."""
    inner = barrier.barrier if isinstance(barrier, SensorCompatible) else barrier
    return isinstance(inner, TurnBarrier)


def _routes(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """Each aircraft's waypoints then goal, (K_i, 3) m; without waypoints, rows of one array."""
    columns = aircraft_columns(scenario.aircraft)
    if columns.waypoints.any():
        return tuple(np.array(craft.route) for craft in scenario.aircraft)
    return tuple(columns.goals.reshape(-1, 1, 3))


def _packing_key(scenario: Scenario, filtered: bool) -> tuple | None:
    """What runs packed together must share; None: the run flies alone.

    Packed worlds share one controller, filter, sensor model and mission rule, so every
    setting but the aircraft, the seed and the duration is part of the key.
    """
    if (
        scenario.plant.model != "kinematic"  # a JSBSim run flies alone
        or scenario.plant.has_channel_lags  # per-channel lags fly alone
        or scenario.mission.on_arrival != "loiter"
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
            (
                "unfiltered",
                scenario.vehicle,
                scenario.barrier.d_safe,
                scenario.nominal,
                dt,
                scenario.mission,
                own_speeds,
            )
            + (() if scenario.wind.calm else (scenario.wind,))
            + _fences(scenario)
        )
    if scenario.filter.mode != "decentralized":
        return None
    return (
        (
            "filtered",
            scenario.sim.engine,
            scenario.vehicle,
            scenario.barrier,
            scenario.alpha,
            scenario.sensing,
            scenario.filter,
            scenario.nominal,
            dt,
            scenario.mission,
            scenario.robustness,
            own_speeds,
            all(craft.cooperative for craft in scenario.aircraft),
        )
        + (() if scenario.wind.calm else (scenario.wind,))
        + _fences(scenario)
    )


def _fences(scenario: Scenario) -> tuple:
    """The geofences in a packing key (nothing without: the keys of every other run as before)."""
    return ("geofences", scenario.geofences) if scenario.geofences else ()


def packed_controller(plans: Sequence[Plan]) -> Controller:
    """The nominal controller of plans packed together (equal packing keys): the first plan's,
    with every aircraft's own cruise speed when any aircraft has one."""
    first = plans[0]
    if len(plans) == 1:
        return first.controller
    own_speeds = any(craft.speed is not None for p in plans for craft in p.scenario.aircraft)
    speeds = np.concatenate([p.cruise_speeds for p in plans]) if own_speeds else None
    return build_controller(first.scenario, speeds)
