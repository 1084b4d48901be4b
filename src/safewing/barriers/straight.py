r"""``h_straight``: the worst separation when both aircraft fly straight at constant speeds.

The evading manoeuvre is ``gamma_straight = [v_1, 0, zeta_1, v_2, 0, zeta_2]`` with
``v_1 != v_2`` and the safety function ``rho = sqrt(d_12) - D_s``. With 3-D relative position
``dp = p_1 - p_2`` and relative velocity ``dv`` of the two straight lines,

.. math::  \tau^* = \max(0, -dp\cdot dv / |dv|^2),\qquad h = |dp + \tau^* dv| - D_s .

The gradient has the same form on both sides of ``tau* = 0`` (envelope theorem), so h is C^1
(not C^2). It is singular when ``|dv| = 0``, which ``v_1 != v_2`` rules out. h_straight cannot
be made sensor compatible (paper Corollary 1): :meth:`StraightBarrier.xi_for_range` refuses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..errors import ParameterError
from .base import PairBarrier

_TINY = 1e-12


@dataclass(frozen=True)
class StraightBarrier(PairBarrier):
    """Closed-form ``h_straight``.

    Parameters
    ----------
    d_safe : float
        Safe distance D_s, m.
    v1, v2 : float or ndarray
        Straight-line speeds of vehicle 1 and 2, m/s (> 0). Arrays broadcast against the batch
        of pair states; that is how a fleet gives every aircraft its own speed (see
        :meth:`for_pairs` with ``fleet_speeds``). Where ``v1 == v2`` and the headings coincide, ``|dv| = 0``.
    zeta1, zeta2 : float
        Climb rates of the manoeuvre, m/s (default 0).
    fleet_speeds : ndarray, optional
        Per-aircraft manoeuvre speeds of a fleet, shape (N,), m/s, all distinct (see
        :meth:`speed_schedule`). Set it to use the barrier in a fleet filter: aircraft ``i``
        then flies ``fleet_speeds[i]`` in every one of its pairs (the shared evading manoeuvre);
        ``v1`` and ``v2`` are not used.
    buffer_m : float
        Robustness buffer, m (>= 0): the barrier certifies ``d_safe + buffer_m``.
    """

    d_safe: float = 5.0
    v1: float | np.ndarray = 16.0
    v2: float | np.ndarray = 16.16
    zeta1: float = 0.0
    zeta2: float = 0.0
    fleet_speeds: np.ndarray | None = None
    buffer_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "d_safe", _validate.positive("d_safe", self.d_safe))
        object.__setattr__(self, "buffer_m", _validate.nonnegative("buffer_m", self.buffer_m))
        if self.fleet_speeds is not None:
            speeds = np.asarray(self.fleet_speeds, dtype=float)
            if speeds.ndim != 1 or not np.all(np.isfinite(speeds)) or np.any(speeds <= 0.0):
                raise ParameterError(f"fleet_speeds: expected a 1-D array of speeds > 0 m/s, got {self.fleet_speeds!r}")
            if len(np.unique(speeds)) != len(speeds):
                raise ParameterError(
                    f"fleet_speeds: expected distinct speeds (h_straight needs v_i != v_j), got {speeds!r}"
                )
            speeds.setflags(write=False)
            object.__setattr__(self, "fleet_speeds", speeds)
        for name in ("v1", "v2"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(value)) or np.any(value <= 0.0):
                raise ParameterError(f"{name}: expected speeds > 0 m/s, got {getattr(self, name)!r}")
            object.__setattr__(self, name, float(value) if value.ndim == 0 else value)
        if self.fleet_speeds is None and np.ndim(self.v1) == 0 and np.ndim(self.v2) == 0 and self.v1 == self.v2:
            raise ParameterError(f"v2: expected a speed different from v1 = {self.v1!r}, got {self.v2!r}")
        for name in ("zeta1", "zeta2"):
            object.__setattr__(self, name, _validate.finite(name, getattr(self, name)))

    @staticmethod
    def speed_schedule(speed: float, count: int, offset: float = 0.01) -> np.ndarray:
        """Per-aircraft manoeuvre speeds ``(1 + offset * id) * speed`` (the authors' scheme).

        Every pair then has distinct speeds, as h_straight requires. Shape (count,).
        """
        return speed * (1.0 + offset * np.arange(count))

    def for_pairs(self, first, second):
        first, second = np.asarray(first), np.asarray(second)
        if self.fleet_speeds is not None:
            if first.size and max(first.max(), second.max()) >= len(self.fleet_speeds):
                raise ParameterError(
                    f"fleet_speeds: expected one speed per aircraft, got {len(self.fleet_speeds)} "
                    f"for aircraft id {max(first.max(), second.max())}"
                )
            return StraightBarrier(
                self.d_safe,
                self.fleet_speeds[first],
                self.fleet_speeds[second],
                self.zeta1,
                self.zeta2,
                buffer_m=self.buffer_m,
            )
        if np.any(first != 0) or np.any(second != 1):
            raise ParameterError(
                "barrier: a StraightBarrier with fixed v1, v2 describes one pair; for a fleet pass "
                "fleet_speeds=StraightBarrier.speed_schedule(v, N) so every aircraft keeps one speed"
            )
        return self

    def evading_inputs(self, x1, x2):
        shape = np.broadcast_shapes(np.shape(x1), np.shape(x2))[:-1]
        g1 = np.zeros(shape + (3,))
        g2 = np.zeros(shape + (3,))
        g1[..., 0] = self.v1
        g1[..., 2] = self.zeta1
        g2[..., 0] = self.v2
        g2[..., 2] = self.zeta2
        return g1, g2

    def xi_for_range(self, sensing_range: float) -> float:
        raise ParameterError(
            "barrier: h_straight cannot be made sensor compatible (paper Corollary 1: head-on "
            "states outside any sensing range have h = -D_s); use the turn barrier"
        )

    def _value_and_grad(self, x1, x2):
        s1, c1 = np.sin(x1[..., 2]), np.cos(x1[..., 2])
        s2, c2 = np.sin(x2[..., 2]), np.cos(x2[..., 2])
        v1 = np.broadcast_to(self.v1, s1.shape)
        v2 = np.broadcast_to(self.v2, s1.shape)
        dp = np.stack([x1[..., 0] - x2[..., 0], x1[..., 1] - x2[..., 1], x1[..., 3] - x2[..., 3]], axis=-1)
        dv = np.stack([v1 * c1 - v2 * c2, v1 * s1 - v2 * s2, np.full(s1.shape, self.zeta1 - self.zeta2)], axis=-1)
        dv2 = np.sum(dv * dv, axis=-1)
        tau = np.maximum(0.0, -np.sum(dp * dv, axis=-1) / np.maximum(dv2, _TINY))
        w = dp + tau[..., None] * dv
        dist = np.sqrt(np.sum(w * w, axis=-1))
        h = dist - self.certified_distance
        unit = w / np.maximum(dist, _TINY)[..., None]
        grad = np.zeros(h.shape + (8,))
        grad[..., 0], grad[..., 1], grad[..., 3] = unit[..., 0], unit[..., 1], unit[..., 2]
        grad[..., 4], grad[..., 5], grad[..., 7] = -unit[..., 0], -unit[..., 1], -unit[..., 2]
        # d dv / d theta_1 = v1 [-s1, c1, 0];  d dv / d theta_2 = -v2 [-s2, c2, 0]
        grad[..., 2] = tau * v1 * (-unit[..., 0] * s1 + unit[..., 1] * c1)
        grad[..., 6] = -tau * v2 * (-unit[..., 0] * s2 + unit[..., 1] * c2)
        return h, grad
