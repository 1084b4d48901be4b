r"""The autopilot between safewing's safe command and a JSBSim aircraft's controls.

The safety filter commands ``u = [v, omega, zeta]`` (airspeed m/s, turn rate rad/s positive to
the left, climb rate m/s) at the filter rate; :class:`Autopilot` turns it into the normalised
JSBSim controls (``fcs/aileron-cmd-norm`` positive rolls right, ``fcs/elevator-cmd-norm``
positive pitches down, ``fcs/rudder-cmd-norm`` positive yaws left, ``fcs/throttle-cmd-norm``
in [0, 1]; the conventions of JSBSim's aircraft) at the plant rate, for every aircraft at once
(arrays (N,)). The loops, with ``g = 9.80665`` m/s^2 and the gains of :class:`AutopilotGains`:

* **turn rate -> bank -> aileron** (coordinated turn): ``phi_c = -atan(V (omega + k_wi I_w) / g)``
  clipped to the bank limit ``min(bank_max, acos(1 / n_max))``, ``I_w`` the integral of the
  turn-rate error; ``aileron = k_phi (phi_c - phi) - k_p p``;
* **sideslip and yaw damping -> rudder**: ``rudder = -k_beta beta + k_r (r - r_turn)``,
  ``r_turn = psi_dot cos(phi) cos(theta)`` the yaw rate of the steady turn;
* **climb rate -> flight path -> elevator** (pitch damping): ``gamma_c = asin(zeta / V)``
  (within +-0.35 rad), ``theta_c = gamma_c + alpha_trim(V) + k_gi I_g + k_n (1 / cos(phi) - 1)``,
  ``I_g`` the integral of the flight-path error; ``elevator = e_trim(V) - k_theta (theta_c - theta)
  + k_q (q - q_turn)``, ``q_turn = psi_dot sin(phi) cos(theta)``;
* **airspeed -> throttle**: ``throttle = t_trim(v) + k_v (v - V) + k_vi I_v`` within [0, 1]
  (the integrators stop while their output is saturated: no wind-up).

The trim values ``alpha_trim``, ``e_trim``, ``t_trim`` are the :class:`TrimTable` the package
makes by trimming the aircraft in JSBSim at the speeds of the envelope
(:func:`safewing.plants.jsbsim.trim_table`). The default gains are tuned on the package's UAV
(``safewing_uav``): tests/plants/test_jsbsim.py checks its step responses (a turn-rate
step reaches 63 % within 1.0 s, an airspeed step of 3 m/s within 3 s and a climb-rate step
within 1.5 s, none diverging). Another aircraft may need other gains (:class:`AutopilotGains`).

The same loops, operation for operation, are JSBSim flight controls in
``plants/aircraft/safewing_uav/Systems/safewing_autopilot.xml``: an aircraft that attaches that
system flies them in C++ in every plant step (the inputs per filter step), any other aircraft
flies :class:`Autopilot` (:class:`safewing.plants.jsbsim.Fleet` picks; the two agree within
the plant step between what they read, tests/plants/test_jsbsim.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .. import _validate
from ..errors import ParameterError

__all__ = ["GRAVITY", "Autopilot", "AutopilotGains", "Measured", "TrimTable"]

#: Standard gravity, m/s^2.
GRAVITY = 9.80665
_GAMMA_MAX = 0.35


@dataclass(frozen=True)
class AutopilotGains:
    """The gains of :class:`Autopilot` (normalised control per rad, rad/s, m/s; see the module).

    Attributes
    ----------
    bank, roll_rate : float
        ``k_phi`` (per rad of bank error), ``k_p`` (per rad/s of roll rate).
    turn_integral : float
        ``k_wi``, 1/s: the turn-rate error integral's weight in the commanded turn rate.
    sideslip, yaw_rate : float
        ``k_beta`` (per rad of sideslip), ``k_r`` (per rad/s of excess yaw rate).
    pitch, pitch_rate : float
        ``k_theta`` (per rad of pitch error), ``k_q`` (per rad/s of pitch rate).
    path_integral : float
        ``k_gi``, 1/s: the flight-path error integral's weight in the commanded pitch.
    turn_pitch : float
        ``k_n``, rad: the extra pitch per unit of extra load factor in a banked turn.
    speed, speed_integral : float
        ``k_v`` (throttle per m/s), ``k_vi`` (throttle per m of integrated speed error).
    """

    bank: float = 1.6
    roll_rate: float = 0.35
    turn_integral: float = 0.25
    sideslip: float = 1.0
    yaw_rate: float = 0.6
    pitch: float = 3.0
    pitch_rate: float = 0.5
    path_integral: float = 1.0
    turn_pitch: float = 0.12
    speed: float = 0.3
    speed_integral: float = 0.06

    def __post_init__(self) -> None:
        for spec in fields(self):
            _validate.nonnegative(spec.name, getattr(self, spec.name))


@dataclass(frozen=True)
class TrimTable:
    """Level, wings-level trim of one aircraft against airspeed (linear interpolation, held
    beyond the ends).

    Attributes
    ----------
    speeds : ndarray (K,)
        Airspeeds, m/s, increasing.
    alpha : ndarray (K,)
        Angle of attack (= pitch in level flight), rad.
    elevator, throttle : ndarray (K,)
        Normalised elevator (pitch trim included) and throttle commands.
    """

    speeds: np.ndarray
    alpha: np.ndarray
    elevator: np.ndarray
    throttle: np.ndarray

    def __post_init__(self) -> None:
        speeds = np.asarray(self.speeds, dtype=float)
        if speeds.ndim != 1 or len(speeds) < 1 or np.any(np.diff(speeds) <= 0):
            raise ParameterError(f"speeds: expected increasing airspeeds, got {self.speeds!r}")
        for name in ("alpha", "elevator", "throttle"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != speeds.shape or not np.all(np.isfinite(values)):
                raise ParameterError(f"{name}: expected {len(speeds)} finite values, got {getattr(self, name)!r}")
            object.__setattr__(self, name, values)
        object.__setattr__(self, "speeds", speeds)

    def at(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(alpha, elevator, throttle)`` at airspeeds (N,), m/s."""
        return (
            np.interp(speed, self.speeds, self.alpha),
            np.interp(speed, self.speeds, self.elevator),
            np.interp(speed, self.speeds, self.throttle),
        )


@dataclass
class Measured:
    """What the autopilot reads of N aircraft (arrays (N,), SI units and rad).

    ``airspeed`` m/s; ``phi``, ``theta`` (pitch), ``beta`` rad; ``p``, ``q``, ``r`` body rates
    rad/s; ``climb_rate`` m/s (up).
    """

    airspeed: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    beta: np.ndarray
    p: np.ndarray
    q: np.ndarray
    r: np.ndarray
    climb_rate: np.ndarray


class Autopilot:
    """The loops of the module docstring for N aircraft, with their integrators (the one
    stateful part; :meth:`controls` advances them by ``dt``).

    Parameters
    ----------
    trim : TrimTable
    bank_limit : float
        rad, in (0, pi/2).
    count : int
        N.
    gains : AutopilotGains, optional
    """

    def __init__(self, trim: TrimTable, bank_limit: float, count: int, gains: AutopilotGains | None = None):
        if not 0.0 < bank_limit < 0.5 * math.pi:
            raise ParameterError(f"bank_limit: expected a bank in (0, pi/2) rad, got {bank_limit!r}")
        self.trim, self.bank_limit = trim, float(bank_limit)
        self.gains = gains if gains is not None else AutopilotGains()
        self.turn_error = np.zeros(count)
        self.path_error = np.zeros(count)
        self.speed_error = np.zeros(count)

    def controls(
        self, command: np.ndarray, measured: Measured, dt: float, ids: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """The normalised controls for commands ``[v, omega, zeta]`` (M, 3) held over ``dt`` s
        (``ids``: the M aircraft measured, default all N).

        Returns
        -------
        dict
            ``"aileron"``, ``"elevator"``, ``"rudder"`` in [-1, 1] and ``"throttle"`` in [0, 1],
            arrays (N,).
        """
        k, m = self.gains, measured
        sel = slice(None) if ids is None else np.asarray(ids)
        speed_cmd, turn_cmd, climb_cmd = command[:, 0], command[:, 1], command[:, 2]
        airspeed = np.maximum(m.airspeed, 1.0)
        cos_phi, cos_theta = np.cos(m.phi), np.cos(m.theta)
        # psi_dot (clockwise) from the body rates; safewing's turn rate is its opposite
        psi_dot = (m.q * np.sin(m.phi) + m.r * cos_phi) / np.maximum(cos_theta, 0.1)
        # turn rate -> bank -> aileron
        demand = turn_cmd + k.turn_integral * self.turn_error[sel]
        bank_cmd = np.clip(-np.arctan(airspeed * demand / GRAVITY), -self.bank_limit, self.bank_limit)
        saturated = np.abs(bank_cmd) >= self.bank_limit
        self.turn_error[sel] += np.where(saturated, 0.0, (turn_cmd + psi_dot) * dt)
        aileron = k.bank * (bank_cmd - m.phi) - k.roll_rate * m.p
        # sideslip and yaw damping -> rudder
        rudder = -k.sideslip * m.beta + k.yaw_rate * (m.r - psi_dot * cos_phi * cos_theta)
        # climb rate -> flight path -> elevator
        alpha_trim, elevator_trim, throttle_trim = self.trim.at(speed_cmd)
        path_cmd = np.arcsin(np.clip(climb_cmd / airspeed, -_GAMMA_MAX, _GAMMA_MAX))
        path = np.arcsin(np.clip(m.climb_rate / airspeed, -1.0, 1.0))
        self.path_error[sel] += (path_cmd - path) * dt
        extra_load = 1.0 / np.maximum(cos_phi, 0.2) - 1.0
        pitch_cmd = path_cmd + alpha_trim + k.path_integral * self.path_error[sel] + k.turn_pitch * extra_load
        pitch_rate_turn = psi_dot * np.sin(m.phi) * cos_theta
        elevator = elevator_trim - k.pitch * (pitch_cmd - m.theta) + k.pitch_rate * (m.q - pitch_rate_turn)
        # airspeed -> throttle
        raw = throttle_trim + k.speed * (speed_cmd - airspeed) + k.speed_integral * self.speed_error[sel]
        throttle = np.clip(raw, 0.0, 1.0)
        self.speed_error[sel] += np.where(raw != throttle, 0.0, (speed_cmd - airspeed) * dt)
        return {
            "aileron": np.clip(aileron, -1.0, 1.0),
            "elevator": np.clip(elevator, -1.0, 1.0),
            "rudder": np.clip(rudder, -1.0, 1.0),
            "throttle": throttle,
        }
