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
read by :mod:`safewing.scenarios.io`, which only translates the file's spellings (degrees,
``"inf"``, ``"auto"``) and reports unknown keys; every value is checked here, once.

Bounds that keep derived quantities finite (an input such as ``1e308`` is refused at load time
instead of overflowing mid-run): coordinates and lengths ``<= 1e7`` m
(``safewing._validate.LENGTH_MAX``), speeds ``<= 1e4`` m/s, turn rates ``<= 1e3`` rad/s,
areas (``delta``, ``eps``) ``<= 1e14`` m^2, gains ``<= 1e6``, the look-ahead ``offset`` in
``[1e-6, 1e7]`` m, the turn barrier's evading radius ``<= 1e7`` m, at most :data:`MAX_STEPS`
steps and :data:`MAX_AIRCRAFT` aircraft, seeds in ``[0, 2^63 - 1]``.
:func:`safewing.scenarios.checks.estimate_run_size` gives the memory and time a run would take.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, cast

import numpy as np

from .. import _validate
from ..barriers import TurnBarrier, evading_speed
from ..barriers.geofence import REGION_KINDS, GeofenceBarrier, Region
from ..dynamics import FixedWingLimits
from ..errors import ParameterError, ScenarioError
from ..missions import ON_ARRIVAL
from ..plants.config import JSBSimConfig
from ..plants.wind import HEIGHT_RANGE_M, TURBULENCE
from . import registry

__all__ = [
    "FILTER_MODES",
    "FORMATION_KINDS",
    "MAX_AIRCRAFT",
    "MAX_FLOW_AIRCRAFT",
    "MAX_STEPS",
    "AircraftConfig",
    "AlphaConfig",
    "BarrierConfig",
    "FilterConfig",
    "FlowConfig",
    "FormationConfig",
    "GeofenceConfig",
    "MissionConfig",
    "NominalConfig",
    "PlantConfig",
    "RobustnessConfig",
    "Scenario",
    "SensingConfig",
    "SimConfig",
    "WindConfig",
    "check_sensing_range",
    "cruise_speed",
]

FILTER_MODES = ("decentralized", "centralized")
FALLBACKS = ("recover", "hold")
ENGINES = ("auto", "compiled", "reference")
FORMATION_KINDS = ("circle", "random")

LENGTH_MAX = _validate.LENGTH_MAX
SPEED_MAX = _validate.SPEED_MAX
#: Largest area (``barrier.delta``, ``barrier.eps``), m^2.
AREA_MAX = LENGTH_MAX**2
#: Largest gain (``alpha.gain``, ``nominal.gain``).
GAIN_MAX = 1e6
#: Smallest look-ahead ``nominal.offset``, m (the point controller divides by it).
OFFSET_MIN = 1e-6
#: Largest number of simulation steps ``round(sim.duration / sim.dt)``.
MAX_STEPS = 10**8
#: Largest fleet (2^20). What fits in memory and time is bounded per run by
#: :func:`safewing.scenarios.checks.check_run_size`; neighbour counts are int16 up to 32768 aircraft and int32 above.
MAX_AIRCRAFT = 2**20
#: Largest seed (numpy's generators take any int; run folders store it as int64).
SEED_MAX = 2**63 - 1
#: Largest time key other than the duration (latency, burst, spawn time, windows), s.
DURATION_MAX = 1e9
#: Largest heading noise, rad (a std-dev beyond one full turn adds no randomness).
HEADING_NOISE_MAX = 2.0 * math.pi
#: Largest |heading| (``aircraft.heading``, ``formation.heading_offset``), rad: 1e6 degrees. The
#: heading is integrated as a float; at 1e16 rad one step of the turn rate no longer changes it.
HEADING_MAX = math.radians(1e6)
#: Largest number of aircraft one ``[[flow]]`` enters.
MAX_FLOW_AIRCRAFT = 100_000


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


def at_most(key: str, number: float, high: float, unit: str = "") -> float:
    """``number`` if it is ``<= high``, else a ScenarioError naming the bound and ``unit``."""
    return _validate.at_most(key, number, high, unit, ScenarioError)


def length(key: str, value: Any, allow_zero: bool = False) -> float:
    """``value`` as a float in ``(0, LENGTH_MAX]`` metres (``[0, LENGTH_MAX]`` with ``allow_zero``)."""
    return at_most(key, (nonnegative if allow_zero else positive)(key, value), LENGTH_MAX, "m")


def coordinate(key: str, value: Any) -> float:
    """``value`` as a float with ``|value| <= LENGTH_MAX`` metres."""
    number = real(key, value)
    if abs(number) > LENGTH_MAX:
        raise ScenarioError(
            f"{key}: expected a number in [-{LENGTH_MAX:g}, {LENGTH_MAX:g}] m, got {_validate.show(value)}"
        )
    return number


def heading(key: str, value: Any) -> float:
    """``value`` as a float with ``|value| <= HEADING_MAX`` rad (1e6 degrees)."""
    number = real(key, value)
    if abs(number) > HEADING_MAX:
        raise ScenarioError(
            f"{key}: expected a heading in [-{HEADING_MAX:.6g}, {HEADING_MAX:.6g}] rad (+-1e6 degrees), "
            f"got {_validate.show(value)}"
        )
    return number


def interval(key: str, value: Any, low: float, high: float, *, closed_low: bool, closed_high: bool) -> float:
    """``value`` as a float in the interval from ``low`` to ``high`` (ends as asked)."""
    number = real(key, value)
    above = number >= low if closed_low else number > low
    below = number <= high if closed_high else number < high
    if not (above and below):
        text = f"{'[' if closed_low else '('}{low:g}, {high:g}{']' if closed_high else ')'}"
        raise ScenarioError(f"{key}: expected a number in {text}, got {_validate.show(value)}")
    return number


def positive_or_inf(key: str, value: Any) -> float:
    """``value`` as a float > 0, ``math.inf`` allowed (NaN is not)."""
    allowed = _validate.is_finite_number(value) or (isinstance(value, (float, np.floating)) and math.isinf(value))
    if not allowed or float(value) <= 0.0:
        raise ScenarioError(f'{key}: expected a number > 0 or "inf", got {_validate.show(value)}')
    return float(value)


def integer(key: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """``value`` as an int >= ``minimum`` (and <= ``maximum``); floats, even 2.0, and bools are refused."""
    expected = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(f"{key}: expected {expected}, got {_validate.show(value)}")
    if value < minimum or (maximum is not None and value > maximum):
        raise ScenarioError(f"{key}: expected {expected}, got {_validate.show(value)}")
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
    """``value`` as a tuple of ``size`` finite floats, each within ``+-LENGTH_MAX`` metres."""
    if (
        isinstance(value, (str, bytes))
        or not isinstance(value, (Sequence, np.ndarray))
        or len(value) != size
        or not all(_validate.is_finite_number(item) for item in value)
    ):
        raise ScenarioError(f"{key}: expected a list of {size} finite numbers, got {_show(value)}")
    if any(abs(float(item)) > LENGTH_MAX for item in value):
        raise ScenarioError(
            f"{key}: expected {size} coordinates in [-{LENGTH_MAX:g}, {LENGTH_MAX:g}] m, got {_show(value)}"
        )
    return tuple(float(item) for item in value)


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list):
        return "[" + ", ".join(_validate.show(item) for item in value) + "]"
    return _validate.show(value)


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- sections

#: ``[barrier] lag``: the lag-free barrier, or ``h_lag`` from the lag plant's states.
BARRIER_LAGS = ("off", "states")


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
        so every pair has distinct speeds; in ``[0, 1e6]``.
    lag : {"off", "states"}
        ``"states"``: with a lagged vehicle (``vehicle.autopilot_lag_s`` or the per-channel lag
        keys) the turn barrier's evading manoeuvre starts from each aircraft's actual speed, turn
        rate and climb rate (``h_lag``, :class:`safewing.barriers.lag.LagTurnBarrier`), so the
        lag is in the barrier and ``robustness.margin = "auto"`` drops its lag term (it keeps
        the dead time's). Reference pipeline; on the JSBSim plant the filter reads the
        airframe's actual inputs (the declared lags are the barrier's model of it). ``"off"`` (default): the lag-free
        barrier; written in files only when ``"states"``.
    """

    #: Keys written in files only when not these values (every earlier file reads and writes as before).
    QUIET_DEFAULTS: ClassVar[dict[str, Any]] = {"lag": "off"}

    kind: str = "turn"
    d_safe: float = 5.0
    delta: float = 0.01
    margin: float = 0.1
    sigma: float = 1.0
    sensor_compatible: bool = True
    beta: float = 0.5
    eps: float | str = "auto"
    straight_speed_offset: float = 0.01
    lag: str = "off"

    def __post_init__(self) -> None:
        _set(self, "kind", choice("barrier.kind", self.kind, registry.BARRIERS.names()))
        _set(self, "lag", choice("barrier.lag", self.lag, BARRIER_LAGS))
        _set(self, "d_safe", length("barrier.d_safe", self.d_safe))
        _set(self, "delta", at_most("barrier.delta", positive("barrier.delta", self.delta), AREA_MAX, "m^2"))
        _set(self, "margin", interval("barrier.margin", self.margin, 0.0, 1.0, closed_low=True, closed_high=False))
        _set(self, "sigma", interval("barrier.sigma", self.sigma, 0.0, 1.0, closed_low=False, closed_high=True))
        _set(self, "sensor_compatible", flag("barrier.sensor_compatible", self.sensor_compatible))
        _set(self, "beta", interval("barrier.beta", self.beta, 0.0, 1.0, closed_low=False, closed_high=False))
        if self.eps != "auto":
            if isinstance(self.eps, str):
                raise ScenarioError(f'barrier.eps: expected a number >= 0 (m^2) or "auto", got {self.eps!r}')
            _set(self, "eps", at_most("barrier.eps", nonnegative("barrier.eps", self.eps), AREA_MAX, "m^2"))
        offset = nonnegative("barrier.straight_speed_offset", self.straight_speed_offset)
        _set(self, "straight_speed_offset", at_most("barrier.straight_speed_offset", offset, GAIN_MAX))


@dataclass(frozen=True)
class AlphaConfig:
    """The extended class-K function of the barrier condition (file section ``[alpha]``).

    ``kind = "cubic"``: ``alpha(h) = gain h^3`` (the paper's, gain 0.1); ``"linear"``:
    ``alpha(h) = gain h``. ``gain`` in ``(0, 1e6]``. Both default to ``"auto"``, the rule for
    lagged aircraft (docs/real-aircraft.md, :func:`safewing.scenarios.build.auto_alpha`): with no
    declared lag, the paper's ``0.1 h^3``; with a turn lag ``tau > 0`` and no gain given,
    ``alpha(h) = 0.5 h / tau``. A given gain with ``kind = "auto"`` is the cubic's.

    Attributes
    ----------
    kind : {"auto", "cubic", "linear"}
        ``"cubic"``: ``alpha(h) = gain h^3`` (the paper's); ``"linear"``: ``alpha(h) = gain h``;
        ``"auto"``: chosen from the declared lag (the cubic without one, linear ``0.5 / tau`` with).
    gain : float or "auto"
        1/(s m^2) for cubic, 1/s for linear; in ``(0, 1e6]``, or ``"auto"`` (the rule of ``kind``).
    """

    kind: str = "auto"
    gain: float | str = "auto"

    def __post_init__(self) -> None:
        _set(self, "kind", choice("alpha.kind", self.kind, ("auto", *registry.ALPHAS.names())))
        if self.gain != "auto":
            if isinstance(self.gain, str):
                raise ScenarioError(f'alpha.gain: expected a number > 0 or "auto", got {self.gain!r}')
            _set(self, "gain", at_most("alpha.gain", positive("alpha.gain", self.gain), GAIN_MAX))


@dataclass(frozen=True)
class SensingConfig:
    """The range sensor (file section ``[sensing]``).

    ``range``: a vehicle knows another's state when their 3-D distance is ``<= range``, m;
    in ``(0, 1e7]``, or ``math.inf`` for unlimited sensing (``"inf"`` in files).

    The other keys make the sensor a real one (:mod:`safewing.sensing.models`; all off by default,
    docs/robustness.md): ``position_noise_m`` (std-dev per axis, m), ``heading_noise`` (std-dev,
    rad; ``heading_noise_deg`` in files), ``dropout`` (probability of a missed report per step,
    in [0, 1)), ``burst_s`` (mean length of a run of missed reports, s; 0: independent misses),
    ``falloff_m`` and ``edge_probability`` (detection probability falls linearly from 1 at
    ``range - falloff_m`` to ``edge_probability`` at ``range``), ``latency_s`` (age of every
    report, s), ``update_rate_hz`` (reports per second, held in between; ``"inf"``: every step),
    ``position_quantum_m``, ``altitude_quantum_m``, ``heading_quantum`` (``heading_quantum_deg``
    in files) and ``speed_quantum_mps`` (the reports' resolution, as broadcast messages have;
    ADS-B: 5.1 m, 7.62 m, 360/1024 deg, 0.514 m/s), ``intent`` (reports carry the sender's
    commanded turn rate).

    ``tracks``: ``"auto"`` (default: on whenever a sensor model is on), ``"on"`` or ``"off"``
    (the raw reports): a track per neighbour, predicted to the present and coasted through
    missed reports up to ``coast_s`` s, each pair's barrier with its own buffer
    (:mod:`safewing.sensing.tracks`, docs/robustness.md); ``track_buffer = false`` flies the
    predictions without the buffer (no guarantee; for comparison).

    Attributes
    ----------
    range : float
        A vehicle knows another's state when their 3-D distance is ``<= range``, m; in
        ``(0, 1e7]``, or ``"inf"`` (unlimited sensing).
    position_noise_m : float
        Standard deviation of the position error per axis, m, ``>= 0``.
    heading_noise : float
        Standard deviation of the heading error, rad, ``>= 0``.
    dropout : float
        Probability of a missed report per step, in ``[0, 1)``.
    burst_s : float
        Mean length of a run of missed reports, s, ``>= 0`` (0: independent misses).
    falloff_m : float
        Detection probability falls linearly from 1 at ``range - falloff_m`` to
        ``edge_probability`` at ``range``; m, ``>= 0``.
    edge_probability : float
        Detection probability at the edge of the range, in ``[0, 1]``.
    latency_s : float
        Age of every report, s, ``>= 0``.
    update_rate_hz : float
        Reports per second, held in between, Hz, > 0; ``"inf"``: a report every step.
    position_quantum_m, altitude_quantum_m : float
        Resolution of the reported horizontal position and altitude, m, ``>= 0`` (ADS-B: 5.1 m,
        7.62 m; 0: exact).
    heading_quantum : float
        Resolution of the reported heading, rad, ``>= 0`` (ADS-B: 360/1024 deg).
    speed_quantum_mps : float
        Resolution of the reported speed, m/s, ``>= 0`` (ADS-B: 0.514 m/s).
    intent : bool
        Reports carry the sender's commanded turn rate (ADS-B intent, V2V broadcast).
    tracks : {"auto", "on", "off"}
        A track per neighbour between the sensor and the filter (``"auto"``: whenever a sensor
        model is on), or the raw reports.
    coast_s : float
        How long a track coasts through missed reports before it is dropped, s, > 0.
    track_buffer : bool
        Each pair's barrier with the buffer its report age needs (``false``: the predictions
        without the buffer, no guarantee; for comparison).
    """

    range: float = math.inf
    position_noise_m: float = 0.0
    heading_noise: float = 0.0
    dropout: float = 0.0
    burst_s: float = 0.0
    falloff_m: float = 0.0
    edge_probability: float = 1.0
    latency_s: float = 0.0
    update_rate_hz: float = math.inf
    position_quantum_m: float = 0.0
    altitude_quantum_m: float = 0.0
    heading_quantum: float = 0.0
    speed_quantum_mps: float = 0.0
    intent: bool = False
    tracks: str = "auto"
    coast_s: float = 2.0
    track_buffer: bool = True

    #: Keys a file without them reads and writes as before (written only when not the default).
    QUIET_DEFAULTS: ClassVar[dict[str, Any]] = {
        "position_quantum_m": 0.0,
        "altitude_quantum_m": 0.0,
        "heading_quantum": 0.0,
        "speed_quantum_mps": 0.0,
        "intent": False,
        "tracks": "auto",
        "coast_s": 2.0,
        "track_buffer": True,
    }

    def __post_init__(self) -> None:
        value = positive_or_inf("sensing.range", self.range)
        if LENGTH_MAX < value < math.inf:
            raise ScenarioError(f'sensing.range: expected a number <= {LENGTH_MAX:g} m or "inf", got {self.range!r}')
        _set(self, "range", value)
        _set(self, "position_noise_m", length("sensing.position_noise_m", self.position_noise_m, allow_zero=True))
        _set(
            self,
            "heading_noise",
            interval("sensing.heading_noise", self.heading_noise, 0.0, math.pi, closed_low=True, closed_high=True),
        )
        _set(self, "dropout", interval("sensing.dropout", self.dropout, 0.0, 1.0, closed_low=True, closed_high=False))
        _set(
            self, "burst_s", at_most("sensing.burst_s", nonnegative("sensing.burst_s", self.burst_s), DURATION_MAX, "s")
        )
        _set(self, "falloff_m", length("sensing.falloff_m", self.falloff_m, allow_zero=True))
        _set(
            self,
            "edge_probability",
            interval("sensing.edge_probability", self.edge_probability, 0.0, 1.0, closed_low=True, closed_high=True),
        )
        _set(
            self,
            "latency_s",
            at_most("sensing.latency_s", nonnegative("sensing.latency_s", self.latency_s), DURATION_MAX, "s"),
        )
        _set(self, "update_rate_hz", positive_or_inf("sensing.update_rate_hz", self.update_rate_hz))
        for key in ("position_quantum_m", "altitude_quantum_m"):
            _set(self, key, length(f"sensing.{key}", getattr(self, key), allow_zero=True))
        _set(
            self,
            "heading_quantum",
            interval("sensing.heading_quantum", self.heading_quantum, 0.0, math.pi, closed_low=True, closed_high=True),
        )
        _set(
            self,
            "speed_quantum_mps",
            at_most(
                "sensing.speed_quantum_mps", nonnegative("sensing.speed_quantum_mps", self.speed_quantum_mps), 100.0
            ),
        )
        if not isinstance(self.intent, bool):
            raise ScenarioError(f"sensing.intent: expected true or false, got {self.intent!r}")
        _set(self, "tracks", choice("sensing.tracks", self.tracks, ("auto", "on", "off")))
        if not isinstance(self.track_buffer, bool):
            raise ScenarioError(f"sensing.track_buffer: expected true or false, got {self.track_buffer!r}")
        _set(self, "coast_s", at_most("sensing.coast_s", positive("sensing.coast_s", self.coast_s), DURATION_MAX, "s"))

    def model(self, dt: float):
        """The :class:`safewing.sensing.models.SensorModel` of this section for a step of ``dt`` s.

        Times become steps: ``latency_steps = round(latency_s / dt)``, ``update_steps =
        max(1, round(1 / (update_rate_hz dt)))``, ``burst_steps = max(1, burst_s / dt)``.
        """
        from ..sensing import SensorModel

        updates = 1 if math.isinf(self.update_rate_hz) else max(1, int(round(1.0 / (self.update_rate_hz * dt))))
        return SensorModel(
            position_noise_m=self.position_noise_m,
            heading_noise=self.heading_noise,
            dropout=self.dropout,
            burst_steps=max(1.0, self.burst_s / dt),
            falloff_m=self.falloff_m,
            edge_probability=self.edge_probability,
            latency_steps=int(round(self.latency_s / dt)),
            update_steps=updates,
            position_quantum_m=self.position_quantum_m,
            altitude_quantum_m=self.altitude_quantum_m,
            heading_quantum=self.heading_quantum,
            speed_quantum_mps=self.speed_quantum_mps,
            intent=self.intent,
        )

    def tracked(self, dt: float) -> bool:
        """Whether runs keep tracks (``tracks = "auto"``: whenever the sensor model is not ideal)."""
        if self.tracks == "auto":
            return not self.model(dt).ideal
        return self.tracks == "on"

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
    built-ins and imported missions set the paper's values. ``fallback``: what an aircraft whose
    QP is infeasible flies, ``"recover"`` (safewing's default in decentralised mode: the recovery
    command, which raises ``h``; :mod:`safewing.filters.recovery`) or ``"hold"`` (the paper's:
    the evading manoeuvre, which holds ``h`` constant; the default, and the only choice, in
    centralised mode).

    Attributes
    ----------
    mode : {"decentralized", "centralized"}
        One QP per vehicle (the pair slack split in half), or one QP over all inputs.
    weights : {"range", "identity"}
        The QP metric: each input in units of its actuator range (safewing's), or SI units
        (the paper's).
    clip_nominal : bool
        Clip the nominal command into the input box before the QP (safewing's; the authors'
        code does not).
    fallback : {"recover", "hold"}
        What an aircraft whose QP is infeasible flies: the recovery command that raises h
        (``"recover"``, decentralised only) or the evading manoeuvre with h held (the paper's).
    geofence_rows : bool
        Give the ``[[geofence]]`` regions to the filter (default true). ``false``: the regions
        are measured (the summary's geofence keys) but the filter has the pair rows only, the
        baseline that shows what the geofence rows do (written only when false).
    """

    #: Keys written only when they differ from these (files without them read and write as before).
    QUIET_DEFAULTS: ClassVar[dict[str, Any]] = {"geofence_rows": True}

    mode: str = "decentralized"
    weights: str = "range"
    clip_nominal: bool = True
    fallback: str | None = None
    geofence_rows: bool = True

    def __post_init__(self) -> None:
        _set(self, "mode", choice("filter.mode", self.mode, FILTER_MODES))
        _set(self, "weights", choice("filter.weights", self.weights, ("identity", "range")))
        _set(self, "clip_nominal", flag("filter.clip_nominal", self.clip_nominal))
        _set(self, "geofence_rows", flag("filter.geofence_rows", self.geofence_rows))
        if self.fallback is None:
            _set(self, "fallback", "recover" if self.mode == "decentralized" else "hold")
        _set(self, "fallback", choice("filter.fallback", self.fallback, FALLBACKS))
        if self.fallback == "recover" and self.mode != "decentralized":
            raise ScenarioError(
                f'filter.fallback: expected "hold" with filter.mode = {self.mode!r} (the recovery is the '
                f"decentralised QP's), got 'recover'"
            )


#: ``nominal.approach``: the arrival-safe approach (the product default) or the nominal's own turn.
APPROACHES = ("arc", "direct")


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
        k, 1/s, in ``(0, 1e6]``.
    offset : float
        l, m, in ``[1e-6, 1e7]`` (look-ahead of the point controller, which divides by it).
    speed : float or None
        Cruise speed of the heading controller, m/s, in ``[v_min, v_max]``; None: the middle of
        that interval (``"auto"`` in files).
    layer_spacing : float
        Altitude layers (:class:`safewing.controllers.AltitudeLayers`): the nominal cruises
        ``layer_spacing (s + 1)`` m above its goal, ``s`` the sector of the bearing to the goal,
        and flies to the goal altitude within ``layer_handover`` m of it. Product default 15 m:
        it ends the mutual circling the shared turning manoeuvre locks crossing pairs into
        (docs/liveness.md); 0 switches it off (the paper's built-ins and imported missions).
        It changes only the nominal command, never a barrier row.
    layer_sectors : int
        Number of bearing sectors (>= 1, default 4).
    layer_handover : float
        Distance to the goal within which the nominal flies to the goal's altitude, m
        (default 400).
    go_around : bool
        :class:`safewing.controllers.GoAround`: fly straight while the goal lies inside the
        turning circle instead of orbiting it (default false: the measured campaigns and the
        paper's nominal fly without it; docs/liveness.md has what it changes).
    approach : {"arc", "direct"}
        ``"arc"`` (product default): :class:`safewing.controllers.Arrive`, an approach that cannot
        orbit the goal (at least the turn rate of the circular arc through the goal, full rate
        toward a goal behind, straight while the goal is inside the turning circle), so every
        built-in nominal reaches its goals; ``"direct"``: the nominal's own turn (the paper's; the
        heading nominal orbits goals off its line at about 127 m). Nominal only, never a barrier row.
    """

    kind: str = "point"
    gain: float = 0.1
    offset: float = 1.0
    speed: float | None = None
    layer_spacing: float = 15.0
    layer_sectors: int = 4
    layer_handover: float = 400.0
    go_around: bool = False
    approach: str = "arc"

    def __post_init__(self) -> None:
        _set(self, "kind", choice("nominal.kind", self.kind, registry.CONTROLLERS.names()))
        _set(self, "gain", at_most("nominal.gain", positive("nominal.gain", self.gain), GAIN_MAX, "1/s"))
        offset = real("nominal.offset", self.offset)
        if not OFFSET_MIN <= offset <= LENGTH_MAX:
            raise ScenarioError(
                f"nominal.offset: expected a number in [{OFFSET_MIN:g}, {LENGTH_MAX:g}] m, got {self.offset!r}"
            )
        _set(self, "offset", offset)
        if self.speed is not None:
            _set(self, "speed", at_most("nominal.speed", positive("nominal.speed", self.speed), SPEED_MAX, "m/s"))
        _set(self, "layer_spacing", length("nominal.layer_spacing", self.layer_spacing, allow_zero=True))
        _set(self, "layer_sectors", integer("nominal.layer_sectors", self.layer_sectors, 1, 360))
        _set(self, "layer_handover", length("nominal.layer_handover", self.layer_handover, allow_zero=True))
        if not isinstance(self.go_around, bool):
            raise ScenarioError(f"nominal.go_around: expected true or false, got {self.go_around!r}")
        _set(self, "approach", choice("nominal.approach", self.approach, APPROACHES))


@dataclass(frozen=True)
class SimConfig:
    """The simulation clock and seed (file section ``[sim]``).

    ``dt`` s > 0 (the theory is continuous-time: the authors warn that a large dt can produce
    collisions), ``duration`` s > 0, ``>= dt`` and at most :data:`MAX_STEPS` steps of ``dt``,
    ``seed`` an integer in ``[0, 2^63 - 1]`` (generators and any randomness of a run draw from
    ``numpy.random.default_rng(seed)``). ``engine``: ``"auto"`` (default) steps with the compiled
    engine (``safewing.engine``) whenever the run allows it (decentralised filter, turn
    barrier, ideal sensor, cooperative aircraft; with or without autopilot lag) and with the
    readable reference pipeline otherwise; ``"compiled"`` insists (refusing what it cannot do);
    ``"reference"`` always takes the reference. Both give the same numbers; the summary says
    which ran.

    Attributes
    ----------
    dt : float
        The step, s, > 0 and ``<= duration``.
    duration : float
        Length of the run, s, > 0, at most ``MAX_STEPS`` steps of ``dt``.
    seed : int
        The run's seed, in ``[0, 2^63 - 1]``.
    engine : {"auto", "compiled", "reference"}
        The compiled engine whenever the run allows it, the compiled engine or a refusal, or
        the readable reference pipeline (same numbers).
    """

    dt: float = 0.005
    duration: float = 20.0
    seed: int = 1
    engine: str = "auto"

    def __post_init__(self) -> None:
        _set(self, "engine", choice("sim.engine", self.engine, ENGINES))
        _set(self, "dt", positive("sim.dt", self.dt))
        _set(self, "duration", positive("sim.duration", self.duration))
        _set(self, "seed", integer("sim.seed", self.seed, 0, SEED_MAX))
        if self.dt > self.duration:
            raise ScenarioError(
                f"sim.dt: expected a step no longer than sim.duration = {self.duration!r}, got {self.dt!r}"
            )
        if self.duration > MAX_STEPS * self.dt:  # compared as a product: duration / dt may overflow
            raise ScenarioError(
                f"sim.duration: expected at most {MAX_STEPS:g} steps of sim.dt = {self.dt!r} s "
                f"(a duration <= {MAX_STEPS * self.dt:g} s), got {self.duration!r}"
            )

    @property
    def steps(self) -> int:
        """Number of steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class AircraftConfig:
    """One aircraft: initial position (m), heading (rad, from +x toward +y) and goal (m).

    Coordinates within ``+-1e7`` m. Files spell the heading ``heading_deg`` (degrees) or
    ``heading`` (radians). ``waypoints`` are flown, in order, before ``goal`` (a file may also
    give ``goal`` as a list of points: the last is the goal); ``spawn_time`` (s) is when the
    aircraft wants to enter the airspace (it enters only where that is safe, see
    :mod:`safewing.missions`); ``cooperative = false`` makes it fly its nominal command and
    ignore the others (docs/robustness.md); ``speed`` (m/s, within the vehicle's limits) is this
    aircraft's own cruise speed (the heading controller flies it, the point controller's speed
    command is capped at it; None: the nominal's, :func:`cruise_speed`).

    Attributes
    ----------
    position : tuple of float
        Initial position ``(x, y, z)``, m, each within ``+-1e7``.
    heading : float
        Initial heading, rad, from +x toward +y.
    goal : tuple of float
        The final waypoint ``(x, y, z)``, m (a file may give a list of points: the last is the
        goal, the others the waypoints).
    waypoints : tuple of tuple of float
        Points ``(x, y, z)``, m, flown in order before ``goal``.
    spawn_time : float
        When the aircraft wants to enter the airspace, s, ``>= 0`` (it enters where that is safe).
    cooperative : bool
        ``false``: the aircraft flies its nominal command and ignores the others.
    speed : float or None
        This aircraft's cruise speed, m/s, within the vehicle's limits (not set: the nominal's).
    """

    position: tuple[float, float, float]
    heading: float
    goal: tuple[float, float, float]
    waypoints: tuple[tuple[float, float, float], ...] = ()
    spawn_time: float = 0.0
    cooperative: bool = True
    speed: float | None = None

    def __post_init__(self) -> None:
        _set(self, "position", point("aircraft.position", self.position, 3))
        _set(self, "heading", heading("aircraft.heading", self.heading))
        _set(self, "goal", point("aircraft.goal", self.goal, 3))
        if isinstance(self.waypoints, (str, bytes)) or not isinstance(self.waypoints, (Sequence, np.ndarray)):
            raise ScenarioError(f"aircraft.waypoints: expected a list of [x, y, z] points, got {_show(self.waypoints)}")
        _set(self, "waypoints", tuple(point(f"aircraft.waypoints[{k}]", w, 3) for k, w in enumerate(self.waypoints)))
        _set(
            self,
            "spawn_time",
            at_most("aircraft.spawn_time", nonnegative("aircraft.spawn_time", self.spawn_time), DURATION_MAX, "s"),
        )
        _set(self, "cooperative", flag("aircraft.cooperative", self.cooperative))
        if self.speed is not None:
            _set(self, "speed", at_most("aircraft.speed", positive("aircraft.speed", self.speed), SPEED_MAX, "m/s"))

    @property
    def route(self) -> tuple[tuple[float, float, float], ...]:
        """The waypoints then the goal: everything this aircraft flies to, in order."""
        return (*self.waypoints, self.goal)


def cruise_speed(nominal: NominalConfig, vehicle: FixedWingLimits) -> float:
    """The speed direct flight is timed at, m/s: the heading controller's cruise speed, or
    ``v_max`` for the point controller (it saturates there far from the goal) and other kinds."""
    if nominal.kind == "heading":
        return nominal.speed if nominal.speed is not None else 0.5 * (vehicle.v_min + vehicle.v_max)
    return vehicle.v_max


def _points(key: str, value: Any) -> tuple[tuple[float, float, float], ...]:
    """One point ``[x, y, z]`` or a segment ``[[x, y, z], [x, y, z]]`` as a tuple of 1 or 2 points.

    The stored form of one point, ``((x, y, z),)``, is taken too (so ``dataclasses.replace`` of
    a flow with a point origin works).
    """
    if isinstance(value, (list, tuple)) and value and all(isinstance(item, (list, tuple)) for item in value):
        if len(value) not in (1, 2):
            raise ScenarioError(f"{key}: expected a point [x, y, z] or a segment of 2 points, got {_show(value)}")
        # point(..., 3) returns exactly 3 floats (it raises otherwise)
        return tuple(cast(tuple[float, float, float], point(f"{key}[{k}]", item, 3)) for k, item in enumerate(value))
    return (cast(tuple[float, float, float], point(key, value, 3)),)


@dataclass(frozen=True)
class FlowConfig:
    """A stream of aircraft entering over time (file tables ``[[flow]]``).

    Parameters
    ----------
    origin, destination : tuple of tuple of float
        Where aircraft enter and where they fly to, m: one point ``[x, y, z]`` or a segment of
        two points (each aircraft's start, and its goal, uniform along it).
    rate_per_hour : float or None
        Mean arrivals per hour.
    spacing_m : float or None
        Mean distance between consecutive aircraft at the cruise speed (instead of a rate).
    poisson : bool
        Exponential gaps (a Poisson stream) instead of a regular one.
    start_s, stop_s : float
        The stream's first entry time and the time after which none enters, s (``stop_s``
        defaults to the end of the run).

    Aircraft enter only where that is safe (:mod:`safewing.missions`); a held entry is
    departure delay. Expanded with the scenario seed by
    :func:`safewing.scenarios.generators.expand_flows`.
    """

    origin: tuple[tuple[float, float, float], ...]
    destination: tuple[tuple[float, float, float], ...]
    rate_per_hour: float | None = None
    spacing_m: float | None = None
    poisson: bool = False
    start_s: float = 0.0
    stop_s: float | None = None

    def __post_init__(self) -> None:
        _set(self, "origin", _points("flow.origin", self.origin))
        _set(self, "destination", _points("flow.destination", self.destination))
        if (self.rate_per_hour is None) == (self.spacing_m is None):
            raise ScenarioError(
                f"flow.rate_per_hour: expected exactly one of flow.rate_per_hour and flow.spacing_m, got "
                f"{self.rate_per_hour!r} and {self.spacing_m!r}"
            )
        if self.rate_per_hour is not None:
            _set(
                self,
                "rate_per_hour",
                at_most("flow.rate_per_hour", positive("flow.rate_per_hour", self.rate_per_hour), 1e6),
            )
        if self.spacing_m is not None:
            _set(self, "spacing_m", length("flow.spacing_m", self.spacing_m))
        _set(self, "poisson", flag("flow.poisson", self.poisson))
        _set(self, "start_s", at_most("flow.start_s", nonnegative("flow.start_s", self.start_s), DURATION_MAX, "s"))
        if self.stop_s is not None:
            stop = at_most("flow.stop_s", nonnegative("flow.stop_s", self.stop_s), DURATION_MAX, "s")
            if stop < self.start_s:
                raise ScenarioError(
                    f"flow.stop_s: expected a time >= flow.start_s = {self.start_s!r}, got {self.stop_s!r}"
                )
            _set(self, "stop_s", stop)


# Region's keys -> the file key of a [[geofence]] table that holds them.
_REGION_KEYS = {
    "center": "circle",
    "radius": "circle",
    "polygon": "polygon",
    "floor": "floor",
    "ceiling": "ceiling",
    "kind": "kind",
    "name": "name",
}


@dataclass(frozen=True)
class GeofenceConfig:
    """A static region aircraft must stay out of or inside (file tables ``[[geofence]]``), metres.

    Parameters
    ----------
    kind : {"keep_out", "keep_in"}
        A zone to stay out of, or the operating area to stay inside (at most one keep-in
        area with a shape).
    circle : dict or None
        ``{ center = [x, y], radius = r }``, m (stored as ``((x, y), r)``).
    polygon : list of list of float or None
        The vertices of a simple convex polygon, m (at least 3, either orientation; split a
        non-convex keep-out zone into convex ones).
    floor, ceiling : float or None
        Altitude bounds, m: the keep-in area's lowest and highest allowed altitude, a keep-out
        volume's bottom and top (not set: unbounded). A keep-in table with neither shape is
        altitude bounds only.
    name : str
        A label for reports (default: the kind and shape).

    Every aircraft must start with its evading circle clear of every region (the barrier
    ``h >= 0``), every goal and waypoint must be allowed, and a keep-in area must hold the
    evading circle somewhere (docs/geofences.md). Needs ``barrier.kind = "turn"``.
    """

    kind: str
    circle: Mapping | tuple[tuple[float, float], float] | None = None
    polygon: tuple[tuple[float, float], ...] | None = None
    floor: float | None = None
    ceiling: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        _set(self, "kind", choice("geofence.kind", self.kind, REGION_KINDS))
        center = radius = None
        circle = self.circle
        if isinstance(circle, tuple) and len(circle) == 2:  # the stored form ((x, y), r)
            circle = {"center": circle[0], "radius": circle[1]}
        if circle is not None:
            if not isinstance(circle, Mapping) or set(circle) != {"center", "radius"}:
                raise ScenarioError(
                    f"geofence.circle: expected a table {{ center = [x, y], radius = r }}, got {_show_table(circle)}"
                )
            center = cast(tuple[float, float], point("geofence.circle.center", circle["center"], 2))
            radius = circle["radius"]
            if not _validate.is_finite_number(radius) or not 0.0 < float(radius) <= LENGTH_MAX:
                raise ScenarioError(
                    f"geofence.circle: expected a radius in (0, {LENGTH_MAX:g}] m, got {_validate.show(radius)}"
                )
        polygon = self.polygon
        if polygon is not None:
            if isinstance(polygon, (str, bytes)) or not isinstance(polygon, (Sequence, np.ndarray)):
                raise ScenarioError(f"geofence.polygon: expected a list of [x, y] vertices, got {_show(polygon)}")
            polygon = tuple(
                cast(tuple[float, float], point(f"geofence.polygon[{k}]", vertex, 2))
                for k, vertex in enumerate(polygon)
            )
        if not isinstance(self.name, str):
            raise ScenarioError(f"geofence.name: expected a string, got {self.name!r}")
        for key in ("floor", "ceiling"):
            if getattr(self, key) is not None:
                _set(self, key, coordinate(f"geofence.{key}", getattr(self, key)))
        try:
            region = Region(
                self.kind,
                center=center,
                radius=radius,
                polygon=polygon,
                floor=self.floor,
                ceiling=self.ceiling,
                name=self.name,
            )
        except ParameterError as exc:
            head, _, rest = str(exc).partition(": ")
            raise ScenarioError(f"geofence.{_REGION_KEYS.get(head, head)}: {rest}") from None
        if region.shape == "circle":
            assert region.center is not None and region.radius is not None
            _set(self, "circle", (region.center, region.radius))
        _set(self, "polygon", None if self.polygon is None else tuple(polygon or ()))

    @property
    def region(self) -> Region:
        """The validated :class:`~safewing.barriers.geofence.Region` (a convex polygon stored counter-clockwise)."""
        center, radius = self.circle if isinstance(self.circle, tuple) else (None, None)
        return Region(
            self.kind,
            center=center,
            radius=radius,
            polygon=self.polygon,
            floor=self.floor,
            ceiling=self.ceiling,
            name=self.name,
        )


def _show_table(value: Any) -> str:
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{key} = {_show(item)}" for key, item in value.items()) + "}"
    return _show(value)


@dataclass(frozen=True)
class MissionConfig:
    """What aircraft do at their goals, and when one counts as stuck (file section ``[mission]``).

    Parameters
    ----------
    arrival_radius : float
        An aircraft reaches a waypoint within this 3-D distance, m (default 50).
    on_arrival : {"loiter", "remove", "next"}
        At the final waypoint: keep flying to it (``"loiter"``, the paper's behaviour), leave the
        airspace (``"remove"``: no longer sensed or measured) or fly on to the first waypoint
        again (``"next"``, a patrol).
    stuck_window_s, stuck_progress_m : float
        An aircraft that has not arrived and comes less than ``stuck_progress_m`` closer to its
        waypoint over ``stuck_window_s`` counts as stuck (defaults 60 s, 50 m: direct flight
        covers 900 m or more in 60 s).
    """

    arrival_radius: float = 50.0
    on_arrival: str = "loiter"
    stuck_window_s: float = 60.0
    stuck_progress_m: float = 50.0

    def __post_init__(self) -> None:
        _set(self, "arrival_radius", length("mission.arrival_radius", self.arrival_radius))
        _set(self, "on_arrival", choice("mission.on_arrival", self.on_arrival, ON_ARRIVAL))
        _set(
            self,
            "stuck_window_s",
            at_most(
                "mission.stuck_window_s", positive("mission.stuck_window_s", self.stuck_window_s), DURATION_MAX, "s"
            ),
        )
        _set(self, "stuck_progress_m", length("mission.stuck_progress_m", self.stuck_progress_m, allow_zero=True))


@dataclass(frozen=True)
class RobustnessConfig:
    """A margin against the departures of real sensors and aircraft (file section ``[robustness]``).

    ``margin``: metres added to ``barrier.d_safe`` inside the barrier (the metrics keep
    ``d_safe``): 0 (default, the paper's barrier), a number, or ``"auto"``: the sum of the
    declared bounds' effects derived in docs/robustness.md (position and heading noise at
    ``noise_sigmas`` standard deviations, report age ``latency_s + 1 / update_rate_hz``, the
    held step ``dt`` and the autopilot lag), resolved into a number by
    :func:`safewing.scenarios.build.resolve`. With a margin > 0 and a detection that falls off
    near the range limit (``sensing.falloff_m > 0``, ``sensing.edge_probability < 1``), ``h~``
    is built for ``sensing.range - sensing.falloff_m``, the range within which every neighbour
    is reported (:func:`safewing.scenarios.build.certain_range`).

    Attributes
    ----------
    margin : float or "auto"
        The buffer added to D_s inside the barrier, m, ``>= 0``, or ``"auto"`` (the declared
        bounds' effects, docs/robustness.md).
    noise_sigmas : float
        How many standard deviations of noise the margin covers (default 3).
    """

    margin: float | str = 0.0
    noise_sigmas: float = 3.0

    def __post_init__(self) -> None:
        if self.margin != "auto":
            if isinstance(self.margin, str):
                raise ScenarioError(f'robustness.margin: expected a number >= 0 (m) or "auto", got {self.margin!r}')
            _set(self, "margin", length("robustness.margin", self.margin, allow_zero=True))
        _set(
            self,
            "noise_sigmas",
            at_most("robustness.noise_sigmas", positive("robustness.noise_sigmas", self.noise_sigmas), 100.0),
        )


@dataclass(frozen=True)
class FormationConfig:
    """A generator of aircraft (file section ``[formation]``), kept to record provenance.

    ``kind = "circle"`` uses ``count`` (in ``[2, MAX_AIRCRAFT]``), ``radius`` (m), ``altitude``
    (m), ``heading_offset`` and ``heading_noise`` (rad; the noise is the std-dev of a Gaussian
    drawn with the scenario seed, at most ``2 pi``) and ``center`` (m, 2 numbers); the circle
    must lie within ``+-1e7`` m. ``kind = "random"`` uses ``count`` (in ``[1, MAX_AIRCRAFT]``),
    ``size`` (side of the square box centred on the origin, m, ``<= 1e7``), ``altitude_span``
    (m, in ``[0, 1e7]``) and ``min_spacing`` (m, > 0). The fields each kind uses are
    :attr:`FIELDS_BY_KIND`; the others must keep their defaults. See
    :mod:`safewing.scenarios.generators`.

    Attributes
    ----------
    kind : {"circle", "random"}
        Aircraft on a circle flying to the opposite point, or a random box.
    count : int
        Number of aircraft, in ``[2, MAX_AIRCRAFT]`` for a circle, ``[1, MAX_AIRCRAFT]`` for a box.
    radius : float or None
        Circle radius, m.
    altitude : float
        Circle altitude, m.
    heading_offset, heading_noise : float
        Offset from the heading to the centre, and the standard deviation of a Gaussian heading
        error drawn with the scenario seed (at most ``2 pi``), rad.
    center : tuple of float
        ``(x, y)``, m.
    size : float or None
        Side of the random box, m.
    altitude_span : float
        Height of the random box, m, in ``[0, 1e7]``.
    min_spacing : float or None
        Smallest start distance of random traffic, m.
    """

    #: The fields each kind uses (the file keys of ``[formation]`` derive from it).
    FIELDS_BY_KIND: ClassVar[dict[str, tuple[str, ...]]] = {
        "circle": ("kind", "count", "radius", "altitude", "heading_offset", "heading_noise", "center"),
        "random": ("kind", "count", "size", "altitude_span", "min_spacing"),
    }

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
        _set(self, "count", integer("formation.count", self.count, 2 if kind == "circle" else 1, MAX_AIRCRAFT))
        _set(self, "altitude", coordinate("formation.altitude", self.altitude))
        _set(self, "heading_offset", heading("formation.heading_offset", self.heading_offset))
        noise = nonnegative("formation.heading_noise", self.heading_noise)
        _set(self, "heading_noise", at_most("formation.heading_noise", noise, HEADING_NOISE_MAX, "rad"))
        _set(self, "center", point("formation.center", self.center, 2))
        altitude_span = nonnegative("formation.altitude_span", self.altitude_span)
        _set(self, "altitude_span", at_most("formation.altitude_span", altitude_span, LENGTH_MAX, "m"))
        used = self.FIELDS_BY_KIND[kind]
        for name in {"circle": ("radius",), "random": ("size", "min_spacing")}[kind]:
            if getattr(self, name) is None:
                raise ScenarioError(
                    f"formation.{name}: expected a number > 0 for kind {kind!r}, got nothing (the key is missing)"
                )
            _set(self, name, length(f"formation.{name}", getattr(self, name)))
        for spec in fields(self):
            if spec.name not in used and getattr(self, spec.name) != spec.default:
                raise ScenarioError(
                    f"formation.{spec.name}: expected no value for kind {kind!r}, got {_show(getattr(self, spec.name))}"
                )
        if kind == "circle":
            reach = max(abs(self.center[0]), abs(self.center[1])) + cast(float, self.radius)
            if reach > LENGTH_MAX:
                raise ScenarioError(
                    f"formation.radius: expected a circle within +-{LENGTH_MAX:g} m "
                    f"(|center| + radius = {reach:g} m), got {self.radius!r}"
                )


# --------------------------------------------------------------------------- plant: the 6-DOF JSBSim model
# ``[vehicle] model`` and the ``[vehicle.jsbsim]`` table: which plant flies the safe commands.
# (io.py reads and writes them in its own "plant" block; build.plan puts them in the Plan.)

#: ``[vehicle] model``: safewing's kinematic model (the paper's, the default) or JSBSim.
VEHICLE_MODELS = ("kinematic", "jsbsim")


@dataclass(frozen=True)
class PlantConfig:
    """Which plant flies the safe commands (file: ``[vehicle] model`` and ``[vehicle.jsbsim]``).

    Parameters
    ----------
    model : str
        ``"kinematic"`` (the default: the commands act at once, or through
        ``vehicle.autopilot_lag_s``) or ``"jsbsim"`` (a 6-DOF aircraft per vehicle behind an
        autopilot, the extra ``safewing[jsbsim]``; docs/real-aircraft.md).
    jsbsim : JSBSimConfig
        The JSBSim plant's settings (:class:`safewing.plants.JSBSimConfig`).
    turn_lag_s : float or None
        First-order lag of the turn rate, s, in ``[0, 1e3]`` (file key of ``[vehicle]``); not set:
        ``vehicle.autopilot_lag_s``. Any of the five lag keys set makes the kinematic plant fly
        each channel through its own lag (:class:`safewing.dynamics.ChannelLag`).
    speed_up_lag_s : float or None
        Lag of the speed when the command is above the actual speed, s; not set: ``autopilot_lag_s``.
    slow_down_lag_s : float or None
        Lag of the speed when the command is below it (drag-limited on a real airframe), s; not
        set: ``autopilot_lag_s``.
    climb_lag_s : float or None
        Lag of the climb rate, s; not set: ``autopilot_lag_s``.
    dead_time_s : float or None
        Pure delay of every command, s, in ``[0, 10]``; not set: 0.
    """

    model: str = "kinematic"
    jsbsim: JSBSimConfig = field(default_factory=JSBSimConfig)
    turn_lag_s: float | None = None
    speed_up_lag_s: float | None = None
    slow_down_lag_s: float | None = None
    climb_lag_s: float | None = None
    dead_time_s: float | None = None

    def __post_init__(self) -> None:
        if self.model not in VEHICLE_MODELS:
            raise ScenarioError(f"vehicle.model: expected one of {', '.join(VEHICLE_MODELS)}, got {self.model!r}")
        if not isinstance(self.jsbsim, JSBSimConfig):
            raise ScenarioError(f"vehicle.jsbsim: expected a JSBSimConfig, got {self.jsbsim!r}")
        for name in LAG_KEYS:
            value = getattr(self, name)
            if value is not None:
                high = 10.0 if name == "dead_time_s" else 1e3
                _set(self, name, at_most(f"vehicle.{name}", nonnegative(f"vehicle.{name}", value), high, "s"))

    @property
    def has_channel_lags(self) -> bool:
        """True when a per-channel lag key is set."""
        return any(getattr(self, name) is not None for name in LAG_KEYS)


#: The per-channel lag keys of ``[vehicle]`` (:class:`PlantConfig`).
LAG_KEYS = ("turn_lag_s", "speed_up_lag_s", "slow_down_lag_s", "climb_lag_s", "dead_time_s")


# --------------------------------------------------------------------------- wind


@dataclass(frozen=True)
class WindConfig:
    """A uniform wind and turbulence (file section ``[wind]``; docs/real-aircraft.md).

    Parameters
    ----------
    speed_mps : float
        The air mass's speed, m/s, in ``[0, 1e4]``, below ``vehicle.v_min`` (checked by the
        scenario: an aircraft slower than the wind cannot hold a course against it). 0 (the
        default) and ``turbulence = "none"``: no wind, every result as without the section.
    direction_from : float
        Where the wind blows *from*, rad clockwise from north (meteorological; file key
        ``from_deg`` in degrees, 270 a west wind blowing towards the east, or ``from_rad``).
    turbulence : {"none", "light", "moderate", "severe"}
        Gusts on top of the mean wind: Dryden gusts (:mod:`safewing.plants.wind`) on the
        kinematic plant, JSBSim's own MIL-F-8785C model on the JSBSim plant.
    height_m : float
        Height above ground of the kinematic plant's Dryden intensities and scale lengths, m,
        in ``[3.048, 304.8]`` (10 to 1000 ft, the spectra's low-altitude form); default 100.
    """

    speed_mps: float = 0.0
    direction_from: float = 0.0
    turbulence: str = "none"
    height_m: float = 100.0

    def __post_init__(self) -> None:
        speed = nonnegative("wind.speed_mps", self.speed_mps)
        _set(self, "speed_mps", at_most("wind.speed_mps", speed, SPEED_MAX, "m/s"))
        _set(self, "direction_from", heading("wind.direction_from", self.direction_from))
        _set(self, "turbulence", choice("wind.turbulence", self.turbulence, TURBULENCE))
        low, high = HEIGHT_RANGE_M
        _set(
            self,
            "height_m",
            interval("wind.height_m", self.height_m, low, high, closed_low=True, closed_high=True),
        )

    @property
    def calm(self) -> bool:
        """No wind and no turbulence (the section changes nothing)."""
        return self.speed_mps == 0.0 and self.turbulence == "none"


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
        ``turn_rate_max_deg``, ``climb_rate_max``). ``v_min = 0`` only with the straight
        barrier: the turn barrier's evading circle needs an aircraft that cannot stop.
    barrier, alpha, sensing, filter, nominal, sim
        The sections, see their classes.
    aircraft : tuple of AircraftConfig
        The fleet, at least one, no two at the same initial position.
    formation : FormationConfig or None
        The generator the aircraft came from, if any. Provenance only: it takes no part in
        equality (the expanded ``aircraft`` are the scenario).
    flows : tuple of FlowConfig
        The streams part of the aircraft came from, if any (provenance only, like
        ``formation``: the expanded aircraft, with their spawn times, are the scenario).
    mission, robustness
        Arrival and liveness settings (:class:`MissionConfig`) and the safety margin
        (:class:`RobustnessConfig`); defaults keep the paper's behaviour.
    plant : PlantConfig
        Which plant flies the safe commands (file: ``[vehicle] model``, ``[vehicle.jsbsim]``);
        default the kinematic model.
    wind : WindConfig
        A uniform wind and turbulence (file section ``[wind]``); default calm.
    geofences : tuple of GeofenceConfig
        Keep-out zones, the keep-in area and altitude bounds (file tables ``[[geofence]]``);
        default none.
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
    mission: MissionConfig = field(default_factory=MissionConfig)
    robustness: RobustnessConfig = field(default_factory=RobustnessConfig)
    flows: tuple[FlowConfig, ...] = field(default=(), compare=False)
    plant: PlantConfig = field(default_factory=PlantConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    geofences: tuple[GeofenceConfig, ...] = ()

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
            ("wind", WindConfig),
        ):
            if not isinstance(getattr(self, key), kind):
                raise ScenarioError(f"{key}: expected a {kind.__name__}, got {getattr(self, key)!r}")
        if self.formation is not None and not isinstance(self.formation, FormationConfig):
            raise ScenarioError(f"formation: expected a FormationConfig or None, got {self.formation!r}")
        aircraft = tuple(self.aircraft) if isinstance(self.aircraft, (list, tuple)) else None
        if not aircraft:
            raise ScenarioError(f"aircraft: expected at least 1 aircraft, got {_show(self.aircraft)}")
        if len(aircraft) > MAX_AIRCRAFT:
            raise ScenarioError(f"aircraft: expected at most {MAX_AIRCRAFT} aircraft, got {len(aircraft)}")
        first, slowest, fastest = _checked_aircraft(aircraft)
        _set(self, "aircraft", aircraft)
        duration = self.sim.duration
        if first >= duration:
            raise ScenarioError(
                f"aircraft.spawn_time: expected at least one aircraft with spawn_time < sim.duration = "
                f"{duration!r} s (a run ends before any aircraft enters), got the earliest at {first!r} s"
            )
        self._check_sensing_times()
        limits = self.vehicle
        if self.nominal.speed is not None and not limits.v_min <= self.nominal.speed <= limits.v_max:
            raise ScenarioError(
                f"nominal.speed: expected a speed in [vehicle.v_min, vehicle.v_max] = "
                f"[{limits.v_min!r}, {limits.v_max!r}], got {self.nominal.speed!r}"
            )
        outside = slowest < limits.v_min or fastest > limits.v_max  # False without own speeds
        for index, craft in enumerate(aircraft if outside else ()):
            if craft.speed is not None and not limits.v_min <= craft.speed <= limits.v_max:
                raise ScenarioError(
                    f"aircraft[{index}].speed: expected a speed in [vehicle.v_min, vehicle.v_max] = "
                    f"[{limits.v_min!r}, {limits.v_max!r}], got {craft.speed!r}"
                )
        if self.wind.speed_mps > 0.0 and not self.wind.speed_mps < limits.v_min:
            raise ScenarioError(
                f"wind.speed_mps: expected a wind below vehicle.v_min = {limits.v_min!r} m/s (an aircraft "
                f"slower than the wind cannot hold a course or reach a goal upwind), got {self.wind.speed_mps!r}"
            )
        if self.barrier.kind == "turn" and limits.v_min <= 0.0:
            raise ScenarioError(
                "vehicle.v_min: expected a number > 0 with barrier.kind = 'turn' (its evading circle "
                "is flown by an aircraft that cannot stop; v_min = 0 suits kind 'straight'), "
                f"got {limits.v_min!r}"
            )
        if self.barrier.kind == "turn":
            self._check_turn_radius()
        if self.barrier.lag == "states":
            self._check_lag_states()
        if self.barrier.kind == "straight":
            if evading_speed(limits, self.barrier.margin) <= 0.0:
                raise ScenarioError(
                    "barrier.margin: expected a number > 0 when vehicle.v_min = 0 (the straight manoeuvre "
                    f"flies at v_min + margin (v_max - v_min), which must be > 0), got {self.barrier.margin!r}"
                )
            if len(aircraft) > 1:
                self._check_straight_speeds()
        check_sensing_range(self)
        if self.geofences:
            self._check_geofences()

    def _check_geofences(self) -> None:
        """Refuse what no filter can fly: a keep-in area without room for the evading circle, an
        aircraft starting with a region's barrier below 0, a goal or waypoint in a forbidden place."""
        geofences = tuple(self.geofences) if isinstance(self.geofences, (list, tuple)) else None
        if geofences is None or not all(isinstance(item, GeofenceConfig) for item in geofences):
            raise ScenarioError(f"geofence: expected a list of [[geofence]] tables, got {self.geofences!r}")
        _set(self, "geofences", geofences)
        if self.barrier.kind != "turn":
            raise ScenarioError(
                f"barrier.kind: expected 'turn' with [[geofence]] tables (the geofence barriers share the "
                f"evading turn), got {self.barrier.kind!r}"
            )
        if self.filter.mode != "decentralized":
            raise ScenarioError(
                f"filter.mode: expected 'decentralized' with [[geofence]] tables (static rows are local), "
                f"got {self.filter.mode!r}"
            )
        shaped = [k for k, item in enumerate(geofences) if item.kind == "keep_in" and item.region.shape is not None]
        if len(shaped) > 1:
            raise ScenarioError(
                f"geofence[{shaped[1]}].kind: expected at most one keep_in area with a shape "
                f"(geofence[{shaped[0]}] is one), got another"
            )
        states = self.initial_states()
        columns = aircraft_columns(self.aircraft)
        for index, item in enumerate(geofences):
            region = item.region
            barrier = GeofenceBarrier(region, self.vehicle, margin=self.barrier.margin)
            label = f"geofence[{index}]" + (f" ({region.name!r})" if region.name else "")
            room = barrier.min_room()
            if region.kind == "keep_in" and room < 0.0:
                raise ScenarioError(
                    f"geofence[{index}].{region.shape}: expected a keep_in area that holds the evading circle "
                    f"(radius {abs(barrier.radius):.6g} m; the largest circle inside has radius "
                    f"{region.largest_inscribed_radius():.6g} m), got one too narrow"
                )
            values = barrier.value(states)
            worst = int(np.argmin(values))
            if values[worst] < 0.0:
                raise ScenarioError(
                    f"aircraft[{worst}].position: expected a start whose evading circle (radius "
                    f"{abs(barrier.radius):.6g} m) is clear of {label}, got {list(self.aircraft[worst].position)!r} "
                    f"(barrier {values[worst]:.6g} m)"
                )
            side = "inside" if region.kind == "keep_out" else "outside"
            bad_goals = np.flatnonzero(region.violates(columns.goals))
            if bad_goals.size:
                craft_index = int(bad_goals[0])
                raise ScenarioError(
                    f"aircraft[{craft_index}].goal: expected a point outside keep_out zones and inside the keep_in "
                    f"area, got {list(self.aircraft[craft_index].goal)!r} ({side} {label})"
                )
            for craft_index, craft in enumerate(self.aircraft):
                if craft.waypoints and np.any(region.violates(np.asarray(craft.waypoints))):
                    point_index = int(np.flatnonzero(region.violates(np.asarray(craft.waypoints)))[0])
                    raise ScenarioError(
                        f"aircraft[{craft_index}].waypoints[{point_index}]: expected a point outside keep_out zones "
                        f"and inside the keep_in area, got {list(craft.waypoints[point_index])!r} ({side} {label})"
                    )

    def _check_sensing_times(self) -> None:
        # The sensor counts its times in steps of dt (SensingConfig.model): every count must stay
        # within MAX_STEPS (compared as products: a time / dt may overflow).
        sensing, dt = self.sensing, self.sim.dt
        for key, seconds in (("latency_s", sensing.latency_s), ("burst_s", sensing.burst_s)):
            if seconds > MAX_STEPS * dt:
                raise ScenarioError(
                    f"sensing.{key}: expected at most {MAX_STEPS:g} steps of sim.dt = {dt!r} s "
                    f"(<= {MAX_STEPS * dt:g} s), got {seconds!r}"
                )
        rate = sensing.update_rate_hz
        if not math.isinf(rate) and rate * dt * MAX_STEPS < 1.0:
            raise ScenarioError(
                f"sensing.update_rate_hz: expected at least one update in {MAX_STEPS:g} steps of sim.dt = {dt!r} s "
                f"(a rate >= {1.0 / (MAX_STEPS * dt):g} Hz), got {rate!r}"
            )

    def _check_lag_states(self) -> None:
        # h_lag is the turn barrier's, from the kinematic lag plant's states, on the reference pipeline.
        plant, limits = self.plant, self.vehicle
        lagged = limits.autopilot_lag_s > 0.0 or any(
            (getattr(plant, name) or 0.0) > 0.0 for name in LAG_KEYS if name != "dead_time_s"
        )
        reason = None
        if self.barrier.kind != "turn":
            reason = f"barrier.kind = 'turn' (h_lag is the turn barrier's), got kind {self.barrier.kind!r}"
        elif not lagged:
            reason = "a lagged vehicle (vehicle.autopilot_lag_s or a per-channel lag key > 0), got none"
        elif self.filter.mode != "decentralized":
            reason = f"filter.mode = 'decentralized', got {self.filter.mode!r}"
        elif self.sim.engine == "compiled":
            reason = "sim.engine 'auto' or 'reference' (the compiled engine has no h_lag), got 'compiled'"
        elif not self.sensing.model(self.sim.dt).ideal:
            reason = "an ideal sensor (h_lag reads true states and inputs), got a sensor model with errors"
        elif not all(craft.cooperative for craft in self.aircraft):
            reason = "cooperative aircraft (h_lag has no intruder's worst case), got a non-cooperative one"
        if reason is not None:
            raise ScenarioError(f"barrier.lag: expected 'off' or {reason}")
        up = limits.autopilot_lag_s if plant.speed_up_lag_s is None else plant.speed_up_lag_s
        down = limits.autopilot_lag_s if plant.slow_down_lag_s is None else plant.slow_down_lag_s
        if (up > 0.0) != (down > 0.0):
            raise ScenarioError(
                f"vehicle.speed_up_lag_s, vehicle.slow_down_lag_s: expected both > 0 or both 0 with "
                f"barrier.lag = 'states', got {up!r} and {down!r}"
            )

    def _check_turn_radius(self) -> None:
        # r = v / omega of the evading turn; beyond LENGTH_MAX its squares lose every digit of the
        # separations (and overflow for a turn rate like 1e-300 rad/s).
        limits, margin = self.vehicle, self.barrier.margin
        speed = evading_speed(limits, margin)
        rate = (1.0 - margin) * limits.omega_max
        if speed <= LENGTH_MAX * rate:
            return
        radius = f"r = v / ((1 - margin) omega_max) = {speed / rate:.6g} m"
        if margin > 0.999:
            raise ScenarioError(
                f"barrier.margin: expected a margin giving the evading turn a radius <= {LENGTH_MAX:g} m "
                f"({radius}), got {margin!r}"
            )
        raise ScenarioError(
            f"vehicle.turn_rate_max_deg: expected a turn rate giving the evading turn a radius <= {LENGTH_MAX:g} m "
            f"({radius}), got {math.degrees(limits.omega_max)!r}"
        )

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
        columns = aircraft_columns(self.aircraft)
        states = np.empty((self.count, 4))
        states[:, [0, 1, 3]] = columns.positions
        states[:, 2] = columns.headings
        return states

    def goals(self) -> np.ndarray:
        """Goal positions ``[x, y, z]``, m, shape (N, 3)."""
        return aircraft_columns(self.aircraft).goals.copy()


@dataclass(frozen=True)
class AircraftColumns:
    """An aircraft list as arrays (read-only; :func:`aircraft_columns`).

    Attributes
    ----------
    positions, goals : ndarray (N, 3)
        m.
    headings, spawn_times : ndarray (N,)
        rad, s.
    speeds : ndarray (N,)
        Each aircraft's own speed, m/s, NaN for None.
    cooperative : ndarray (N,) bool
    waypoints : ndarray (N,) int
        How many waypoints each aircraft flies before its goal.
    """

    positions: np.ndarray
    goals: np.ndarray
    headings: np.ndarray
    spawn_times: np.ndarray
    speeds: np.ndarray
    cooperative: np.ndarray
    waypoints: np.ndarray


_COLUMNS: dict[int, tuple[tuple[AircraftConfig, ...], AircraftColumns]] = {}


def aircraft_columns(aircraft: tuple[AircraftConfig, ...], known: AircraftColumns | None = None) -> AircraftColumns:
    """The fields of a (checked) aircraft list as read-only arrays, built once per list (the
    lists last asked for are kept, by identity); ``known``: the arrays of a list just built from
    them (a file read as columns), kept as they are."""
    cached = _COLUMNS.get(id(aircraft))
    if cached is not None and cached[0] is aircraft:
        return cached[1]
    columns = known or AircraftColumns(
        positions=np.array([a.position for a in aircraft], dtype=float).reshape(-1, 3),
        goals=np.array([a.goal for a in aircraft], dtype=float).reshape(-1, 3),
        headings=np.array([a.heading for a in aircraft], dtype=float),
        spawn_times=np.array([a.spawn_time for a in aircraft], dtype=float),
        speeds=np.array([math.nan if a.speed is None else a.speed for a in aircraft], dtype=float),
        cooperative=np.array([a.cooperative for a in aircraft], dtype=bool),
        waypoints=np.array([len(a.waypoints) for a in aircraft], dtype=np.int64),
    )
    for name in ("positions", "goals", "headings", "spawn_times", "speeds", "cooperative", "waypoints"):
        getattr(columns, name).setflags(write=False)
    if len(_COLUMNS) >= 8:
        _COLUMNS.pop(next(iter(_COLUMNS)))
    _COLUMNS[id(aircraft)] = (aircraft, columns)
    return columns


# --------------------------------------------------------------------------- sensing range


# The aircraft lists checked last, by identity: dataclasses.replace of a scenario (resolve, reseed,
# a sweep's overrides) keeps its tuple, whose own checks need not run again for every aircraft.
_CHECKED: dict[int, tuple[tuple[AircraftConfig, ...], tuple[float, float, float]]] = {}


def _checked_aircraft(aircraft: tuple[AircraftConfig, ...]) -> tuple[float, float, float]:
    """Check an aircraft list on its own (each an AircraftConfig, the positions distinct at each
    spawn time); return its earliest spawn time and its slowest and fastest own speeds (inf and
    -inf without any)."""
    cached = _CHECKED.get(id(aircraft))
    if cached is not None and cached[0] is aircraft:
        return cached[1]
    if len(aircraft) >= _COLUMN_CHECK_MIN and all(type(craft) is AircraftConfig for craft in aircraft):
        found = _checked_columns(aircraft_columns(aircraft))
        if found is not None:
            if len(_CHECKED) >= 8:
                _CHECKED.pop(next(iter(_CHECKED)))
            _CHECKED[id(aircraft)] = (aircraft, found)
            return found
    seen: dict[tuple[tuple[float, float, float], float], int] = {}
    for index, craft in enumerate(aircraft):
        if not isinstance(craft, AircraftConfig):
            raise ScenarioError(f"aircraft[{index}]: expected an AircraftConfig, got {craft!r}")
        # Two aircraft may enter at one point at different times (a flow's origin).
        where = (craft.position, craft.spawn_time)
        if where in seen:
            raise ScenarioError(
                f"aircraft[{index}].position: expected a position distinct from "
                f"aircraft[{seen[where]}].position, got {list(craft.position)!r}"
            )
        seen[where] = index
    speeds = [craft.speed for craft in aircraft if craft.speed is not None]
    found = (
        min(craft.spawn_time for craft in aircraft),
        min(speeds, default=math.inf),
        max(speeds, default=-math.inf),
    )
    if len(_CHECKED) >= 8:
        _CHECKED.pop(next(iter(_CHECKED)))
    _CHECKED[id(aircraft)] = (aircraft, found)
    return found


# From this many aircraft the list is checked on its columns (below it the loop is as fast).
_COLUMN_CHECK_MIN = 256


def _checked_columns(columns: AircraftColumns) -> tuple[float, float, float] | None:
    """:func:`_checked_aircraft`'s answer from the columns of a list of AircraftConfig, or None
    when two aircraft share a position and spawn time (the loop then names the first of them).

    Distinct x settle it; else the rows ``(x, y, z, spawn_time)`` sorted (comparisons: -0.0
    equals 0.0 as in the loop's tuples) and compared with their successors. The minimum and
    maximum are the loop's: of the same Python floats in the same order."""
    x = np.sort(columns.positions[:, 0])
    if np.any(x[1:] == x[:-1]):  # some x shared (a grid, a line): the whole rows decide
        rows = np.column_stack([columns.positions, columns.spawn_times])
        ordered = rows[np.lexsort(rows.T[::-1])]
        if np.any(np.all(ordered[1:] == ordered[:-1], axis=1)):
            return None
    own = columns.speeds[~np.isnan(columns.speeds)]  # NaN: no own speed
    speeds = own.tolist()
    return (
        min(columns.spawn_times.tolist()),
        min(speeds, default=math.inf),
        max(speeds, default=-math.inf),
    )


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
            eps=0.0 if isinstance(barrier.eps, str) else barrier.eps,
        ).min_sensing_range()
    except ParameterError as exc:
        raise ScenarioError(f"barrier: {exc}") from exc
    if scenario.sensing.range <= minimum:
        raise ScenarioError(
            f"sensing.range: expected a range above the minimum sensing range R_min = {minimum:.4f} m "
            f"for this barrier, got {scenario.sensing.range!r}"
        )
    return minimum
