r"""The fixed-wing kinematic model of the paper (eq. 1).

Vehicle state ``x = [px, py, theta, pz]`` (metres, metres, radians, metres) and input
``u = [v, omega, zeta]`` (m/s, rad/s, m/s):

.. math::  \dot x = [v \cos\theta,\; v \sin\theta,\; \omega,\; \zeta]

with ``v in [v_min, v_max]``, ``|omega| <= omega_max``, ``|zeta| <= zeta_max``. The system has
no drift (``f = 0``). :func:`step` integrates it exactly under a zero-order hold: a constant
input over ``dt`` traces a circular arc (a straight segment when ``omega = 0``). It checks its
arguments (shapes, finite values, ``dt > 0``); :func:`step_unchecked` is the same arithmetic
without the checks, for a loop that has validated its arrays once (the simulator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate
from .errors import ParameterError

#: Index of each component in a vehicle state ``[px, py, theta, pz]``.
PX, PY, THETA, PZ = 0, 1, 2, 3
#: Index of each component in an input ``[v, omega, zeta]``.
V, OMEGA, ZETA = 0, 1, 2
STATE_SIZE = 4
INPUT_SIZE = 3


@dataclass(frozen=True)
class FixedWingLimits:
    """Actuator limits of a fixed-wing aircraft.

    Parameters
    ----------
    v_min, v_max : float
        Airspeed bounds, m/s, ``0 <= v_min < v_max <= 1e4``. ``v_min = 0`` (a vehicle that can
        stop: a ground robot, a single integrator) is a valid box; the turn barrier refuses it
        at the scenario level because its evading circle models an aircraft that cannot stop.
    omega_max : float
        Turn-rate bound, rad/s, in ``(0, 1e3]``.
    zeta_max : float
        Climb-rate bound, m/s, in ``(0, 1e4]``.
    autopilot_lag_s : float
        Time constant of the autopilot between a command and the aircraft, s, in ``[0, 1e3]``;
        0 (the paper's model) flies every command at once (:class:`~safewing.dynamics.FirstOrderLag` otherwise).

    The upper bounds (:data:`safewing._validate.SPEED_MAX`, ``TURN_RATE_MAX``) only refuse
    absurd values such as ``1e308`` that would overflow derived quantities.
    """

    v_min: float = 15.0
    v_max: float = 25.0
    omega_max: float = math.radians(13.0)
    zeta_max: float = 3.9
    autopilot_lag_s: float = 0.0

    def __post_init__(self) -> None:
        checks = (
            ("v_min", _validate.nonnegative, _validate.SPEED_MAX, "m/s"),
            ("v_max", _validate.positive, _validate.SPEED_MAX, "m/s"),
            ("omega_max", _validate.positive, _validate.TURN_RATE_MAX, "rad/s"),
            ("zeta_max", _validate.positive, _validate.SPEED_MAX, "m/s"),
            ("autopilot_lag_s", _validate.nonnegative, 1e3, "s"),
        )
        for name, check, high, unit in checks:
            value = _validate.at_most(name, check(name, getattr(self, name)), high, unit)
            object.__setattr__(self, name, value)
        if self.v_min >= self.v_max:
            raise ParameterError(f"v_min: expected a value below v_max = {self.v_max!r}, got {self.v_min!r}")

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the input box ``[v_min, -omega_max, -zeta_max]``, shape (3,)."""
        return np.array([self.v_min, -self.omega_max, -self.zeta_max])

    @property
    def upper(self) -> np.ndarray:
        """Upper corner of the input box ``[v_max, omega_max, zeta_max]``, shape (3,)."""
        return np.array([self.v_max, self.omega_max, self.zeta_max])

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Clip inputs of shape (..., 3) into the box."""
        return np.clip(u, self.lower, self.upper)

    def contains(self, u: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Whether each input of shape (..., 3) lies in the box (to ``tol``); shape (...)."""
        u = np.asarray(u, dtype=float)
        return np.all((u >= self.lower - tol) & (u <= self.upper + tol), axis=-1)


def state_derivative(states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Right-hand side of eq. 1, ``(..., 4)`` from states ``(..., 4)`` and inputs ``(..., 3)``.

    Parameters
    ----------
    states : ndarray (..., 4)
        ``[px, py, theta, pz]``, m, m, rad, m.
    inputs : ndarray (..., 3)
        ``[v, omega, zeta]``, m/s, rad/s, m/s.
    """
    theta = states[..., THETA]
    v = inputs[..., V]
    return np.stack([v * np.cos(theta), v * np.sin(theta), inputs[..., OMEGA], inputs[..., ZETA]], axis=-1)


def step(states: np.ndarray, inputs: np.ndarray, dt: float) -> np.ndarray:
    """Integrate eq. 1 exactly over ``dt`` with the inputs held constant.

    Parameters
    ----------
    states : array_like, shape (..., 4)
        ``[px, py, theta, pz]`` (m, m, rad, m), finite.
    inputs : array_like, shape (..., 3)
        ``[v, omega, zeta]`` (m/s, rad/s, m/s), finite, held over the step; the leading axes
        broadcast against those of ``states``.
    dt : float or array_like
        Step length, s, finite and ``> 0``; an array of them broadcasts against the leading axes
        (one step length per state, as the reference barrier's sampling uses it).

    Returns
    -------
    ndarray, shape (..., 4)
        The states after ``dt``. Headings are not wrapped (use sin/cos downstream).

    Raises
    ------
    ParameterError
        A wrong shape, NaN or infinity in ``states`` or ``inputs`` (the message gives the first
        index), leading axes that do not broadcast, or a bad ``dt``.
    """
    states = _validate.state_array("states", states, STATE_SIZE)
    inputs = _validate.state_array("inputs", inputs, INPUT_SIZE)
    try:
        np.broadcast_shapes(states.shape[:-1], inputs.shape[:-1])
    except ValueError:
        raise ParameterError(
            f"states, inputs: expected leading axes that broadcast, got shapes {states.shape} and {inputs.shape}"
        ) from None
    if np.ndim(dt) == 0:
        return step_unchecked(states, inputs, _validate.positive("dt", dt))
    lengths = _validate.state_array("dt", np.asarray(dt, dtype=float)[..., None], 1)[..., 0]
    if np.any(lengths <= 0.0):
        raise ParameterError(f"dt: expected step lengths > 0 s, got {float(lengths.min())!r}")
    try:
        np.broadcast_shapes(states.shape[:-1], inputs.shape[:-1], lengths.shape)
    except ValueError:
        raise ParameterError(
            f"dt: expected a shape that broadcasts against the states' leading axes {states.shape[:-1]}, "
            f"got {lengths.shape}"
        ) from None
    return step_unchecked(states, inputs, lengths)


def step_unchecked(states: np.ndarray, inputs: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
    """:func:`step` without argument checks: the simulator's fast path.

    The caller guarantees float arrays of shapes ``(..., 4)`` and ``(..., 3)`` whose leading axes
    broadcast, and a finite ``dt > 0``; NaN and infinity pass straight through. Use
    :func:`step` for anything that has not been validated.

    Parameters
    ----------
    states : ndarray (..., 4)
    inputs : ndarray (..., 3)
    dt : float or ndarray
        Step, s (an array broadcasts against the states' leading axes).
    """
    theta = states[..., THETA]
    v = inputs[..., V]
    omega = inputs[..., OMEGA]
    turn = omega * dt
    # Arc of a constant-rate turn: the displacement is v*dt*[cos, sin](theta + turn/2) * sinc(turn/2),
    # which is exact for every omega and reduces to the straight segment when omega = 0.
    chord = v * dt * np.sinc(turn / (2.0 * np.pi))
    mid = theta + 0.5 * turn
    out = np.empty(np.broadcast_shapes(states.shape, inputs.shape[:-1] + (4,)))
    out[..., PX] = states[..., PX] + chord * np.cos(mid)
    out[..., PY] = states[..., PY] + chord * np.sin(mid)
    out[..., THETA] = theta + turn
    out[..., PZ] = states[..., PZ] + inputs[..., ZETA] * dt
    return out


class FirstOrderLag:
    """An autopilot that tracks the commanded inputs through a first-order response.

    ``d u_actual / dt = (u_command - u_actual) / tau`` per input, integrated exactly over a step
    with the command held: ``u_actual += (u_command - u_actual) (1 - exp(-dt / tau))``. The
    aircraft flies ``u_actual``; the safety filter, which assumes its commands act at once, does
    not know (docs/robustness.md: the margin that covers it).

    Parameters
    ----------
    tau : float
        Time constant, s (> 0).
    initial : ndarray (N, 3)
        The inputs being flown at the start.
    """

    def __init__(self, tau: float, initial: np.ndarray):
        self.tau = _validate.positive("autopilot_lag_s", tau)
        self.actual = np.array(initial, dtype=float)

    def __call__(self, command: np.ndarray, dt: float) -> np.ndarray:
        """The inputs flown over the next step of ``dt`` when ``command`` is given."""
        self.actual += (command - self.actual) * (1.0 - np.exp(-dt / self.tau))
        return self.actual.copy()


class ChannelLag:
    """An autopilot with a first-order lag per input channel, an asymmetric speed lag and a dead time.

    Each channel ``c`` of ``[v, omega, zeta]`` follows ``d u_c / dt = (command_c - u_c) / tau_c``,
    integrated exactly over a step as :class:`FirstOrderLag` does; the speed's ``tau`` is
    ``speed_up_s`` when the command is above the actual speed and ``slow_down_s`` otherwise; a lag
    of 0 flies that channel's command at once. With ``dead_time_s > 0`` the lag sees each command
    ``round(dead_time_s / dt)`` steps late (the initial inputs before that).

    Parameters
    ----------
    lags : safewing.barriers.lag.ChannelLags
        The lag of each channel and the dead time, s.
    initial : ndarray (N, 3)
        The inputs being flown at the start.
    """

    def __init__(self, lags, initial: np.ndarray):
        self.lags = lags
        self.actual = np.array(initial, dtype=float)
        self._queue: list[np.ndarray] = []

    def __call__(self, command: np.ndarray, dt: float) -> np.ndarray:
        """The inputs flown over the next step of ``dt`` when ``command`` is given."""
        lags = self.lags
        delay = int(round(lags.dead_time_s / dt))
        if delay > 0:
            self._queue.append(np.array(command, dtype=float))
            command = self._queue.pop(0) if len(self._queue) > delay else self.actual.copy()
        error = command - self.actual
        up = error[:, V] > 0.0
        tau_v = np.where(up, lags.speed_up_s, lags.slow_down_s)
        for channel, tau in ((V, tau_v), (OMEGA, lags.turn_s), (ZETA, lags.climb_s)):
            tau = np.asarray(tau, dtype=float)
            gain = np.where(tau > 0.0, 1.0 - np.exp(-dt / np.where(tau > 0.0, tau, 1.0)), 1.0)
            self.actual[:, channel] += error[:, channel] * gain
        return self.actual.copy()
