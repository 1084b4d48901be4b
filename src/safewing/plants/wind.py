r"""Wind: a uniform air mass and the Dryden gusts of MIL-F-8785C / MIL-HDBK-1797 on top of it.

The air mass moves at the uniform velocity ``W`` (:func:`wind_velocity`: the scenario's
``wind.speed_mps`` blowing *from* ``wind.from_deg``, degrees clockwise from north, the
meteorological convention). An aircraft's state ``[px, py, theta, pz]`` holds its ground
position and its *air* heading (the direction of its velocity relative to the air); its ground
velocity is ``v [cos theta, sin theta, 0] + W + g_i`` with ``g_i`` its gust.

**Gusts** (:class:`DrydenGusts`): the Dryden spectra of MIL-F-8785C in their low-altitude form
(the height above ground ``h`` between 10 and 1000 ft), with ``T = L / V`` for the aircraft's
airspeed ``V``::

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2     (w too, with L_w)

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2          (h, L in feet)

``W20``, the wind 20 ft above ground, sets the intensity: 15 kt light, 30 kt moderate, 45 kt
severe (MIL-HDBK-1797's low-altitude intensities). ``u`` is along the aircraft's air heading,
``v`` to its left, ``w`` up. Each component is a linear filter of white noise; it is
discretised exactly for the simulator's step (the first-order ``u`` as a Gauss-Markov process
``u_{k+1} = e^{-dt/T} u_k + sigma_u sqrt(1 - e^{-2 dt/T}) n_k``; the second-order ``v``, ``w``
by ``x_{k+1} = Phi x_k + chol(P - Phi P Phi^T) n_k``, ``P`` the stationary covariance, so the
sampled process has exactly the spectrum's variance and autocorrelation
``R_v(tau) = sigma_v^2 e^{-tau/T} (1 - tau / (2 T))``) and started from its stationary
distribution. Every aircraft has its own independent gusts (a conservative choice for
separation: aircraft close together meet correlated gusts in a frozen field), drawn from
``numpy.random.default_rng([seed, WIND_STREAM])``: the same seed gives the same gusts, and
no other random stream of a run (sensor, generators) is touched.

This module is physics and imports nothing of the simulator (:class:`safewing.sim.step.WindStepper`
flies it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = [
    "TURBULENCE",
    "TURBULENCE_W20_MPS",
    "WIND_STREAM",
    "DrydenGusts",
    "Wind",
    "dryden_intensity",
    "gust_bound",
    "wind_velocity",
]

_FT = 0.3048
_KT = 1852.0 / 3600.0
#: ``wind.turbulence``: the intensities the scenario may ask for.
TURBULENCE = ("none", "light", "moderate", "severe")
#: The wind 20 ft above ground of each intensity, m/s (15, 30, 45 kt; MIL-HDBK-1797 low altitude).
TURBULENCE_W20_MPS = {"none": 0.0, "light": 15.0 * _KT, "moderate": 30.0 * _KT, "severe": 45.0 * _KT}
#: The second entry of the gusts' seed (``default_rng([seed, WIND_STREAM])``): b"WIND".
WIND_STREAM = 0x57494E44
#: The heights the low-altitude form holds for, m (10 and 1000 ft).
HEIGHT_RANGE_M = (10.0 * _FT, 1000.0 * _FT)


def wind_velocity(speed_mps: float, from_rad: float) -> np.ndarray:
    """The air mass's velocity ``[east, north, up]``, m/s, for a wind of ``speed_mps`` blowing
    from ``from_rad`` (clockwise from north: from 0 is a north wind, blowing towards the south).

    >>> [round(float(c), 12) for c in wind_velocity(8.0, math.radians(270.0))]  # a west wind
    [8.0, 0.0, 0.0]
    """
    return np.array([-speed_mps * math.sin(from_rad), -speed_mps * math.cos(from_rad), 0.0])


@dataclass(frozen=True, eq=False)
class Wind:
    """The wind a run flies in (what :func:`safewing.scenarios.build.plan` puts in a plan).

    Attributes
    ----------
    velocity : ndarray (3,)
        The air mass's velocity ``[east, north, up]``, m/s (:func:`wind_velocity`).
    turbulence : {"none", "light", "moderate", "severe"}
    height_m : float
        Height above ground of the Dryden intensities, m.
    """

    velocity: np.ndarray
    turbulence: str = "none"
    height_m: float = 100.0

    @property
    def gusty(self) -> bool:
        """Whether there are gusts on top of the mean wind."""
        return self.turbulence != "none"


def dryden_intensity(turbulence: str, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``(sigma, L)``: the standard deviations (m/s) and scale lengths (m) of ``[u, v, w]``.

    Parameters
    ----------
    turbulence : {"none", "light", "moderate", "severe"}
    height_m : float
        Height above ground, m, within ``HEIGHT_RANGE_M`` (the low-altitude form).
    """
    if turbulence not in TURBULENCE:
        raise ParameterError(f"turbulence: expected one of {', '.join(TURBULENCE)}, got {turbulence!r}")
    low, high = HEIGHT_RANGE_M
    if not low <= height_m <= high:
        raise ParameterError(f"height_m: expected a height in [{low:g}, {high:g}] m, got {height_m!r}")
    h_ft = height_m / _FT
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * TURBULENCE_W20_MPS[turbulence]
    sigma_uv = sigma_w / base**0.4
    scale_uv = h_ft / base**1.2 * _FT
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([scale_uv, scale_uv, height_m])


def gust_bound(turbulence: str, height_m: float, sigmas: float) -> float:
    """The bound ``k sqrt(sigma_u^2 + sigma_v^2 + sigma_w^2)`` on one aircraft's gust speed, m/s,
    at ``k = sigmas`` standard deviations per axis (docs/robustness.md)."""
    sigma, _ = dryden_intensity(turbulence, height_m)
    return float(sigmas * math.sqrt(float(np.sum(sigma**2))))


def _second_order(time_constant: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, chol(Q), chol(P), C)`` of ``(1 + sqrt(3) T s) / (1 + T s)^2`` driven by unit white
    noise, with ``C`` scaled to an output of unit variance."""
    t = time_constant
    a = np.array([[0.0, 1.0], [-1.0 / t**2, -2.0 / t]])
    c = np.array([1.0 / t**2, math.sqrt(3.0) / t])
    # The stationary covariance: A P + P A^T + B B^T = 0 with B = [0, 1]^T.
    eye = np.eye(2)
    lyapunov = np.kron(a, eye) + np.kron(eye, a)
    p = np.linalg.solve(lyapunov, -np.array([0.0, 0.0, 0.0, 1.0])).reshape(2, 2)
    p = 0.5 * (p + p.T)
    # A has the double eigenvalue -1/T, so (A + I/T)^2 = 0 and e^{A dt} = e^{-dt/T} (I + (A + I/T) dt).
    phi = math.exp(-dt / t) * (eye + (a + eye / t) * dt)
    q = p - phi @ p @ phi.T
    q = 0.5 * (q + q.T)
    scale = math.sqrt(float(c @ p @ c))
    return phi, _cholesky(q), _cholesky(p), c / scale


def _cholesky(matrix: np.ndarray) -> np.ndarray:
    """The lower Cholesky factor of a 2x2 covariance (semi-definite allowed)."""
    a = max(float(matrix[0, 0]), 0.0)
    l00 = math.sqrt(a)
    l10 = float(matrix[1, 0]) / l00 if l00 > 0.0 else 0.0
    l11 = math.sqrt(max(float(matrix[1, 1]) - l10 * l10, 0.0))
    return np.array([[l00, 0.0], [l10, l11]])


class DrydenGusts:
    """Independent Dryden gusts for each aircraft of W worlds (see the module docstring).

    Parameters
    ----------
    turbulence : {"light", "moderate", "severe"}
    height_m : float
        Height above ground of the intensities and scale lengths, m.
    speeds : ndarray (N,)
        Each aircraft's airspeed ``V`` in the spectra, m/s (> 0).
    dt : float
        The step, s (gusts are held over it).
    seeds : sequence of int
        One per world.
    counts : sequence of int
        Aircraft per world (sum N); world ``w`` draws its aircraft's gusts from its own seed,
        so a world's gusts are the same alone or packed with others.
    """

    def __init__(self, turbulence: str, height_m: float, speeds, dt: float, seeds, counts):
        sigma, scale = dryden_intensity(turbulence, height_m)
        self.sigma = sigma
        speeds = np.asarray(speeds, dtype=float)
        if np.any(~np.isfinite(speeds) | (speeds <= 0.0)):
            raise ParameterError(f"speeds: expected airspeeds > 0 m/s, got {speeds!r}")
        counts = [int(c) for c in counts]
        if sum(counts) != len(speeds) or len(counts) != len(seeds):
            raise ParameterError(f"counts: expected one count per seed summing to {len(speeds)}, got {counts!r}")
        self.counts = counts
        self.rngs = [np.random.default_rng([int(seed), WIND_STREAM]) for seed in seeds]
        count = len(speeds)
        # u: first order, per aircraft.
        t_u = scale[0] / speeds
        self.a_u = np.exp(-dt / t_u)
        self.b_u = sigma[0] * np.sqrt(1.0 - self.a_u**2)
        # v, w: second order, per aircraft (2x2 matrices), output scaled to sigma.
        self.phi = np.empty((2, count, 2, 2))
        self.q = np.empty((2, count, 2, 2))
        self.c = np.empty((2, count, 2))
        start = np.empty((2, count, 2, 2))
        for axis, (s, length) in enumerate(((sigma[1], scale[1]), (sigma[2], scale[2]))):
            for i, v in enumerate(speeds):
                phi, q, p, c = _second_order(length / v, dt)
                self.phi[axis, i], self.q[axis, i], start[axis, i], self.c[axis, i] = phi, q, p, c * s
        noise = self._normals()
        self.u = sigma[0] * noise[:, 0]
        self.x = np.einsum("aijk,aik->aij", start, np.stack([noise[:, 1:3], noise[:, 3:5]]))

    def _normals(self) -> np.ndarray:
        """Five standard normals per aircraft, (N, 5), each world's from its own generator."""
        return np.concatenate([rng.standard_normal((n, 5)) for rng, n in zip(self.rngs, self.counts, strict=True)])

    def components(self) -> np.ndarray:
        """The current gusts ``[u, v, w]`` in each aircraft's axes, m/s, (N, 3)."""
        return np.column_stack([self.u, np.einsum("aij,aij->ai", self.c, self.x).T])

    def velocity(self, theta: np.ndarray) -> np.ndarray:
        """The current gusts in the ground frame ``[east, north, up]``, m/s, (N, 3), for the air
        headings ``theta`` (rad): ``u`` along the heading, ``v`` to its left."""
        g = self.components()
        c, s = np.cos(theta), np.sin(theta)
        return np.column_stack([g[:, 0] * c - g[:, 1] * s, g[:, 0] * s + g[:, 1] * c, g[:, 2]])

    def advance(self) -> None:
        """The gusts of the next step."""
        noise = self._normals()
        self.u = self.a_u * self.u + self.b_u * noise[:, 0]
        drive = np.stack([noise[:, 1:3], noise[:, 3:5]])
        self.x = np.einsum("aijk,aik->aij", self.phi, self.x) + np.einsum("aijk,aik->aij", self.q, drive)
