r"""The fixed-wing kinematic model of the paper (eq. 1).

Vehicle state ``x = [px, py, theta, pz]`` (metres, metres, radians, metres) and input
``u = [v, omega, zeta]`` (m/s, rad/s, m/s):

.. math::  \dot x = [v \cos\theta,\; v \sin\theta,\; \omega,\; \zeta]

with ``v in [v_min, v_max]``, ``|omega| <= omega_max``, ``|zeta| <= zeta_max``. The system has
no drift (``f = 0``). :func:`step` integrates it exactly under a zero-order hold: a constant
input over ``dt`` traces a circular arc (a straight segment when ``omega = 0``).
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
        Airspeed bounds, m/s, ``0 < v_min < v_max``.
    omega_max : float
        Turn-rate bound, rad/s, ``> 0``.
    zeta_max : float
        Climb-rate bound, m/s, ``> 0``.
    """

    v_min: float = 15.0
    v_max: float = 25.0
    omega_max: float = math.radians(13.0)
    zeta_max: float = 3.9

    def __post_init__(self) -> None:
        for name in ("v_min", "v_max", "omega_max", "zeta_max"):
            object.__setattr__(self, name, _validate.positive(name, getattr(self, name)))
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
    states : ndarray, shape (..., 4)
        ``[px, py, theta, pz]``.
    inputs : ndarray, shape (..., 3)
        ``[v, omega, zeta]``, held over the step.
    dt : float
        Step length, s, ``> 0``.

    Returns
    -------
    ndarray, shape (..., 4)
        The states after ``dt``. Headings are not wrapped (use sin/cos downstream).
    """
    states = np.asarray(states, dtype=float)
    inputs = np.asarray(inputs, dtype=float)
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
