r"""A numerical barrier for any evading manoeuvre: ``h(x) = inf_{tau >= 0} rho(xhat(tau))``.

The pair is flown forward under the manoeuvre ``gamma`` (paper eq. h_int) with the exact
zero-order-hold step of :mod:`safewing.dynamics`, rho is sampled on a fine grid over
``[0, horizon]``, and the smallest sample is refined by golden-section search in its bracket.
For manoeuvres with constant inputs (both of the paper's) the trajectory is exact, so the
result is the infimum to the refinement tolerance; state-feedback manoeuvres are integrated with
the inputs held over each sample interval.

This is the oracle the closed forms are tested against and the way to try a new manoeuvre.
It is vectorised over the batch but far slower than a closed form: keep it off the hot path.
The gradient is by central finite differences.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..dynamics import step
from ..errors import ParameterError
from .base import PairBarrier

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def rho_turn(x1: np.ndarray, x2: np.ndarray, d_safe: float, delta: float) -> np.ndarray:
    """``sqrt(d_12 - 2 delta + delta sin(theta_1) - delta cos(theta_1)) - D_s`` (paper eq. 9), m.

    Parameters
    ----------
    x1, x2 : ndarray (..., 4)
        States of the pair; ``d_12`` is their squared 3-D distance, m^2.
    d_safe : float
        ``D_s``, m.
    delta : float
        ``delta``, m^2.
    """
    d = np.sum((x1[..., [0, 1, 3]] - x2[..., [0, 1, 3]]) ** 2, axis=-1)
    inner = d - 2.0 * delta + delta * np.sin(x1[..., 2]) - delta * np.cos(x1[..., 2])
    return np.sqrt(np.maximum(inner, 0.0)) - d_safe


def rho_distance(x1: np.ndarray, x2: np.ndarray, d_safe: float) -> np.ndarray:
    """``sqrt(d_12) - D_s``, the 3-D distance minus the safe distance (paper eq. 11), m.

    Parameters
    ----------
    x1, x2 : ndarray (..., 4)
        States of the pair.
    d_safe : float
        ``D_s``, m.
    """
    return np.sqrt(np.sum((x1[..., [0, 1, 3]] - x2[..., [0, 1, 3]]) ** 2, axis=-1)) - d_safe


@dataclass(frozen=True)
class ManeuverBarrier(PairBarrier):
    """Numerical ``inf_tau rho`` along an evading manoeuvre.

    Parameters
    ----------
    rho : callable (x1, x2) -> ndarray
        Safety function of the pair, metres, for states of shape (..., 4).
    maneuver : callable (x1, x2) -> (u1, u2)
        The evading manoeuvre: inputs (..., 3) of each vehicle at the pair state.
    horizon : float
        Length of the look-ahead, s. For a turn the common period ``2 pi / omega`` suffices.
    d_safe : float
        Safe distance, m (reported; rho already subtracts it).
    samples : int
        Grid points over the horizon before refinement.
    refine_iterations : int
        Golden-section iterations in the bracket of the best sample (each shrinks it by 0.618).
    fd_step : float
        Central finite-difference step of the gradient.
    """

    rho: Callable[[np.ndarray, np.ndarray], np.ndarray]
    maneuver: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    horizon: float
    d_safe: float = 5.0
    samples: int = 4000
    refine_iterations: int = 60
    fd_step: float = 1e-6

    def __post_init__(self) -> None:
        if not callable(self.rho) or not callable(self.maneuver):
            raise ParameterError("rho, maneuver: expected callables (x1, x2) -> ...")
        object.__setattr__(self, "horizon", _validate.positive("horizon", self.horizon))
        object.__setattr__(self, "d_safe", _validate.positive("d_safe", self.d_safe))
        if not isinstance(self.samples, int) or self.samples < 2:
            raise ParameterError(f"samples: expected an integer >= 2, got {self.samples!r}")

    def evading_inputs(self, x1, x2):
        return self.maneuver(np.asarray(x1, float), np.asarray(x2, float))

    def _advance(self, x1, x2, dt):
        u1, u2 = self.maneuver(x1, x2)
        return step(x1, u1, dt), step(x2, u2, dt)

    def value_only(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """The infimum for validated, broadcast states of shape (..., 4).

        Two brackets are refined: ``[0, dt]`` (the infimum may sit at or just after tau = 0)
        and ``[t_{k-1}, t_{k+1}]`` around the lowest interior local minimum of the samples.
        """
        shape = x1.shape[:-1]
        a = x1.reshape(-1, 4).copy()
        b = x2.reshape(-1, 4).copy()
        dt = self.horizon / (self.samples - 1)
        start_a, start_b = a.copy(), b.copy()
        before = self.rho(a, b)  # rho at t_{k-1}
        best = before.copy()
        # Start state (t_{k-1}) of the best interior local minimum found so far.
        local_a, local_b = a.copy(), b.copy()
        local_value = np.full(best.shape, np.inf)
        prev_a, prev_b = a, b  # state at t_{k-1}
        a, b = self._advance(a, b, dt)
        current = self.rho(a, b)  # rho at t_k
        best = np.minimum(best, current)
        for _ in range(2, self.samples):
            next_a, next_b = self._advance(a, b, dt)
            after = self.rho(next_a, next_b)
            best = np.minimum(best, after)
            is_local = (current <= before) & (current <= after) & (current < local_value)
            local_value = np.where(is_local, current, local_value)
            local_a[is_local], local_b[is_local] = prev_a[is_local], prev_b[is_local]
            prev_a, prev_b, a, b = a, b, next_a, next_b
            before, current = current, after
        refined = np.minimum(self._golden(start_a, start_b, dt), self._golden(local_a, local_b, 2.0 * dt))
        return np.minimum(best, refined).reshape(shape)

    def _golden(self, a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
        """Golden-section minimum of rho over ``[0, width]`` flown from states ``a``, ``b``."""
        u1, u2 = self.maneuver(a, b)

        def rho_at(offset):
            return self.rho(step(a, u1, offset), step(b, u2, offset))

        lo = np.zeros(a.shape[0])
        hi = np.full(a.shape[0], width)
        left, right = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
        f_left, f_right = rho_at(left), rho_at(right)
        for _ in range(self.refine_iterations):
            move_right = f_left > f_right
            lo = np.where(move_right, left, lo)
            hi = np.where(move_right, hi, right)
            left, right = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
            f_left, f_right = rho_at(left), rho_at(right)
        return np.minimum(f_left, f_right)

    def _value_and_grad(self, x1, x2):
        h = self.value_only(x1, x2)
        grad = np.empty(h.shape + (8,))
        pair = np.concatenate([x1, x2], axis=-1)
        for k in range(8):
            bump = np.zeros(8)
            bump[k] = self.fd_step
            plus = pair + bump
            minus = pair - bump
            grad[..., k] = (
                self.value_only(plus[..., :4], plus[..., 4:]) - self.value_only(minus[..., :4], minus[..., 4:])
            ) / (2.0 * self.fd_step)
        return h, grad


def _arrays(pair) -> tuple[np.ndarray, np.ndarray]:
    first, second = pair
    return np.array(first), np.array(second)


def turn_reference(barrier, samples: int = 4000) -> ManeuverBarrier:
    """The numerical counterpart of a :class:`TurnBarrier` (eps = 0).

    The horizon is a little over one turn period (the pair trajectory is periodic), so a
    minimum just before the end of the first period is bracketed on both sides.

    Parameters
    ----------
    barrier : TurnBarrier
        Its turn, ``D_s`` and ``delta`` define the manoeuvre and ``rho``.
    samples : int
        Time samples over the horizon before the minimum is refined.
    """
    return ManeuverBarrier(
        rho=lambda a, b: rho_turn(a, b, barrier.d_safe, barrier.delta),
        maneuver=lambda a, b: _arrays(barrier.evading_inputs(a, b)),
        horizon=1.05 * 2.0 * math.pi / abs(barrier.turn_rate),
        d_safe=barrier.d_safe,
        samples=samples,
    )


def straight_reference(barrier, horizon: float, samples: int = 4000) -> ManeuverBarrier:
    """The numerical counterpart of a :class:`StraightBarrier` over ``[0, horizon]``.

    Parameters
    ----------
    barrier : StraightBarrier
        Its speeds and ``D_s`` define the manoeuvre and ``rho``.
    horizon : float
        How far ahead the manoeuvre is flown, s.
    samples : int
        Time samples over the horizon before the minimum is refined.
    """
    return ManeuverBarrier(
        rho=lambda a, b: rho_distance(a, b, barrier.d_safe),
        maneuver=lambda a, b: _arrays(barrier.evading_inputs(a, b)),
        horizon=horizon,
        d_safe=barrier.d_safe,
        samples=samples,
    )
