r"""Nominal controllers: what each aircraft would fly if nothing else were around.

A controller is any callable ``controller(t, states, goals) -> u_hat`` with ``states`` (N, 4),
``goals`` (N, 3) and ``u_hat`` (N, 3). The output need not respect the actuator box: the safety
filter's QP clips it (as in the authors' code).

* :class:`PointController` — SCRIMMAGE's point controller used by the authors:
  ``d = k (goal - p)``, ``v = cos(theta) d_x + sin(theta) d_y``,
  ``omega = (-sin(theta) d_x + cos(theta) d_y) / l``, ``zeta = k (z_goal - z)``, unclipped.
* :class:`HeadingController` — fly at a cruise speed, turn toward the goal in proportion to
  the heading error (wrapped with atan2), climb toward the goal altitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from . import _validate


@runtime_checkable
class Controller(Protocol):
    """A nominal controller: ``controller(t, states, goals) -> u_hat``.

    ``t`` in s, ``states`` (N, 4) ``[px, py, theta, pz]``, ``goals`` (N, 3) m; returns ``u_hat``
    (N, 3) ``[v, omega, zeta]`` (m/s, rad/s, m/s), not necessarily inside the actuator box.
    """

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class PointController:
    """The authors' point controller (gain ``k``, 1/s; offset ``l``, m).

    Parameters
    ----------
    gain : float
        ``k``, 1/s (default 0.1, the authors').
    offset : float
        ``l``, the look-ahead point's distance ahead of the aircraft, m (default 1).
    """

    gain: float = 0.1
    offset: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("nominal.gain", self.gain))
        object.__setattr__(self, "offset", _validate.positive("nominal.offset", self.offset))

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        dx = self.gain * (goals[:, 0] - states[:, 0])
        dy = self.gain * (goals[:, 1] - states[:, 1])
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        return np.column_stack(
            [c * dx + s * dy, (-s * dx + c * dy) / self.offset, self.gain * (goals[:, 2] - states[:, 3])]
        )


@dataclass(frozen=True)
class HeadingController:
    """Cruise at ``speed`` (m/s); ``omega = gain * heading error``; ``zeta = gain * (z_goal - z)``.

    Parameters
    ----------
    gain : float
        Heading and altitude gain, 1/s (default 0.1).
    speed : float
        Cruise speed, m/s (default 20).
    """

    gain: float = 0.1
    speed: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("nominal.gain", self.gain))
        object.__setattr__(self, "speed", _validate.positive("nominal.speed", self.speed))

    def __call__(self, t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        bearing = np.arctan2(goals[:, 1] - states[:, 1], goals[:, 0] - states[:, 0])
        error = np.arctan2(np.sin(bearing - states[:, 2]), np.cos(bearing - states[:, 2]))
        return np.column_stack(
            [np.full(len(states), self.speed), self.gain * error, self.gain * (goals[:, 2] - states[:, 3])]
        )
