r"""The scenario data model: frozen, validated dataclasses, SI units and radians inside.

A :class:`Scenario` holds everything a run depends on: the aircraft limits, the barrier and its
class-K function, the sensing range, the filter mode, the nominal controller, the simulation
clock and the aircraft's initial states and goals. Every section has the defaults of the
paper's experiments (Squires et al., ICRA 2021): ``v in [15, 25]`` m/s, ``omega_max = 13``
deg/s, ``zeta_max = 3.9`` m/s, ``h_turn`` with ``D_s = 5`` m, ``delta = 0.01`` m^2, margin
``m = 0.1``, ``sigma = 1``, the sensor-compatible wrapper ``h~`` with ``beta = 0.5``,
``alpha(h) = 0.1 h^3``, decentralised filters, the point controller ``k = 0.1``, ``l = 1`` and
``dt = 0.005`` s.

Validation is eager: every dataclass checks its values in ``__post_init__`` and raises
:class:`~safewing.errors.ScenarioError` with one line that names the dotted key (as it is
spelled in a scenario file, e.g. ``barrier.delta``), the value and what was expected. Files are
read by :mod:`safewing.scenarios.io`, which also checks the file-only rules (unknown sections
and keys, degrees, ``"inf"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..barriers import TurnBarrier, evading_speed
from ..dynamics import FixedWingLimits
from ..errors import ParameterError, ScenarioError
from . import registry

__all__ = [
    "FILTER_MODES",
    "FORMATION_KINDS",
    "AircraftConfig",
    "AlphaConfig",
    "BarrierConfig",
    "FilterConfig",
    "FormationConfig",
    "NominalConfig",
    "Scenario",
    "SensingConfig",
    "SimConfig",
    "check_sensing_range",
]

FILTER_MODES = ("decentralized", "centralized")
FORMATION_KINDS = ("circle", "random")


# --------------------------------------------------------------------------- validators
# Each returns the normalised value (ints become floats, lists become tuples) or raises a
# one-line ScenarioError "key: expected ..., got value".


is_number = _validate.is_number


def real(key: str, value: Any) -> float:
    """``value`` as a finite float."""
    return _validate.finite(key, value, ScenarioError)


def positive(key: str, value: Any) -> float:
    """``value`` as a finite float > 0."""
    return _validate.positive(key, value, ScenarioError)


def nonnegative(key: str, value: Any) -> float:
    """``value`` as a finite float >= 0."""
    return _validate.nonnegative(key, value, ScenarioError)


def interval(key: str, value: Any, low: float, high: float, *, closed_low: bool, closed_high: bool) -> float:
    """``value`` as a float in the interval from ``low`` to ``high`` (ends as asked)."""
    number = real(key, value)
    above = number >= low if closed_low else number > low
    below = number <= high if closed_high else number < high
    if not (above and below):
        text = f"{'[' if closed_low else '('}{low:g}, {high:g}{']' if closed_high else ')'}"
        raise ScenarioError(f"{key}: expected a number in {text}, got {value!r}")
    return number


def positive_or_inf(key: str, value: Any) -> float:
    """``value`` as a float > 0, ``math.inf`` allowed (NaN is not)."""
    if not is_number(value) or math.isnan(float(value)) or float(value) <= 0.0:
        raise ScenarioError(f'{key}: expected a number > 0 or "inf", got {value!r}')
    return float(value)


def integer(key: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum`` (floats, even 2.0, and bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(f"{key}: expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ScenarioError(f"{key}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def flag(key: str, value: Any) -> bool:
    """``value`` as a bool (only true/false, not 0/1)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ScenarioError(f"{key}: expected true or false, got {value!r}")
    return bool(value)


def choice(key: str, value: Any, allowed: Sequence[str]) -> str:
    """``value`` as one of the ``allowed`` strings."""
    if not isinstance(value, str) or value not in allowed:
        options = ", ".join(repr(name) for name in allowed)
        raise ScenarioError(f"{key}: expected one of {options}, got {value!r}")
    return value


def point(key: str, value: Any, size: int) -> tuple[float, ...]:
    """``value`` as a tuple of ``size`` finite floats."""
    if (
        isinstance(value, (str, bytes))
        or not isinstance(value, (Sequence, np.ndarray))
        or len(value) != size
        or not all(is_number(item) and math.isfinite(float(item)) for item in value)
    ):
        raise ScenarioError(f"{key}: expected a list of {size} finite numbers, got {_show(value)}")
    return tuple(float(item) for item in value)


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return repr(value)


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class BarrierConfig:
    """Which pair barrier the safety filter uses and its parameters (file section ``[barrier]``).

    Parameters
    ----------
    kind : {"turn", "straight"}
        ``h_turn`` (both aircraft turn at ``omega = (1 - m) omega_max``) or ``h_straight``.
    d_safe : float
        Safe distance D_s, m, > 0.
    delta : float
        The paper's delta, m^2, > 0 (smoothing of rho_turn).
    margin : float
        m in ``v = v_min + m (v_max - v_min)``, ``omega = (1 - m) omega_max``; in [0, 1).
    sigma : float
        Speed ratio of the lower-id vehicle's evading turn, in (0, 1].
    sensor_compatible : bool
        Wrap the barrier into the paper's ``h~`` for the sensing range. Only a turn barrier
        can be made sensor compatible (paper, Corollary on ``h_straight``); a simulation
        ignores this flag for ``kind = "straight"`` and with an unlimited range (``h~ = h``).
    beta : float
        Start of the ``psi`` band as a fraction of xi, in (0, 1).
    eps : float or "auto"
        Amplitude smoothing of the turn barrier, m^2, >= 0 (0 = the paper's barrier); only
        meaningful for ``kind = "turn"``. ``"auto"`` (the product default) applies the rule of
        :func:`safewing.barriers.turn.recommended_eps` for the scenario's dt and range: the
        paper's continuous-time barrier chatters and loses separation in dense traffic at
        dt = 0.005 s (docs/discrete-time.md).
    straight_speed_offset : float
        For ``kind = "straight"``: aircraft ``i`` (0-based) flies the straight manoeuvre at
        ``(1 + straight_speed_offset * i) * v_gamma``, ``v_gamma = v_min + m (v_max - v_min)``,
        so every pair has distinct speeds; >= 0.
    """

    kind: str = "turn"
    d_safe: float = 5.0
    delta: float = 0.01
    margin: float = 0.1
    sigma: float = 1.0
    sensor_compatible: bool = True
    beta: float = 0.5
    eps: float | str = "auto"
    straight_speed_offset: float = 0.01

    def __post_init__(self) -> None:
        _set(self, "kind", choice("barrier.kind", self.kind, registry.BARRIERS.names()))
        _set(self, "d_safe", positive("barrier.d_safe", self.d_safe))
        _set(self, "delta", positive("barrier.delta", self.delta))
        _set(self, "margin", interval("barrier.margin", self.margin, 0.0, 1.0, closed_low=True, closed_high=False))
        _set(self, "sigma", interval("barrier.sigma", self.sigma, 0.0, 1.0, closed_low=False, closed_high=True))
        _set(self, "sensor_compatible", flag("barrier.sensor_compatible", self.sensor_compatible))
        _set(self, "beta", interval("barrier.beta", self.beta, 0.0, 1.0, closed_low=False, closed_high=False))
        if self.eps != "auto":
            if isinstance(self.eps, str):
                raise ScenarioError(f'barrier.eps: expected a number >= 0 (m^2) or "auto", got {self.eps!r}')
            _set(self, "eps", nonnegative("barrier.eps", self.eps))
        _set(self, "straight_speed_offset", nonnegative("barrier.straight_speed_offset", self.straight_speed_offset))


@dataclass(frozen=True)
class AlphaConfig:
    """The extended class-K function of the barrier condition (file section ``[alpha]``).

    ``kind = "cubic"``: ``alpha(h) = gain h^3`` (the paper's, gain 0.1); ``"linear"``:
    ``alpha(h) = gain h``. ``gain`` > 0.

    Attributes
    ----------
    kind : {"cubic", "linear"}
    gain : float
        1/(s m^2) for cubic, 1/s for linear.
    """

    kind: str = "cubic"
    gain: float = 0.1

    def __post_init__(self) -> None:
        _set(self, "kind", choice("alpha.kind", self.kind, registry.ALPHAS.names()))
        _set(self, "gain", positive("alpha.gain", self.gain))


@dataclass(frozen=True)
class SensingConfig:
    """The range sensor (file section ``[sensing]``).

    ``range``: a vehicle knows another's state when their 3-D distance is ``<= range``, m;
    > 0, ``math.inf`` for unlimited sensing (``"inf"`` in files).

    Attributes
    ----------
    range : float
        m.
    """

    range: float = math.inf

    def __post_init__(self) -> None:
        _set(self, "range", positive_or_inf("sensing.range", self.range))

    @property
    def unlimited(self) -> bool:
        """Whether every vehicle senses every other one."""
        return math.isinf(self.range)


@dataclass(frozen=True)
class FilterConfig:
    """How the safety QPs are set up (file section ``[filter]``).

    ``mode = "decentralized"``: one QP per vehicle with the pair slack split in half;
    ``"centralized"``: one QP over all inputs with one row per pair.
    ``weights``: the QP metric, ``"range"`` (safewing's default: each input in units of its
    actuator range) or ``"identity"`` (the paper's, SI units). ``clip_nominal``: clip the nominal
    command into the box before the QP (safewing's default true; the authors' code does not).
    Both defaults were chosen on the stress suite (docs/discrete-time.md); the paper's
    built-ins and imported missions set the paper's values.

    Attributes
    ----------
    mode : {"decentralized", "centralized"}
    weights : {"range", "identity"}
    clip_nominal : bool
    """

    mode: str = "decentralized"
    weights: str = "range"
    clip_nominal: bool = True

    def __post_init__(self) -> None:
        _set(self, "mode", choice("filter.mode", self.mode, FILTER_MODES))
        _set(self, "weights", choice("filter.weights", self.weights, ("identity", "range")))
        _set(self, "clip_nominal", flag("filter.clip_nominal", self.clip_nominal))


@dataclass(frozen=True)
class NominalConfig:
    """The nominal (goal-seeking) controller whose command the filter corrects (``[nominal]``).

    Parameters
    ----------
    kind : {"point", "heading"}
        ``"point"``: SCRIMMAGE's point controller ``d = gain (goal - p)``,
        ``v_hat = [cos, sin](theta) . d``, ``omega_hat = [-sin, cos](theta) . d / offset``.
        ``"heading"``: fly at ``speed`` and turn toward the goal.
    gain : float
        k, 1/s, > 0.
    offset : float
        l, m, > 0 (look-ahead of the point controller).
    speed : float or None
        Cruise speed of the heading controller, m/s, in ``[v_min, v_max]``; None: the middle of
        that interval (``"auto"`` in files).
    """

    kind: str = "point"
    gain: float = 0.1
    offset: float = 1.0
    speed: float | None = None

    def __post_init__(self) -> None:
        _set(self, "kind", choice("nominal.kind", self.kind, registry.CONTROLLERS.names()))
        _set(self, "gain", positive("nominal.gain", self.gain))
        _set(self, "offset", positive("nominal.offset", self.offset))
        if self.speed is not None:
            _set(self, "speed", positive("nominal.speed", self.speed))


@dataclass(frozen=True)
class SimConfig:
    """The simulation clock and seed (file section ``[sim]``).

    ``dt`` s > 0 (the theory is continuous-time: the authors warn that a large dt can produce
    collisions), ``duration`` s > 0 and ``>= dt``, ``seed`` an integer >= 0 (generators and any
    randomness of a run draw from ``numpy.random.default_rng(seed)``).

    Attributes
    ----------
    dt : float
        s.
    duration : float
        s.
    seed : int
    """

    dt: float = 0.005
    duration: float = 20.0
    seed: int = 1

    def __post_init__(self) -> None:
        _set(self, "dt", positive("sim.dt", self.dt))
        _set(self, "duration", positive("sim.duration", self.duration))
        _set(self, "seed", integer("sim.seed", self.seed, 0))
        if self.dt > self.duration:
            raise ScenarioError(
                f"sim.dt: expected a step no longer than sim.duration = {self.duration!r}, got {self.dt!r}"
            )

    @property
    def steps(self) -> int:
        """Number of steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class AircraftConfig:
    """One aircraft: initial position (m), heading (rad, from +x toward +y) and goal (m).

    Files spell the heading ``heading_deg`` (degrees) or ``heading`` (radians).

    Attributes
    ----------
    position : tuple of float
        ``(x, y, z)``, m.
    heading : float
        rad.
    goal : tuple of float
        ``(x, y, z)``, m.
    """

    position: tuple[float, float, float]
    heading: float
    goal: tuple[float, float, float]

    def __post_init__(self) -> None:
        _set(self, "position", point("aircraft.position", self.position, 3))
        _set(self, "heading", real("aircraft.heading", self.heading))
        _set(self, "goal", point("aircraft.goal", self.goal, 3))


@dataclass(frozen=True)
class FormationConfig:
    """A generator of aircraft (file section ``[formation]``), kept to record provenance.

    ``kind = "circle"`` uses ``count`` (>= 2), ``radius`` (m), ``altitude`` (m),
    ``heading_offset`` and ``heading_noise`` (rad; the noise is the std-dev of a Gaussian
    drawn with the scenario seed) and ``center`` (m, 2 numbers). ``kind = "random"`` uses
    ``count`` (>= 1), ``size`` (side of the square box centred on the origin, m),
    ``altitude_span`` (m, >= 0) and ``min_spacing`` (m, > 0). Fields of the other kind must
    keep their defaults. See :mod:`safewing.scenarios.generators`.

    Attributes
    ----------
    kind : {"circle", "random"}
    count : int
        Number of aircraft.
    radius : float or None
        Circle radius, m.
    altitude : float
        Circle altitude, m.
    heading_offset, heading_noise : float
        rad.
    center : tuple of float
        ``(x, y)``, m.
    size : float or None
        Side of the random box, m.
    altitude_span : float
        m.
    min_spacing : float or None
        Smallest start distance of random traffic, m.
    """

    kind: str
    count: int
    radius: float | None = None
    altitude: float = 0.0
    heading_offset: float = 0.0
    heading_noise: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)
    size: float | None = None
    altitude_span: float = 0.0
    min_spacing: float | None = None

    def __post_init__(self) -> None:
        kind = choice("formation.kind", self.kind, FORMATION_KINDS)
        _set(self, "count", integer("formation.count", self.count, 2 if kind == "circle" else 1))
        _set(self, "altitude", real("formation.altitude", self.altitude))
        _set(self, "heading_offset", real("formation.heading_offset", self.heading_offset))
        _set(self, "heading_noise", nonnegative("formation.heading_noise", self.heading_noise))
        _set(self, "center", point("formation.center", self.center, 2))
        _set(self, "altitude_span", nonnegative("formation.altitude_span", self.altitude_span))
        if kind == "circle":
            if self.radius is None:
                raise ScenarioError("formation.radius: expected a number > 0 for kind 'circle', got None")
            _set(self, "radius", positive("formation.radius", self.radius))
            foreign = {"size": None, "altitude_span": 0.0, "min_spacing": None}
        else:
            for name in ("size", "min_spacing"):
                if getattr(self, name) is None:
                    raise ScenarioError(f"formation.{name}: expected a number > 0 for kind 'random', got None")
                _set(self, name, positive(f"formation.{name}", getattr(self, name)))
            foreign = {
                "radius": None,
                "altitude": 0.0,
                "heading_offset": 0.0,
                "heading_noise": 0.0,
                "center": (0.0, 0.0),
            }
        for name, default in foreign.items():
            if getattr(self, name) != default:
                raise ScenarioError(
                    f"formation.{name}: expected no value for kind {kind!r}, got {_show(getattr(self, name))}"
                )


# --------------------------------------------------------------------------- scenario


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario.

    Parameters
    ----------
    name : str
        A label (the file stem or the built-in name unless the file sets ``name``).
    vehicle : FixedWingLimits
        Actuator limits (file section ``[vehicle]``: ``v_min``, ``v_max``,
        ``turn_rate_max_deg``, ``climb_rate_max``).
    barrier, alpha, sensing, filter, nominal, sim
        The sections, see their classes.
    aircraft : tuple of AircraftConfig
        The fleet, at least one, no two at the same initial position.
    formation : FormationConfig or None
        The generator the aircraft came from, if any. Provenance only: it takes no part in
        equality (the expanded ``aircraft`` are the scenario).
    """

    name: str
    vehicle: FixedWingLimits
    barrier: BarrierConfig
    alpha: AlphaConfig
    sensing: SensingConfig
    filter: FilterConfig
    nominal: NominalConfig
    sim: SimConfig
    aircraft: tuple[AircraftConfig, ...]
    formation: FormationConfig | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"name: expected a non-empty string, got {self.name!r}")
        for key, kind in (
            ("vehicle", FixedWingLimits),
            ("barrier", BarrierConfig),
            ("alpha", AlphaConfig),
            ("sensing", SensingConfig),
            ("filter", FilterConfig),
            ("nominal", NominalConfig),
            ("sim", SimConfig),
        ):
            if not isinstance(getattr(self, key), kind):
                raise ScenarioError(f"{key}: expected a {kind.__name__}, got {getattr(self, key)!r}")
        if self.formation is not None and not isinstance(self.formation, FormationConfig):
            raise ScenarioError(f"formation: expected a FormationConfig or None, got {self.formation!r}")
        aircraft = tuple(self.aircraft) if isinstance(self.aircraft, (list, tuple)) else None
        if not aircraft:
            raise ScenarioError(f"aircraft: expected at least 1 aircraft, got {_show(self.aircraft)}")
        seen: dict[tuple[float, float, float], int] = {}
        for index, craft in enumerate(aircraft):
            if not isinstance(craft, AircraftConfig):
                raise ScenarioError(f"aircraft[{index}]: expected an AircraftConfig, got {craft!r}")
            if craft.position in seen:
                raise ScenarioError(
                    f"aircraft[{index}].position: expected a position distinct from "
                    f"aircraft[{seen[craft.position]}].position, got {list(craft.position)!r}"
                )
            seen[craft.position] = index
        _set(self, "aircraft", aircraft)
        limits = self.vehicle
        if self.nominal.speed is not None and not limits.v_min <= self.nominal.speed <= limits.v_max:
            raise ScenarioError(
                f"nominal.speed: expected a speed in [vehicle.v_min, vehicle.v_max] = "
                f"[{limits.v_min!r}, {limits.v_max!r}], got {self.nominal.speed!r}"
            )
        if self.barrier.kind == "straight" and len(aircraft) > 1:
            self._check_straight_speeds()
        check_sensing_range(self)

    def _check_straight_speeds(self) -> None:
        limits, barrier = self.vehicle, self.barrier
        offset = barrier.straight_speed_offset
        if offset <= 0.0:
            raise ScenarioError(
                f"barrier.straight_speed_offset: expected a number > 0 so that the {len(self.aircraft)} "
                f"aircraft fly the straight manoeuvre at distinct speeds, got {offset!r}"
            )
        v_gamma = evading_speed(limits, barrier.margin)
        fastest = (1.0 + offset * (len(self.aircraft) - 1)) * v_gamma
        if fastest > limits.v_max:
            raise ScenarioError(
                f"barrier.straight_speed_offset: expected at most "
                f"{(limits.v_max / v_gamma - 1.0) / (len(self.aircraft) - 1):.6g} so that aircraft "
                f"{len(self.aircraft) - 1} flies the straight manoeuvre at no more than "
                f"vehicle.v_max = {limits.v_max!r} m/s (it would fly {fastest:.6g}), got {offset!r}"
            )

    @property
    def count(self) -> int:
        """Number of aircraft N."""
        return len(self.aircraft)

    @property
    def steps(self) -> int:
        """Number of simulation steps, ``round(duration / dt)``."""
        return self.sim.steps

    def initial_states(self) -> np.ndarray:
        """Initial states ``[px, py, theta, pz]`` (m, m, rad, m), shape (N, 4)."""
        return np.array([[a.position[0], a.position[1], a.heading, a.position[2]] for a in self.aircraft], dtype=float)

    def goals(self) -> np.ndarray:
        """Goal positions ``[x, y, z]``, m, shape (N, 3)."""
        return np.array([a.goal for a in self.aircraft], dtype=float)


# --------------------------------------------------------------------------- sensing range


def check_sensing_range(scenario: Scenario) -> float | None:
    """Refuse a sensor-compatible turn barrier whose sensing range is at or below R_min.

    ``h~`` exists only for ``R > R_min = 2 r_1 + 2 r_2 + sqrt(D_s^2 + 4 delta + eps)`` (paper eq.
    R_min_sensing; 318.4168 m for the paper's aircraft). The value comes from
    :meth:`safewing.barriers.TurnBarrier.min_sensing_range`.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    float or None
        R_min, m, when the check applies (turn barrier, sensor compatible, finite range);
        None otherwise.

    Raises
    ------
    ScenarioError
        ``sensing.range`` at or below R_min.
    """
    barrier = scenario.barrier
    if barrier.kind != "turn" or not barrier.sensor_compatible or math.isinf(scenario.sensing.range):
        return None
    try:
        minimum = TurnBarrier(
            scenario.vehicle,
            d_safe=barrier.d_safe,
            delta=barrier.delta,
            margin=barrier.margin,
            sigma=barrier.sigma,
            eps=0.0 if barrier.eps == "auto" else barrier.eps,
        ).min_sensing_range()
    except ParameterError as exc:
        raise ScenarioError(f"barrier: {exc}") from exc
    if scenario.sensing.range <= minimum:
        raise ScenarioError(
            f"sensing.range: expected a range above the minimum sensing range R_min = {minimum:.4f} m "
            f"for this barrier, got {scenario.sensing.range!r}"
        )
    return minimum
