r"""Tracks: a neighbour remembered between reports, predicted to the present, with a bound.

A sensor's report describes a target some time ago (latency, update period) and some reports
never come (dropouts). The track layer sits between the :class:`~safewing.sensing.models.Sensor`
and the filter. It keeps one track per (observer, target) and, at every step,

* updates it with the newest report (state, the step it describes, the target's speed and climb
  rate and, with ``intent``, its commanded turn rate; without intent the turn rate is estimated
  from the heading change between the last two reports);
* predicts it to the present with the fixed-wing model, flying the last report's inputs for the
  report's age (the closed-form arc of a constant-rate turn);
* coasts it through missed reports up to ``coast_s``, and drops it after that (or sooner, when
  its buffer reaches ``max_buffer_m``, the room the barrier leaves);
* bounds how far the prediction can be from the truth, from the model alone: whatever the
  target did since its report within its limits (``v_min <= v <= v_max``, ``|w| <= w_max``,
  ``|zeta| <= zeta_max``), after ``a`` s.

With the filter's turn barrier (``TrackModel(barrier=...)``, what runs build), a bounded track
is the barrier's own bound (docs/robustness.md, "The bound"): flown straight and level at the
middle speed from the report (the reachable set's centre), the barrier evaluated at
:data:`HEADING_SAMPLES` headings across ``theta_r +- e_th(a)``, ``e_th = min(pi, e_th0 + w_max
a)``, and the lowest handed to the filter with the buffer ``b = e_pos(a) + 2 r e_th / (K - 1)``
(:meth:`TrackModel.reach`, :meth:`TrackModel.buffer`) and the rate ``b'`` from the barrier's
own slope in the heading. Without a barrier (and for the no-buffer tracks' predictions), with
``v^``, ``w^``, ``zeta^`` the inputs predicted with and ``e_p0``, ``e_z0``, ``e_th0`` the
report's own error bounds (quantisation, noise), the barrier-free bound :meth:`TrackModel.bound`:

.. math::

    e_\theta(a) = \min(\pi,\ e_{\theta 0} + (w_{max} + |\hat w|) a),\qquad
    e_v = \max(\hat v - v_{min},\ v_{max} - \hat v)

    e_{xy}(a) = e_{p0} + e_v a + \hat v\,(e_{\theta 0} a + (w_{max} + |\hat w|) a^2 / 2),\qquad
    e_z(a) = e_{z0} + (\zeta_{max} + |\hat\zeta|) a

(the velocity error is at most ``|v - v^| + v^ |theta - theta^|``, integrated), and the pair's
buffer is the margin formula of docs/robustness.md with the pair's own age,
``b(a) = sqrt(e_xy^2 + e_z^2) + 2 r e_th(a)``, growing at most at
``b'(a) = e_v + v^ (e_th0 + (w_max + |w^|) a) + zeta_max + |zeta^| + 2 r (w_max + |w^|)``.
A report of this step (age 0) gives ``b = b(0)`` (0 for an exact sensor) and ``b' = 0``: a pair
reported every step flies the ideal sensor's rows.

The filter evaluates each pair's barrier at the track's state with its buffer,
``h_b = h_{D_s + b}``, and adds ``-b'`` to the pair's slack (the time-varying barrier of
docs/robustness.md). A dropped track whose target was within ``lost_close_m`` of the observer
(true distance) is counted: ``tracks.lost_close`` in the run's summary.

Tracks are vectorised over the fleet (sorted keys ``observer * N + target``) and use no random
draw, so packed worlds get the tracks they get alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..barriers import PairBarrier, SensorCompatible, TurnBarrier
from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from .ideal import positions
from .models import Observations
from .worlds import Worlds

__all__ = ["HEADING_SAMPLES", "TrackModel", "TrackStep", "Tracker", "predict"]

#: Turn rates below this (rad/s) are flown as straight lines by :func:`predict`.
_STRAIGHT = 1e-12

#: Headings at which the barrier is evaluated across a track's reachable heading interval
#: (odd: the middle one is the report's own heading). The Lipschitz slack between two of them is
#: ``2 r e_th / (HEADING_SAMPLES - 1)``.
HEADING_SAMPLES = 9


@dataclass(frozen=True)
class TrackModel:
    """How tracks are kept and bounded.

    Parameters
    ----------
    limits : FixedWingLimits
        The targets' limits (the reachable set the bound comes from).
    radius : float
        Turn radius ``r`` of the evading manoeuvre, m (the ``2 r e_th`` term; with a barrier,
        the Lipschitz slack ``2 r e_th / (K - 1)`` between heading samples).
    dt : float
        The step, s.
    coast_s : float
        How long a track is kept without a report, s (> 0).
    position_error_m, altitude_error_m : float
        Bound on a report's horizontal and vertical position error, m (quantisation, noise).
    heading_error : float
        Bound on a report's heading error, rad.
    lost_close_m : float
        A track dropped with its target closer than this (true distance) is counted, m.
    max_buffer_m : float
        A track whose buffer reaches this is dropped before ``coast_s`` (the largest buffer the
        barrier has room for: below a sensor-compatible barrier's xi), m.
    bounded : bool
        Give the filter the buffer and its rate (default); False: the predicted states alone,
        with no buffer (prediction and coasting without the guarantee's price, for comparison).
    barrier : PairBarrier, optional
        The filter's pair barrier (a :class:`~safewing.barriers.TurnBarrier` or a sensor-compatible
        one built on it, turning on a radius of at most ``radius``). With it, bounded tracks get
        the barrier's own bound (:meth:`Tracker.update`: the worst of the reachable headings, the
        position's reach as a buffer); without it, the barrier-free bound :meth:`bound`.
    """

    limits: FixedWingLimits
    radius: float
    dt: float
    coast_s: float
    position_error_m: float = 0.0
    altitude_error_m: float = 0.0
    heading_error: float = 0.0
    lost_close_m: float = 0.0
    max_buffer_m: float = math.inf
    bounded: bool = True
    barrier: PairBarrier | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.limits, FixedWingLimits):
            raise ParameterError(f"limits: expected FixedWingLimits, got {type(self.limits).__name__}")
        _validate.positive("radius", abs(self.radius))
        _validate.positive("dt", self.dt)
        _validate.positive("coast_s", self.coast_s)
        for name in ("position_error_m", "altitude_error_m", "heading_error", "lost_close_m"):
            _validate.nonnegative(name, getattr(self, name))
        _validate.positive_or_inf("max_buffer_m", self.max_buffer_m)
        if not isinstance(self.bounded, bool):
            raise ParameterError(f"bounded: expected True or False, got {self.bounded!r}")
        if self.barrier is not None:
            inner = self.barrier.barrier if isinstance(self.barrier, SensorCompatible) else self.barrier
            if not isinstance(inner, TurnBarrier):
                raise ParameterError(
                    f"barrier: expected a TurnBarrier or a SensorCompatible one on it, got {type(inner).__name__}"
                )
            if abs(inner.radius) > abs(self.radius) * (1.0 + 1e-12):
                raise ParameterError(
                    f"barrier: expected a turn radius of at most radius = {abs(self.radius)!r} m, "
                    f"got {abs(inner.radius)!r}"
                )

    @property
    def coast_steps(self) -> int:
        """The largest age of a kept track, steps."""
        return int(math.floor(self.coast_s / self.dt + 1e-9))

    def bound(self, age, speed, turn, climb) -> tuple[np.ndarray, np.ndarray]:
        """The buffer ``b(a)`` and its rate ``b'(a)`` (m, m/s) for ages ``a`` (s) of tracks
        predicted with inputs ``speed``, ``turn``, ``climb`` (broadcast arrays)."""
        limits = self.limits
        age = np.asarray(age, dtype=float)
        speed = np.clip(np.asarray(speed, dtype=float), limits.v_min, limits.v_max)
        drift = limits.omega_max + np.abs(turn)
        heading = self.heading_error + drift * age
        capped = heading >= math.pi
        heading = np.minimum(heading, math.pi)
        speed_error = np.maximum(speed - limits.v_min, limits.v_max - speed)
        horizontal = (
            self.position_error_m + speed_error * age + speed * (self.heading_error * age + 0.5 * drift * age**2)
        )
        vertical_rate = limits.zeta_max + np.abs(climb)
        vertical = self.altitude_error_m + vertical_rate * age
        r = abs(self.radius)
        buffer = np.hypot(horizontal, vertical) + 2.0 * r * heading
        rate = speed_error + speed * (self.heading_error + drift * age) + vertical_rate
        rate = rate + np.where(capped, 0.0, 2.0 * r * drift)
        return buffer, rate

    def reach(self, age) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The reachable set about the straight-and-level prediction at the middle speed, for
        ages ``a`` (s): ``(e_pos, e_pos', e_th, e_th')``, m, m/s, rad, rad/s.

        With ``v_c = (v_min + v_max) / 2``, ``e_v = (v_max - v_min) / 2``:
        ``e_xy = e_p0 + e_v a + v_c (e_th0 a + w_max a^2 / 2)``, ``e_z = e_z0 + zeta_max a``,
        ``e_pos = sqrt(e_xy^2 + e_z^2)`` and the heading interval's half-width about the
        report's heading ``e_th = min(pi, e_th0 + w_max a)``. The rates are upper bounds
        (``d/da sqrt(x^2 + z^2) <= sqrt(x'^2 + z'^2)``); ``e_th' = 0`` once capped at pi.
        """
        limits = self.limits
        age = np.asarray(age, dtype=float)
        middle = 0.5 * (limits.v_min + limits.v_max)
        spread = 0.5 * (limits.v_max - limits.v_min)
        w = limits.omega_max
        horizontal = self.position_error_m + spread * age + middle * (self.heading_error * age + 0.5 * w * age**2)
        horizontal_rate = spread + middle * (self.heading_error + w * age)
        vertical = self.altitude_error_m + limits.zeta_max * age
        heading = self.heading_error + w * age
        capped = heading >= math.pi
        return (
            np.hypot(horizontal, vertical),
            np.hypot(horizontal_rate, limits.zeta_max),
            np.minimum(heading, math.pi),
            np.where(capped, 0.0, w),
        )

    def buffer(self, age, speed, turn, climb) -> np.ndarray:
        """The buffer a track of age ``a`` (s) is handed with, m: with :attr:`barrier`, the
        position's reach plus the slack between heading samples (:meth:`reach`); else
        :meth:`bound`'s. What :attr:`max_buffer_m` is compared with."""
        if self.barrier is None:
            return self.bound(age, speed, turn, climb)[0]
        position, _, heading, _ = self.reach(age)
        return position + 2.0 * abs(self.radius) * heading / (HEADING_SAMPLES - 1)

    def largest_buffer(self) -> float:
        """``b(coast_s)`` at its worst (a target reported at full turn rate and climb), m."""
        limits = self.limits
        return float(self.buffer(self.coast_steps * self.dt, limits.v_max, limits.omega_max, limits.zeta_max))


def predict(states: np.ndarray, inputs: np.ndarray, age) -> np.ndarray:
    """States (..., 4) flown for ``age`` s (broadcast) at constant ``[v, omega, zeta]`` (..., 3):
    the closed-form arc of the fixed-wing model."""
    age = np.asarray(age, dtype=float)
    theta = states[..., 2]
    v, omega, zeta = inputs[..., 0], inputs[..., 1], inputs[..., 2]
    turn = omega * age
    straight = np.abs(omega) < _STRAIGHT
    safe = np.where(straight, 1.0, omega)
    out = np.array(states, dtype=float, copy=True)
    out[..., 0] += np.where(straight, v * age * np.cos(theta), v / safe * (np.sin(theta + turn) - np.sin(theta)))
    out[..., 1] += np.where(straight, v * age * np.sin(theta), v / safe * (np.cos(theta) - np.cos(theta + turn)))
    out[..., 2] = theta + turn
    out[..., 3] += zeta * age
    return out


@dataclass(frozen=True)
class TrackStep:
    """What the tracks did at one step, per world (W worlds).

    Attributes
    ----------
    tracks : ndarray (W,) int
        Tracks handed to the filter.
    buffer_sum : ndarray (W,)
        Sum of their buffers, m.
    dropped : ndarray (W,) int
        Tracks dropped at this step (coasted past ``coast_s`` or ``max_buffer_m``).
    lost_close : ndarray (W,) int
        Of those, the ones whose target was within ``lost_close_m`` (true distance).
    lost_close_m : float
        That distance, m.
    """

    tracks: np.ndarray
    buffer_sum: np.ndarray
    dropped: np.ndarray
    lost_close: np.ndarray
    lost_close_m: float


class Tracker:
    """The tracks of every observer over one run (stateful), for a sensor's reports.

    Parameters
    ----------
    model : TrackModel
    count : int or sequence of int
        Number of aircraft N, or the aircraft of each packed world.
    """

    def __init__(self, model: TrackModel, count):
        if not isinstance(model, TrackModel):
            raise ParameterError(f"model: expected a TrackModel, got {type(model).__name__}")
        self.model = model
        self.worlds = Worlds([int(count)] if isinstance(count, (int, np.integer)) else [int(c) for c in count])
        self.count = self.worlds.total
        self.keys = np.empty(0, dtype=np.int64)
        self.report = np.empty((0, 4))  # the last report's state
        self.step = np.empty(0, dtype=np.int64)  # the step it describes
        self.inputs = np.empty((0, 3))  # the inputs it is predicted with
        self.last: TrackStep | None = None

    def update(self, k: int, reports: Observations | None, states: np.ndarray) -> Observations:
        """The tracks at step ``k`` after the sensor's ``reports`` (with their steps and inputs).

        ``states`` (N, 4) are the true states, used only to count tracks lost close.
        """
        model = self.model
        if reports is not None and len(reports.observer):
            if reports.report_step is None or reports.inputs is None:
                raise ParameterError(
                    "reports: expected reports with their steps and inputs (Sensor(..., with_inputs=True))"
                )
            self._merge(k, reports)
        age_steps = k - self.step
        buffer = model.buffer(age_steps * model.dt, self.inputs[:, 0], self.inputs[:, 1], self.inputs[:, 2])
        keep = age_steps <= model.coast_steps
        if model.bounded:
            keep &= buffer < model.max_buffer_m
        world = self.worlds.world
        dropped = np.zeros(len(self.worlds), dtype=np.int64)
        lost = np.zeros(len(self.worlds), dtype=np.int64)
        if not keep.all():
            gone = self.keys[~keep]
            observer, target = gone // self.count, gone % self.count
            distance = np.linalg.norm(positions(states)[observer] - positions(states)[target], axis=1)
            dropped = np.bincount(world[observer], minlength=len(self.worlds))
            lost = np.bincount(world[observer[distance < model.lost_close_m]], minlength=len(self.worlds))
            self.keys, self.report, self.step = self.keys[keep], self.report[keep], self.step[keep]
            self.inputs, age_steps = self.inputs[keep], age_steps[keep]
        observer, target = self.keys // self.count, self.keys % self.count
        age = age_steps * model.dt
        if model.bounded and model.barrier is not None:
            predicted, buffer, rate, effective = self._worst_heading(age, states, observer, target)
        else:
            predicted = predict(self.report, self.inputs, age)
            buffer, rate = model.bound(age, self.inputs[:, 0], self.inputs[:, 1], self.inputs[:, 2])
            effective = buffer
        rate = np.where(age_steps == 0, 0.0, rate)
        self.last = TrackStep(
            np.bincount(world[observer], minlength=len(self.worlds)),
            np.bincount(world[observer], weights=effective, minlength=len(self.worlds)),
            dropped,
            lost,
            float(model.lost_close_m),
        )
        if not model.bounded:
            return Observations(observer, target, predicted, self.step.copy(), self.inputs.copy())
        return Observations(observer, target, predicted, self.step.copy(), self.inputs.copy(), buffer, rate)

    def _worst_heading(self, age, states, observer, target):
        """The barrier's own bound (docs/robustness.md, "The barrier's own bound"): each track
        flown straight and level at the middle speed from its report, the barrier evaluated at
        :data:`HEADING_SAMPLES` headings across the reachable interval ``theta_r +- e_th`` and the
        lowest handed to the filter, with the position's reach and the slack between samples as
        the buffer. Returns the states, the buffer, its rate and the effective buffer (the
        buffer plus how far the worst heading lowers ``h`` below the report's heading)."""
        model = self.model
        barrier = model.barrier
        assert barrier is not None
        inner = barrier.barrier if isinstance(barrier, SensorCompatible) else barrier
        limits = model.limits
        position, _, heading, _ = model.reach(age)
        _, position_rate, _, heading_rate = model.reach(age + model.dt)  # the rates over the coming step
        radius = abs(model.radius)
        slack = 2.0 * radius * heading / (HEADING_SAMPLES - 1)
        middle = 0.5 * (limits.v_min + limits.v_max)
        centre = predict(self.report, np.column_stack([np.full(len(age), middle), np.zeros((len(age), 2))]), age)
        count, samples = len(age), HEADING_SAMPLES
        fraction = np.linspace(-1.0, 1.0, samples)
        pieces = np.repeat(centre[:, None, :], samples, axis=1)
        pieces[..., 2] = self.report[:, 2, None] + fraction * heading[:, None]
        own = np.repeat(states[observer][:, None, :], samples, axis=1)
        first = (observer < target)[:, None, None]
        x1, x2 = np.where(first, own, pieces), np.where(first, pieces, own)
        low, high = np.minimum(observer, target), np.maximum(observer, target)
        pair_barrier = inner.for_pairs(np.repeat(low, samples), np.repeat(high, samples))
        h, grad = pair_barrier.value_and_grad_unchecked(x1.reshape(-1, 4), x2.reshape(-1, 4))
        h, grad = h.reshape(count, samples), grad.reshape(count, samples, 8)
        worst = np.argmin(h, axis=1)
        rows = np.arange(count)
        chosen = pieces[rows, worst]
        # How fast the lowest sample can fall as the interval widens: d h / d theta of the target
        # (index 6 or 2, whichever side it is on) times its heading's drift |s_k| e_th', over
        # the samples that can be the lowest within a step (each moves h by at most
        # 2 r e_th' dt), so a change of the lowest one is covered too.
        slope = np.where((observer < target)[:, None], grad[..., 6], grad[..., 2])
        near = h <= h[rows, worst][:, None] + 4.0 * radius * heading_rate[:, None] * model.dt
        drift = np.max(np.where(near, np.abs(slope) * np.abs(fraction), 0.0), axis=1) * heading_rate
        rate = position_rate + 2.0 * radius * heading_rate / (HEADING_SAMPLES - 1) + drift
        buffer = position + slack
        effective = buffer + h[:, samples // 2] - h[rows, worst]
        return chosen, buffer, rate, effective

    def _merge(self, k: int, reports: Observations) -> None:
        """Take every report newer than its track's; start the tracks of new targets (from a
        report that is not already too old to keep: a held report does not bring back a track
        dropped after it)."""
        model = self.model
        limits = model.limits
        key = reports.observer * self.count + reports.target
        step = np.asarray(reports.report_step, dtype=np.int64)
        inputs = np.array(reports.inputs, dtype=float)
        unknown = np.isnan(inputs[:, 0])  # no velocity yet (the first step): the box's middle
        inputs[unknown] = [0.5 * (limits.v_min + limits.v_max), 0.0, 0.0]
        where = np.searchsorted(self.keys, key)
        slot = np.minimum(where, max(len(self.keys) - 1, 0))
        known = (where < len(self.keys)) & (self.keys[slot] == key) if len(self.keys) else np.zeros(len(key), bool)
        newer = known & (step > (self.step[slot] if len(self.keys) else 0))
        turn = inputs[:, 1]
        estimate = np.isnan(turn)
        if estimate.any():  # no intent: the heading change since the previous report
            turn = turn.copy()
            turn[estimate] = 0.0
            previous = estimate & newer
            if previous.any():
                index = slot[previous]
                elapsed = (step[previous] - self.step[index]) * model.dt
                change = np.angle(np.exp(1j * (reports.states[previous, 2] - self.report[index, 2])))
                turn[previous] = np.clip(change / elapsed, -limits.omega_max, limits.omega_max)
            inputs[:, 1] = turn
        if newer.any():
            index = slot[newer]
            self.report[index] = reports.states[newer]
            self.step[index] = step[newer]
            self.inputs[index] = inputs[newer]
        fresh = ~known & (k - step <= model.coast_steps)
        if model.bounded and fresh.any():
            fresh &= model.buffer((k - step) * model.dt, inputs[:, 0], inputs[:, 1], inputs[:, 2]) < model.max_buffer_m
        if fresh.any():
            keys = np.concatenate([self.keys, key[fresh]])
            order = np.argsort(keys, kind="stable")
            self.keys = keys[order]
            self.report = np.concatenate([self.report, reports.states[fresh]])[order]
            self.step = np.concatenate([self.step, step[fresh]])[order]
            self.inputs = np.concatenate([self.inputs, inputs[fresh]])[order]
