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
* update rate: a new report every ``update_steps`` steps, the last one held in between.

:class:`Sensor` runs a model over a run (it holds the random state, the delay line and the held
reports) and returns :class:`Observations`: for every observer, the targets it is told about
and their reported states. Detection is decided on the reported (delayed) geometry. An ideal
model returns None, and the filter then takes today's exact path (bit-identical results).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from . import _validate
from .errors import ParameterError
from .sensing import positions, sensed_pairs

__all__ = ["Observations", "Sensor", "SensorModel"]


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
    """

    position_noise_m: float = 0.0
    heading_noise: float = 0.0
    dropout: float = 0.0
    burst_steps: float = 1.0
    falloff_m: float = 0.0
    edge_probability: float = 1.0
    latency_steps: int = 0
    update_steps: int = 1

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
        )


@dataclass(frozen=True)
class Observations:
    """What every observer is told at one step (P reports).

    Attributes
    ----------
    observer, target : ndarray (P,) int64
        Sorted by observer, then target.
    states : ndarray (P, 4)
        The reported state of each target (noisy, delayed, held).
    """

    observer: np.ndarray
    target: np.ndarray
    states: np.ndarray


class Sensor:
    """A :class:`SensorModel` run over one simulation (stateful: random draws, delay, holds).

    Parameters
    ----------
    model : SensorModel
    sensing_range : float
        R, m (``math.inf`` for unlimited).
    count : int
        Number of aircraft N.
    rng : numpy.random.Generator
        The run's generator (the sensor draws nothing when the model is ideal).
    """

    def __init__(self, model: SensorModel, sensing_range: float, count: int, rng: np.random.Generator):
        if not isinstance(model, SensorModel):
            raise ParameterError(f"model: expected a SensorModel, got {type(model).__name__}")
        self.model = model
        self.sensing_range = _validate.positive_or_inf("sensing_range", sensing_range)
        self.count = count
        self.rng = rng
        self.history: deque[np.ndarray] = deque(maxlen=model.latency_steps + 1)
        self.bad: dict[int, bool] = {}  # Gilbert-Elliott state per observer-target pair
        self.held: Observations | None = None

    def observe(self, k: int, states: np.ndarray) -> Observations | None:
        """The reports available at step ``k`` for true states (N, 4); None for an ideal sensor."""
        model = self.model
        if model.ideal:
            return None
        self.history.append(states.copy())
        if self.held is not None and k % model.update_steps:
            return self.held
        past = self.history[0]  # the state latency_steps ago (or the oldest one at the start)
        pairs = sensed_pairs(past, self.sensing_range)
        observer = np.concatenate([pairs[:, 0], pairs[:, 1]])
        target = np.concatenate([pairs[:, 1], pairs[:, 0]])
        keep = self._detected(observer, target, past)
        observer, target = observer[keep], target[keep]
        order = np.lexsort((target, observer))
        observer, target = observer[order], target[order]
        reported = past[target].copy()
        if model.position_noise_m > 0.0:
            reported[:, [0, 1, 3]] += self.rng.normal(0.0, model.position_noise_m, (len(target), 3))
        if model.heading_noise > 0.0:
            reported[:, 2] += self.rng.normal(0.0, model.heading_noise, len(target))
        self.held = Observations(observer, target, reported)
        return self.held

    def _detected(self, observer: np.ndarray, target: np.ndarray, states: np.ndarray) -> np.ndarray:
        model = self.model
        keep = np.ones(len(observer), dtype=bool)
        if model.falloff_m > 0.0 and model.edge_probability < 1.0 and math.isfinite(self.sensing_range):
            distance = np.linalg.norm(positions(states)[observer] - positions(states)[target], axis=1)
            depth = np.clip((self.sensing_range - distance) / model.falloff_m, 0.0, 1.0)
            probability = model.edge_probability + (1.0 - model.edge_probability) * depth
            keep &= self.rng.random(len(observer)) < probability
        if model.dropout > 0.0:
            keep &= ~self._missed(observer, target)
        return keep

    def _missed(self, observer: np.ndarray, target: np.ndarray) -> np.ndarray:
        model = self.model
        draws = self.rng.random(len(observer))
        if model.burst_steps <= 1.0:
            return draws < model.dropout
        to_bad = model.dropout / ((1.0 - model.dropout) * model.burst_steps)
        to_good = 1.0 / model.burst_steps
        missed = np.empty(len(observer), dtype=bool)
        for n, key in enumerate((observer * self.count + target).tolist()):
            bad = self.bad.get(key)
            if bad is None:  # a new pair starts in the chain's stationary distribution
                bad = draws[n] < model.dropout
            else:
                bad = draws[n] >= to_good if bad else draws[n] < to_bad
            self.bad[key] = bad
            missed[n] = bad
        return missed
