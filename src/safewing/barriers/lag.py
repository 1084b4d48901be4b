r"""``h_lag``: the turn barrier when the evading manoeuvre starts from the actual rate and speed.

With an autopilot between the command and the aircraft (a first-order lag per channel:
``d omega / dt = (u_omega - omega) / tau_w``, the speed ``(u_v - v) / tau_v`` with ``tau_v`` the
speed-up lag when ``u_v > v`` and the slow-down lag otherwise, the climb rate
``(u_zeta - zeta) / tau_z``) each aircraft's state is ``s = [px, py, theta, pz, v, omega, zeta]``:
the actual speed, turn rate and climb rate are states, the command is the decision. With the
evading command ``gamma = [v_e, omega_e, 0]`` held (the turn barrier's), the actual rate is
``omega(t) = omega_e + (omega_0 - omega_e) e^{-t/tau_w}``, the heading
``theta(t) = theta_0 + omega_e t + D (1 - e^{-t/tau_w})`` with ``D = (omega_0 - omega_e) tau_w``,
the speed ``v(t) = v_e + dv e^{-t/tau_v}`` (``dv = v_0 - v_e``), and in complex notation
(docs/math.md, "The barrier of a lagged aircraft")

.. math::

    p(t) = \tilde p(t) + T(t),\qquad \tilde p(t) = C - i r e^{i(\varphi + \omega_e t)},
    \quad \varphi = \theta_0 + D,\quad r = v_e / \omega_e

    T(t) = e^{i\varphi}\Big[\sum_{k\ge1} \frac{v_e (-iD)^k e^{\lambda_k t}}{k!\,\lambda_k}
        + \sum_{k\ge0} \frac{dv\,(-iD)^k e^{\mu_k t}}{k!\,\mu_k}\Big],
    \quad \lambda_k = i\omega_e - k/\tau_w,\ \mu_k = \lambda_k - 1/\tau_v

(``e^{-iDe^{-s/tau}}`` expanded as a power series and integrated term by term), and
``z(t) = z_0 + zeta_0 tau_z (1 - e^{-t/tau_z})``. The *virtual* aircraft
``x~ = [p~(0), phi, z_0 + zeta_0 tau_z]`` flies the paper's evading turn exactly, and
``|T(t)| + |zeta_0| tau_z e^{-t/tau_z} <= B(t)`` with

.. math::

    B = \sum_{k\ge1} \frac{v_e |D|^k}{k!\,|\lambda_k|} + |dv| \sum_{k\ge0} \frac{|D|^k}{k!\,|\mu_k|}
        + |\zeta_0| \tau_z,

each term decaying along the manoeuvre. So

.. math::  h_{lag}(s_1, s_2) = h_{turn}(\tilde x_1, \tilde x_2) - B_1 - B_2

is at most the smallest future separation minus D_s along the lagged manoeuvre (safe set inside
``{d >= D_s}``), and along it ``h_turn(x~)`` is constant (the asymptotic centre and phase do
not move) while ``B`` decays: the evading command never lets ``h_lag`` decrease. The absolute
values are smoothed (``|x| -> sqrt(x^2 + s^2)``, still an upper bound and still decaying), so
``h_lag`` is differentiable; the series are cut at :data:`TERMS` terms (remainder below 1e-10 m
for ``|D| <= 4``, which :class:`LagTurnBarrier` enforces through ``2 omega_max tau_w <= 4``).

A lag of 0 on a channel means that channel flies its command at once: that input is not a
state, the barrier does not depend on it and its row is the lag-free one (:func:`lag_rows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..errors import ParameterError
from .turn import TurnBarrier

#: Terms of the power series in ``D`` (remainder below 1e-10 m for ``|D| <= 4``).
TERMS = 24
#: Largest ``|D| = |omega_0 - omega_e| tau_w`` the series is cut for, rad.
MAX_PHASE = 4.0
#: Smoothing of ``|D|`` (rad), ``|dv|`` (m/s) and ``|zeta|`` (m/s) in the transient bound.
SMOOTH_PHASE = 1e-3
SMOOTH_SPEED = 1e-2
SMOOTH_CLIMB = 1e-2

#: Index of the actual speed, turn rate and climb rate in a lagged state (after ``[px, py, theta, pz]``).
LAG_V, LAG_OMEGA, LAG_ZETA = 4, 5, 6
LAG_STATE_SIZE = 7

_K = np.arange(TERMS + 1, dtype=float)
_FACTORIAL = np.array([math.factorial(j) for j in range(TERMS + 1)], dtype=float)


@dataclass(frozen=True)
class ChannelLags:
    """First-order lag of each input channel between the command and the aircraft, s (0: none).

    Parameters
    ----------
    turn_s : float
        Turn-rate lag ``tau_w``.
    speed_up_s, slow_down_s : float
        Speed lag when the command is above / below the actual speed.
    climb_s : float
        Climb-rate lag ``tau_z``.
    dead_time_s : float
        Pure delay of every command, s (the plant's; the barrier does not model it:
        docs/math.md says what covers it).
    """

    turn_s: float = 0.0
    speed_up_s: float = 0.0
    slow_down_s: float = 0.0
    climb_s: float = 0.0
    dead_time_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("turn_s", "speed_up_s", "slow_down_s", "climb_s", "dead_time_s"):
            value = _validate.at_most(name, _validate.nonnegative(name, getattr(self, name)), 1e3, "s")
            object.__setattr__(self, name, value)

    @classmethod
    def uniform(cls, tau: float) -> ChannelLags:
        """One lag ``tau`` on every channel (``vehicle.autopilot_lag_s``), no dead time."""
        return cls(tau, tau, tau, tau)

    @property
    def any(self) -> bool:
        """True when some channel lags or the commands are delayed."""
        return any(t > 0.0 for t in (self.turn_s, self.speed_up_s, self.slow_down_s, self.climb_s, self.dead_time_s))

    @property
    def speed_lags(self) -> bool:
        """True when the speed is a state (both speed lags > 0)."""
        return self.speed_up_s > 0.0 and self.slow_down_s > 0.0


def _smooth_abs(x: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """``sqrt(x^2 + s^2)`` and its derivative."""
    root = np.sqrt(x * x + s * s)
    return root, x / root


@dataclass(frozen=True)
class LagTurnBarrier:
    """``h_lag`` of a pair of lagged aircraft from their states ``[px, py, theta, pz, v, omega, zeta]``.

    Parameters
    ----------
    turn : TurnBarrier
        The lag-free turn barrier (its evading turn, D_s, delta, eps, buffer); sigma must be 1.
    lags : ChannelLags
        The lags the aircraft fly (the dead time is not modelled here).
    """

    turn: TurnBarrier
    lags: ChannelLags

    def __post_init__(self) -> None:
        if not isinstance(self.turn, TurnBarrier):
            raise ParameterError(f"turn: expected a TurnBarrier, got {type(self.turn).__name__}")
        if self.turn.sigma != 1.0:
            raise ParameterError(f"turn.sigma: expected 1 (both aircraft fly the same turn), got {self.turn.sigma!r}")
        if not isinstance(self.lags, ChannelLags):
            raise ParameterError(f"lags: expected ChannelLags, got {type(self.lags).__name__}")
        lags = self.lags
        if (lags.speed_up_s > 0.0) != (lags.slow_down_s > 0.0):
            raise ParameterError(
                f"speed_up_lag_s, slow_down_lag_s: expected both > 0 or both 0, "
                f"got {lags.speed_up_s!r} and {lags.slow_down_s!r}"
            )
        phase = 2.0 * self.turn.limits.omega_max * lags.turn_s
        if phase > MAX_PHASE:
            raise ParameterError(
                f"turn_lag_s: expected 2 omega_max turn_lag_s <= {MAX_PHASE} rad (the series of the lagged "
                f"turn is cut there), got {lags.turn_s!r} s ({phase:.3g} rad)"
            )

    @property
    def d_safe(self) -> float:
        """D_s, m."""
        return self.turn.d_safe

    def evading_inputs(self, s1: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The turn barrier's evading command of each aircraft, (..., 3)."""
        return self.turn.evading_inputs(s1[..., :4], s2[..., :4])

    def virtual(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Virtual state ``x~`` (..., 4), its Jacobian (..., 4, 7), the bound ``B`` (...) and ``dB/ds`` (..., 7)."""
        turn, lags = self.turn, self.lags
        v_e, w_e = turn.speed, turn.turn_rate
        shape = s.shape[:-1]
        tau_w, tau_z = lags.turn_s, lags.climb_s
        theta = s[..., 2]
        k, factorial = _K, _FACTORIAL
        if tau_w > 0.0:
            big_d = (s[..., LAG_OMEGA] - w_e) * tau_w
            lam = 1j * w_e - k / tau_w
        else:
            big_d = np.zeros(shape)
            lam = np.full(k.shape, 1j * w_e, dtype=complex)
        powers = (-1j * big_d[..., None]) ** k  # (-iD)^k, (..., K+1)
        dpowers = np.zeros_like(powers)  # d/dD (-iD)^k
        dpowers[..., 1:] = (-1j) * k[1:] * (-1j * big_d[..., None]) ** (k[1:] - 1)
        coef_v = np.zeros(k.shape, dtype=complex)
        bound_v = np.zeros(k.shape)
        if tau_w > 0.0:  # without a turn lag D = 0: no series in D
            coef_v[1:] = v_e / (factorial[1:] * lam[1:])
            bound_v[1:] = v_e / (factorial[1:] * np.abs(lam[1:]))
            abs_d, dabs_d = _smooth_abs(big_d, SMOOTH_PHASE)
        else:
            abs_d, dabs_d = np.zeros(shape), np.zeros(shape)
        series_v = np.sum(powers * coef_v, axis=-1)
        dseries_v = np.sum(dpowers * coef_v, axis=-1)
        abs_pow = abs_d[..., None] ** k
        dabs_pow = np.zeros_like(abs_pow)
        dabs_pow[..., 1:] = k[1:] * abs_d[..., None] ** (k[1:] - 1)
        big_b = np.sum(abs_pow * bound_v, axis=-1)
        db_dd = np.sum(dabs_pow * bound_v, axis=-1) * dabs_d
        series = series_v
        dseries_dd = dseries_v
        dseries_dv = np.zeros(shape, dtype=complex)
        db_dv = np.zeros(shape)
        if lags.speed_lags:
            dv = s[..., LAG_V] - v_e
            tau_v = np.where(dv > 0.0, lags.slow_down_s, lags.speed_up_s)
            mu = lam - 1.0 / tau_v[..., None]  # (..., K+1)
            coef_mu = 1.0 / (factorial * mu)
            sum_mu = np.sum(powers * coef_mu, axis=-1)
            series = series + dv * sum_mu
            dseries_dd = dseries_dd + dv * np.sum(dpowers * coef_mu, axis=-1)
            dseries_dv = sum_mu
            abs_dv, dabs_dv = _smooth_abs(dv, SMOOTH_SPEED)
            bound_mu = 1.0 / (factorial * np.abs(mu))
            sum_bound_mu = np.sum(abs_pow * bound_mu, axis=-1)
            big_b = big_b + abs_dv * sum_bound_mu
            db_dd = db_dd + abs_dv * np.sum(dabs_pow * bound_mu, axis=-1) * dabs_d
            db_dv = dabs_dv * sum_bound_mu
        phi = theta + big_d
        rot = np.exp(1j * phi)
        shift = rot * series  # T(0)
        x_virtual = np.empty(shape + (4,))
        x_virtual[..., 0] = s[..., 0] - shift.real
        x_virtual[..., 1] = s[..., 1] - shift.imag
        x_virtual[..., 2] = phi
        x_virtual[..., 3] = s[..., 3]
        jac = np.zeros(shape + (4, LAG_STATE_SIZE))
        jac[..., 0, 0] = 1.0
        jac[..., 1, 1] = 1.0
        jac[..., 2, 2] = 1.0
        jac[..., 3, 3] = 1.0
        d_theta = 1j * shift  # d shift / d theta
        jac[..., 0, 2] = -d_theta.real
        jac[..., 1, 2] = -d_theta.imag
        grad_b = np.zeros(shape + (LAG_STATE_SIZE,))
        if tau_w > 0.0:
            d_omega = tau_w * (1j * shift + rot * dseries_dd)
            jac[..., 0, LAG_OMEGA] = -d_omega.real
            jac[..., 1, LAG_OMEGA] = -d_omega.imag
            jac[..., 2, LAG_OMEGA] = tau_w
            grad_b[..., LAG_OMEGA] = tau_w * db_dd
        if lags.speed_lags:
            d_speed = rot * dseries_dv
            jac[..., 0, LAG_V] = -d_speed.real
            jac[..., 1, LAG_V] = -d_speed.imag
            grad_b[..., LAG_V] = db_dv
        if tau_z > 0.0:
            zeta = s[..., LAG_ZETA]
            x_virtual[..., 3] = s[..., 3] + zeta * tau_z
            jac[..., 3, LAG_ZETA] = tau_z
            abs_z, dabs_z = _smooth_abs(zeta, SMOOTH_CLIMB)
            big_b = big_b + abs_z * tau_z
            grad_b[..., LAG_ZETA] = dabs_z * tau_z
        return x_virtual, jac, big_b, grad_b

    def value_and_grad(self, s1, s2) -> tuple[np.ndarray, np.ndarray]:
        """``h_lag`` (...) and its gradient with respect to ``[s_1, s_2]`` (..., 14).

        Parameters
        ----------
        s1, s2 : ndarray (..., 7)
            Lagged states ``[px, py, theta, pz, v, omega, zeta]`` of the lower-id and the higher-id
            aircraft (the actual speed, turn rate and climb rate, not the commands).
        """
        s1 = _validate.state_array("s1", s1, LAG_STATE_SIZE)
        s2 = _validate.state_array("s2", s2, LAG_STATE_SIZE)
        try:
            shape = np.broadcast_shapes(s1.shape, s2.shape)
        except ValueError:
            raise ParameterError(f"s1, s2: expected shapes that broadcast, got {s1.shape} and {s2.shape}") from None
        return self.value_and_grad_unchecked(np.broadcast_to(s1, shape), np.broadcast_to(s2, shape))

    def value_and_grad_unchecked(self, s1: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`value_and_grad` without validation (float arrays of one shape (..., 7))."""
        x, jac, b, grad_b = self.virtual(np.stack([s1, s2]))  # both aircraft in one evaluation
        x1, x2, jac1, jac2, b1, b2, grad_b1, grad_b2 = x[0], x[1], jac[0], jac[1], b[0], b[1], grad_b[0], grad_b[1]
        h_turn, grad_turn = self.turn.value_and_grad_unchecked(x1, x2)
        grad = np.empty(h_turn.shape + (2 * LAG_STATE_SIZE,))
        grad[..., :LAG_STATE_SIZE] = np.einsum("...i,...ij->...j", grad_turn[..., :4], jac1) - grad_b1
        grad[..., LAG_STATE_SIZE:] = np.einsum("...i,...ij->...j", grad_turn[..., 4:], jac2) - grad_b2
        return h_turn - b1 - b2, grad

    def value(self, s1, s2) -> np.ndarray:
        """``h_lag`` only, (...)."""
        return self.value_and_grad(s1, s2)[0]


def lag_rows(
    grad: np.ndarray, s1: np.ndarray, s2: np.ndarray, lags: ChannelLags, gamma1: np.ndarray, gamma2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The pair condition of a lagged pair: ``a_1 . u_1 + a_2 . u_2 + L_f h + alpha(h) >= 0``.

    With ``g`` the gradient of one aircraft's block, a channel with lag ``tau > 0`` has the
    command in ``d s_c / dt = (u_c - s_c) / tau``, so its coefficient is ``g_c / tau`` and the drift
    gets ``-g_c s_c / tau`` plus the kinematic term the actual input drives
    (``(g_px cos theta + g_py sin theta) v``, ``g_theta omega``, ``g_pz zeta``); a channel without lag
    keeps the lag-free coefficient (:func:`safewing.barriers.lie_derivative`). The speed lag is
    the one on the side of the evading speed (``slow_down`` when ``v > v_e``): the row is exact
    for speed commands on that side of the actual speed.

    Parameters
    ----------
    grad : ndarray (..., 14)
        :meth:`LagTurnBarrier.value_and_grad`'s gradient.
    s1, s2 : ndarray (..., 7)
    lags : ChannelLags
    gamma1, gamma2 : ndarray (..., 3)
        The evading commands (their speed picks the speed lag).

    Returns
    -------
    a1, a2 : ndarray (..., 3)
        Coefficients of each aircraft's command.
    drift : ndarray (...)
        ``L_f h``, m/s.
    """
    rows = []
    drift = np.zeros(grad.shape[:-1])
    for offset, s, gamma in ((0, s1, gamma1), (LAG_STATE_SIZE, s2, gamma2)):
        g = grad[..., offset : offset + LAG_STATE_SIZE]
        cos, sin = np.cos(s[..., 2]), np.sin(s[..., 2])
        along = g[..., 0] * cos + g[..., 1] * sin
        a = np.empty(grad.shape[:-1] + (3,))
        if lags.speed_lags:
            v = s[..., LAG_V]
            tau_v = np.where(v > gamma[..., 0], lags.slow_down_s, lags.speed_up_s)
            a[..., 0] = g[..., LAG_V] / tau_v
            drift = drift + along * v - g[..., LAG_V] * v / tau_v
        else:
            a[..., 0] = along
        if lags.turn_s > 0.0:
            w = s[..., LAG_OMEGA]
            a[..., 1] = g[..., LAG_OMEGA] / lags.turn_s
            drift = drift + g[..., 2] * w - g[..., LAG_OMEGA] * w / lags.turn_s
        else:
            a[..., 1] = g[..., 2]
        if lags.climb_s > 0.0:
            z = s[..., LAG_ZETA]
            a[..., 2] = g[..., LAG_ZETA] / lags.climb_s
            drift = drift + g[..., 3] * z - g[..., LAG_ZETA] * z / lags.climb_s
        else:
            a[..., 2] = g[..., 3]
        rows.append(a)
    return rows[0], rows[1], drift
