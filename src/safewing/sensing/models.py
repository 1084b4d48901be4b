r"""Sensor models: what a filter is told about its neighbours, as opposed to what is true.

The paper's guarantee assumes every neighbour within range ``R`` is known exactly and at once.
A :class:`SensorModel` departs from that in the ways fielded sensors do, each off by default:

* position noise (``position_noise_m``, standard deviation per axis and measurement) and heading
  noise (``heading_noise``, rad);
* missed detections: probability ``dropout`` per step, independent, or in bursts of mean
  length ``burst_steps`` (a two-state Gilbert–Elliott chain per observer–target pair, with
  stationary miss probability ``dropout``: ``P(good -> bad) = dropout / ((1 - dropout) L)``,
  ``P(bad -> good) = 1 / L``);
* detection probability that falls off near the range limit: 1 up to ``R - falloff_m``, then
  linearly down to ``edge_probability`` at ``R``;
* latency: a report describes the target ``latency_steps`` steps ago;
* update rate: a new report every ``update_steps`` steps, the last one held in between;
* quantisation of the reported position, altitude, heading and speed, as broadcast messages
  have (``position_quantum_m``, ``altitude_quantum_m``, ``heading_quantum``,
  ``speed_quantum_mps``; :meth:`SensorModel.adsb` takes ADS-B's), and the sender's commanded
  turn rate in its reports (``intent``).

Given the senders' inputs (``Sensor.observe(k, states, inputs)``, what the track layer
:mod:`safewing.sensing.tracks` asks for), every report also carries the step it describes and
the target's velocity at it (speed and climb rate; the commanded turn rate too with
``intent``); without them the reports are today's, bit for bit.

:class:`Sensor` runs a model over a run (it holds the delay line, the burst states and the held
reports) and returns :class:`Observations`: for every observer, the targets it is told about
and their reported states. Detection is decided on the reported (delayed) geometry. An ideal
model returns None, and the filter then takes today's exact path (bit-identical results).

A sensor can run several independent worlds packed as contiguous blocks of one fleet
(:class:`~safewing.sensing.worlds.Worlds`, used by :func:`safewing.simulate_many`): no aircraft senses another world.
Its random draws are counter-based: every uniform is a hash (splitmix64's finaliser, chained)
of the world's seed, the step, the world-local observer and target and the draw's index, and
normals come from pairs of uniforms by Box-Muller. A world's reports therefore do not depend
on what else is packed with it, and a world run alone gets the same draws.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..errors import ParameterError
from .ideal import positions
from .worlds import Worlds

__all__ = [
    "ADSB_ALTITUDE_QUANTUM_M",
    "ADSB_HEADING_QUANTUM",
    "ADSB_POSITION_QUANTUM_M",
    "ADSB_SPEED_QUANTUM_MPS",
    "Observations",
    "Sensor",
    "SensorModel",
    "counter_uniforms",
]

#: ADS-B's airborne position resolution (17-bit CPR latitude: 360 / 60 / 2**17 deg), m.
ADSB_POSITION_QUANTUM_M = 5.1
#: ADS-B's barometric altitude resolution (25 ft), m.
ADSB_ALTITUDE_QUANTUM_M = 7.62
#: ADS-B's heading resolution (10 bits, 360/1024 deg), rad.
ADSB_HEADING_QUANTUM = math.radians(360.0 / 1024.0)
#: ADS-B's vertical-rate resolution (64 ft/min; ground speed has 1 kt = 0.514 m/s), m/s.
ADSB_SPEED_QUANTUM_MPS = 0.514


@dataclass(frozen=True)
class SensorModel:
    """Departures of a range sensor from the ideal one (all off by default).

    Parameters
    ----------
    position_noise_m : float
        Standard deviation of the reported position, per axis, m (>= 0).
    heading_noise : float
        Standard deviation of the reported heading, rad (>= 0).
    dropout : float
        Probability that a target in range is not reported at a step, in [0, 1).
    burst_steps : float
        Mean length of a run of missed reports, steps (>= 1; 1 = independent misses).
    falloff_m : float
        Width of the band below the range where detection becomes uncertain, m (>= 0).
    edge_probability : float
        Detection probability at the range limit, in [0, 1] (used when ``falloff_m > 0``).
    latency_steps : int
        Age of every report, steps (>= 0).
    update_steps : int
        Steps between reports (>= 1); the last report is held in between.
    position_quantum_m, altitude_quantum_m : float
        Resolution of the reported horizontal position (per axis) and altitude, m (>= 0; 0: exact).
    heading_quantum : float
        Resolution of the reported heading, rad (>= 0).
    speed_quantum_mps : float
        Resolution of the reported speed and climb rate, m/s (>= 0).
    intent : bool
        Reports carry the sender's commanded turn rate (as ADS-B intent or a V2V broadcast
        would); without it a track estimates the turn rate from successive headings.
    """

    position_noise_m: float = 0.0
    heading_noise: float = 0.0
    dropout: float = 0.0
    burst_steps: float = 1.0
    falloff_m: float = 0.0
    edge_probability: float = 1.0
    latency_steps: int = 0
    update_steps: int = 1
    position_quantum_m: float = 0.0
    altitude_quantum_m: float = 0.0
    heading_quantum: float = 0.0
    speed_quantum_mps: float = 0.0
    intent: bool = False

    def __post_init__(self) -> None:
        _validate.nonnegative("position_noise_m", self.position_noise_m)
        _validate.nonnegative("heading_noise", self.heading_noise)
        if not (_validate.is_number(self.dropout) and 0.0 <= float(self.dropout) < 1.0):
            raise ParameterError(f"dropout: expected a probability in [0, 1), got {self.dropout!r}")
        if not (_validate.is_number(self.burst_steps) and float(self.burst_steps) >= 1.0):
            raise ParameterError(f"burst_steps: expected a mean burst length >= 1 step, got {self.burst_steps!r}")
        _validate.nonnegative("falloff_m", self.falloff_m)
        if not (_validate.is_number(self.edge_probability) and 0.0 <= float(self.edge_probability) <= 1.0):
            raise ParameterError(f"edge_probability: expected a probability in [0, 1], got {self.edge_probability!r}")
        for name, minimum in (("latency_steps", 0), ("update_steps", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                raise ParameterError(f"{name}: expected an integer >= {minimum}, got {value!r}")
        for name in ("position_quantum_m", "altitude_quantum_m", "heading_quantum", "speed_quantum_mps"):
            _validate.nonnegative(name, getattr(self, name))
        if not isinstance(self.intent, bool):
            raise ParameterError(f"intent: expected True or False, got {self.intent!r}")

    @classmethod
    def adsb(
        cls, dt: float, rate_hz: float = 1.0, latency_s: float = 0.5, dropout: float = 0.0, intent: bool = False
    ) -> SensorModel:
        """An ADS-B-like broadcast at a step of ``dt`` s: ``rate_hz`` reports per second, each
        ``latency_s`` old, a fraction ``dropout`` missed (independently), quantised as the
        1090ES messages are (DO-260B; docs/robustness.md): airborne position in CPR with
        17 bits, about 5.1 m (``position_quantum_m = 5.1``); altitude in 25 ft
        (``altitude_quantum_m = 7.62``); heading 360/1024 deg (the 10-bit heading of the
        airborne velocity message); ground speed and vertical rate in 1 kt and 64 ft/min
        (``speed_quantum_mps = 0.514``, the coarser one for both)."""
        _validate.positive("dt", dt)
        _validate.positive("rate_hz", rate_hz)
        _validate.nonnegative("latency_s", latency_s)
        return cls(
            dropout=dropout,
            latency_steps=int(round(latency_s / dt)),
            update_steps=max(1, int(round(1.0 / (rate_hz * dt)))),
            position_quantum_m=ADSB_POSITION_QUANTUM_M,
            altitude_quantum_m=ADSB_ALTITUDE_QUANTUM_M,
            heading_quantum=ADSB_HEADING_QUANTUM,
            speed_quantum_mps=ADSB_SPEED_QUANTUM_MPS,
            intent=intent,
        )

    @property
    def quantised(self) -> bool:
        """Whether reports are rounded to a resolution."""
        return bool(self.position_quantum_m or self.altitude_quantum_m or self.heading_quantum)

    @property
    def ideal(self) -> bool:
        """Whether this is the paper's sensor (exact, instantaneous, complete)."""
        return (
            self.position_noise_m == 0.0
            and self.heading_noise == 0.0
            and self.dropout == 0.0
            and (self.falloff_m == 0.0 or self.edge_probability == 1.0)
            and self.latency_steps == 0
            and self.update_steps == 1
            and not self.quantised
        )


@dataclass(frozen=True)
class Observations:
    """What every observer is told at one step (P reports).

    Attributes
    ----------
    observer, target : ndarray (P,) int64
        Sorted by observer, then target.
    states : ndarray (P, 4)
        The reported state of each target (noisy, delayed, held); from a track layer
        (:mod:`safewing.sensing.tracks`), its state predicted to the present.
    report_step : ndarray (P,) int64 or None
        The step each report describes (given the senders' inputs; see :meth:`Sensor.observe`).
    inputs : ndarray (P, 3) or None
        The target's ``[v, omega, zeta]`` at its report (omega NaN without intent; a row of NaN
        where no input is known yet).
    buffer : ndarray (P,) or None
        From a track layer: the buffer each pair's barrier adds to D_s, m (the bound on how far
        the prediction can be from the truth, docs/robustness.md).
    buffer_rate : ndarray (P,) or None
        Its growth rate, m/s (the time-varying barrier's ``b'``).
    """

    observer: np.ndarray
    target: np.ndarray
    states: np.ndarray
    report_step: np.ndarray | None = None
    inputs: np.ndarray | None = None
    buffer: np.ndarray | None = None
    buffer_rate: np.ndarray | None = None


_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_STREAM = 0x5E45  # the sensor's stream within a run's seed


def _mix(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser of ``z + gamma`` (uint64 arrays, wrapping)."""
    z = z + _GAMMA
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def counter_uniforms(seed, *counters) -> np.ndarray:
    """Uniforms in [0, 1) that are a pure function of their counters (a chained splitmix64 hash).

    Parameters
    ----------
    seed : int or ndarray
        One seed, or one per draw (taken as uint64).
    *counters : int or ndarray of int
        E.g. step, observer, target, draw index; broadcast together.

    Returns
    -------
    ndarray of float
        53-bit uniforms, the broadcast shape of the arguments.
    """
    with np.errstate(over="ignore"):
        h = _mix(np.asarray(seed, dtype=np.uint64))
        for counter in counters:
            h = _mix(h ^ np.asarray(counter).astype(np.uint64))
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def _seed64(seed) -> int:
    """A run's seed (int, or a Generator to draw one from) as the sensor's 64-bit stream seed."""
    if isinstance(seed, np.random.Generator):
        seed = int(seed.integers(0, 2**63))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ParameterError(f"seed: expected an integer or a numpy Generator, got {seed!r}")
    value = np.array([int(seed) & 0xFFFFFFFFFFFFFFFF], dtype=np.uint64)
    with np.errstate(over="ignore"):
        return int(_mix(_mix(value) ^ np.uint64(_STREAM))[0])


class Sensor:
    """A :class:`SensorModel` run over one simulation (stateful: delay line, bursts, holds).

    Parameters
    ----------
    model : SensorModel
    sensing_range : float
        R, m (``math.inf`` for unlimited).
    count : int or sequence of int
        Number of aircraft N, or the aircraft of each packed world (:class:`Worlds`).
    seed : int or numpy.random.Generator or sequence of int
        The run's seed (one per world when packed); a Generator gives one draw to seed from.
        Every random draw is a hash of it with the step, observer, target and draw index
        (:func:`counter_uniforms`), so a world's reports do not depend on the others.
    with_inputs : bool
        Reports carry their step and the target's velocity (:meth:`observe` is then given the
        inputs every aircraft flew; what :class:`safewing.sensing.tracks.Tracker` needs).
    """

    def __init__(self, model: SensorModel, sensing_range: float, count, seed, *, with_inputs: bool = False):
        if not isinstance(model, SensorModel):
            raise ParameterError(f"model: expected a SensorModel, got {type(model).__name__}")
        self.model = model
        self.sensing_range = _validate.positive_or_inf("sensing_range", sensing_range)
        self.worlds = Worlds([int(count)] if isinstance(count, (int, np.integer)) else [int(c) for c in count])
        self.count = self.worlds.total
        seeds = [seed] if isinstance(seed, (int, np.integer, np.random.Generator)) else list(seed)
        if len(seeds) != len(self.worlds):
            raise ParameterError(f"seed: expected one per world ({len(self.worlds)}), got {len(seeds)}")
        self.seeds = np.array([_seed64(s) for s in seeds], dtype=np.uint64)
        self.history: deque[np.ndarray] = deque(maxlen=model.latency_steps + 1)
        # Gilbert-Elliott state per observer-target pair, as sorted keys and their states.
        self._keys = np.empty(0, dtype=np.int64)
        self._bad = np.empty(0, dtype=bool)
        self.held: Observations | None = None
        self.with_inputs = bool(with_inputs)
        self.inputs: deque[np.ndarray | None] = deque(maxlen=model.latency_steps + 1)

    def observe(self, k: int, states: np.ndarray, inputs: np.ndarray | None = None) -> Observations | None:
        """The reports available at step ``k`` for true states (N, 4); None for an ideal sensor.

        ``inputs`` (N, 3), optional: what every aircraft flew over the previous step (None at
        the first step): the reports then carry their step and the target's velocity at it
        (:attr:`Observations.report_step`, :attr:`Observations.inputs`).
        """
        model = self.model
        if model.ideal:
            return None
        self.history.append(states.copy())
        if self.with_inputs:
            self.inputs.append(None if inputs is None else np.array(inputs, dtype=float))
        if self.held is not None and k % model.update_steps:
            return self.held
        past = self.history[0]  # the state latency_steps ago (or the oldest one at the start)
        pairs = self.worlds.pairs(past, self.sensing_range)
        observer = np.concatenate([pairs[:, 0], pairs[:, 1]])
        target = np.concatenate([pairs[:, 1], pairs[:, 0]])
        order = np.lexsort((target, observer))
        observer, target = observer[order], target[order]
        keep = self._detected(k, observer, target, past)
        observer, target = observer[keep], target[keep]
        reported = np.take(past, target, axis=0)  # a copy, as past[target] (faster)
        if model.position_noise_m > 0.0:
            noise = model.position_noise_m * self._normals(k, observer, target, [2, 4, 6])
            for column, axis in enumerate((0, 1, 3)):  # reported[:, [0, 1, 3]] += noise, column by column
                reported[:, axis] += noise[:, column]
        if model.heading_noise > 0.0:
            reported[:, 2] += model.heading_noise * self._normals(k, observer, target, [8])[:, 0]
        for axis, quantum in ((0, model.position_quantum_m), (1, model.position_quantum_m)):
            if quantum > 0.0:
                reported[:, axis] = np.round(reported[:, axis] / quantum) * quantum
        if model.altitude_quantum_m > 0.0:
            reported[:, 3] = np.round(reported[:, 3] / model.altitude_quantum_m) * model.altitude_quantum_m
        if model.heading_quantum > 0.0:
            reported[:, 2] = np.round(reported[:, 2] / model.heading_quantum) * model.heading_quantum
        if not self.with_inputs:
            self.held = Observations(observer, target, reported)
            return self.held
        step = np.full(len(observer), k - (len(self.history) - 1), dtype=np.int64)
        flown = self.inputs[0]
        if flown is None:
            velocity = np.full((len(observer), 3), np.nan)
        else:
            velocity = np.take(flown, target, axis=0)
            if model.speed_quantum_mps > 0.0:
                q = model.speed_quantum_mps
                velocity[:, [0, 2]] = np.round(velocity[:, [0, 2]] / q) * q
            if not model.intent:
                velocity[:, 1] = np.nan
        self.held = Observations(observer, target, reported, step, velocity)
        return self.held

    def _uniforms(self, k: int, observer: np.ndarray, target: np.ndarray, draw) -> np.ndarray:
        """Uniforms (P, D) for the reports (observer, target) at step ``k``, draws ``draw`` (D,)."""
        worlds = self.worlds
        seed = self.seeds[worlds.world[observer]][:, None]
        draw = np.asarray(draw)[None, :]
        return counter_uniforms(seed, k, worlds.local[observer][:, None], worlds.local[target][:, None], draw)

    def _normals(self, k: int, observer: np.ndarray, target: np.ndarray, draws: list[int]) -> np.ndarray:
        """Standard normals (P, D) by Box-Muller from the uniform draws ``d`` and ``d + 1``."""
        # One hash pass for both columns of each draw (each column is a function of its own
        # counters only, so this is what two calls give).
        both = self._uniforms(k, observer, target, [*draws, *(d + 1 for d in draws)])
        first, second = both[:, : len(draws)], both[:, len(draws) :]
        return np.sqrt(-2.0 * np.log1p(-first)) * np.cos(2.0 * np.pi * second)

    def _detected(self, k: int, observer: np.ndarray, target: np.ndarray, states: np.ndarray) -> np.ndarray:
        model = self.model
        keep = np.ones(len(observer), dtype=bool)
        if model.falloff_m > 0.0 and model.edge_probability < 1.0 and math.isfinite(self.sensing_range):
            distance = np.linalg.norm(positions(states)[observer] - positions(states)[target], axis=1)
            depth = np.clip((self.sensing_range - distance) / model.falloff_m, 0.0, 1.0)
            probability = model.edge_probability + (1.0 - model.edge_probability) * depth
            keep &= self._uniforms(k, observer, target, [0])[:, 0] < probability
        if model.dropout > 0.0:
            keep &= ~self._missed(k, observer, target)
        return keep

    def _missed(self, k: int, observer: np.ndarray, target: np.ndarray) -> np.ndarray:
        model = self.model
        draws = self._uniforms(k, observer, target, [1])[:, 0]
        if model.burst_steps <= 1.0:
            return draws < model.dropout
        to_bad = model.dropout / ((1.0 - model.dropout) * model.burst_steps)
        to_good = 1.0 / model.burst_steps
        key = observer * self.count + target
        where = np.searchsorted(self._keys, key)
        slot = np.minimum(where, max(len(self._keys) - 1, 0))
        known = (where < len(self._keys)) & (self._keys[slot] == key) if len(self._keys) else np.zeros(len(key), bool)
        previous = self._bad[slot] if len(self._keys) else np.zeros(len(key), dtype=bool)
        # A new pair starts in the chain's stationary distribution.
        bad = np.where(known, np.where(previous, draws >= to_good, draws < to_bad), draws < model.dropout)
        self._bad[slot[known]] = bad[known]
        if not known.all():
            keys = np.concatenate([self._keys, key[~known]])
            states = np.concatenate([self._bad, bad[~known]])
            order = np.argsort(keys, kind="stable")
            self._keys, self._bad = keys[order], states[order]
        return bad
