r"""The paper's sensor-compatible barrier ``h~``, a wrapper around any pair barrier.

Given a barrier h, ``xi > 0`` and ``0 < beta < 1`` (paper eq. tilde_h_second, Example 2):

.. math::

    \psi(\eta) = c_1\eta^2 + c_2\eta + c_3,\quad c_1 = \frac{-1}{2\xi(1-\beta)},\quad
    c_2 = -2\xi c_1,\quad c_3 = \beta\xi - c_1(\beta\xi)^2 - c_2\beta\xi

    \tilde h = h \ (h \le \beta\xi),\qquad \psi(h)\ (\beta\xi < h < \xi),\qquad
    \psi(\xi) = (1+\beta)\xi/2\ (h \ge \xi)

    \nabla\tilde h = \psi'(h)\nabla h,\qquad \psi'(h) = (\xi - h)/((1-\beta)\xi)\ \text{on the band}

When ``{h <= xi}`` lies inside the sensing set (Theorem 2), h~ is a positive constant for every
pair out of range, so a vehicle needs no information about aircraft it cannot sense. For the
turn barrier xi comes from the range (:meth:`TurnBarrier.xi_for_range`); any other barrier takes
``xi=`` explicitly, the caller vouching for ``B_xi`` inside the sensing set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .. import _validate
from ..errors import ParameterError
from .base import PairBarrier


@dataclass(frozen=True)
class SensorCompatible(PairBarrier):
    """``h~`` built from ``barrier`` for a range sensor.

    Parameters
    ----------
    barrier : PairBarrier
        The barrier to transform (h_turn, a smoothed h_turn, a numerical barrier, ...).
    sensing_range : float
        Sensor range R, m.
    beta : float
        Mixing fraction in (0, 1); h~ = h below beta xi.
    xi : float, optional
        Level above which h~ is constant, m. Default: ``barrier.xi_for_range(sensing_range)``,
        which raises :class:`SensingRangeError` (naming R_min) when the range is too small.
    """

    barrier: PairBarrier
    sensing_range: float
    beta: float = 0.5
    xi: float | None = None
    d_safe: float = field(init=False)
    buffer_m: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.barrier, PairBarrier):
            raise ParameterError(f"barrier: expected a PairBarrier, got {type(self.barrier).__name__}")
        object.__setattr__(self, "sensing_range", _validate.positive("sensing_range", self.sensing_range))
        if math.isinf(self.sensing_range):
            raise ParameterError("sensing_range: expected a finite range, got inf (use the barrier itself)")
        object.__setattr__(self, "beta", _validate.in_open_interval("beta", self.beta, 0.0, 1.0))
        xi = self.barrier.xi_for_range(self.sensing_range) if self.xi is None else self.xi
        object.__setattr__(self, "xi", _validate.positive("xi", xi))
        object.__setattr__(self, "d_safe", self.barrier.d_safe)
        object.__setattr__(self, "buffer_m", self.barrier.buffer_m)

    @property
    def plateau(self) -> float:
        """psi(xi) = (1 + beta) xi / 2, the constant value outside the sensing set, m."""
        return 0.5 * (1.0 + self.beta) * self.level

    @property
    def level(self) -> float:
        """xi as a number (``xi`` is resolved in ``__post_init__``; the field's None means "derive it")."""
        return float(self.xi)  # type: ignore[arg-type]

    @property
    def unwrapped(self) -> PairBarrier:
        """The innermost barrier (the one this transform, or a stack of them, wraps)."""
        return self.barrier.unwrapped

    def derived(self) -> dict[str, float]:
        """The wrapped barrier's numbers plus ``sensing_range_m``, ``xi_m``, ``plateau_m``."""
        return {
            **self.barrier.derived(),
            "sensing_range_m": float(self.sensing_range),
            "xi_m": self.level,
            "plateau_m": float(self.plateau),
        }

    def min_sensing_range(self) -> float:
        """R_min of the wrapped barrier, m."""
        return self.barrier.min_sensing_range()

    def psi(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The full transform ``h -> (h~, dh~/dh)`` applied to barrier values of any shape."""
        xi, beta = self.level, self.beta
        h = np.asarray(h, dtype=float)
        band_value = self.plateau - (xi - h) ** 2 / (2.0 * (1.0 - beta) * xi)
        band_slope = (xi - h) / ((1.0 - beta) * xi)
        low = h <= beta * xi
        high = h >= xi
        value = np.where(low, h, np.where(high, self.plateau, band_value))
        slope = np.where(low, 1.0, np.where(high, 0.0, band_slope))
        return value, slope

    def evading_inputs(self, x1, x2):
        return self.barrier.evading_inputs(x1, x2)

    def with_buffer(self, buffer_m: float) -> PairBarrier:
        """h~ of the wrapped barrier with that buffer (its xi derived again for the range)."""
        return SensorCompatible(self.barrier.with_buffer(buffer_m), self.sensing_range, self.beta)

    def for_pairs(self, first, second):
        inner = self.barrier.for_pairs(first, second)
        return self if inner is self.barrier else replace(self, barrier=inner, xi=self.xi)

    def _value_and_grad(self, x1, x2):
        h, grad = self.barrier.value_and_grad_unchecked(x1, x2)
        value, slope = self.psi(h)
        return value, slope[..., None] * grad
