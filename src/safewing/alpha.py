"""Extended class-K functions for the barrier condition ``L_g h u + alpha(h) >= 0``.

Small frozen dataclasses, so a filter's settings serialise as plain numbers.
The authors' experiments use the cubic ``alpha(h) = 0.1 h^3``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from . import _validate


@runtime_checkable
class ClassK(Protocol):
    """An extended class-K function ``alpha(h)`` and its derivative (arrays of any shape).

    :class:`Linear` and :class:`Cubic` meet it; a new one is a class with both methods plus an
    entry in :data:`~safewing.scenarios.registry.ALPHAS`.
    """

    def __call__(self, h):
        """``alpha(h)``, same shape as ``h`` (m, for ``h`` in m).

        Parameters
        ----------
        h : float or ndarray
            Barrier values, m.
        """
        ...

    def derivative(self, h):
        """``d alpha / d h``, same shape as ``h``.

        Parameters
        ----------
        h : float or ndarray
            Barrier values, m.
        """
        ...


@dataclass(frozen=True)
class Linear:
    """``alpha(h) = gain * h`` (gain > 0, 1/s).

    Parameters
    ----------
    gain : float
        Slope, 1/s (default 1).
    """

    gain: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("alpha.gain", self.gain))

    def __call__(self, h):
        return self.gain * np.asarray(h, dtype=float)

    def derivative(self, h):
        """``d alpha / d h``, same shape as ``h``."""
        return np.full(np.shape(h), self.gain)


@dataclass(frozen=True)
class Cubic:
    """``alpha(h) = gain * h^3`` (gain > 0, 1/(s m^2)); the authors' default gain is 0.1.

    Parameters
    ----------
    gain : float
        Coefficient, 1/(s m^2) (default 0.1, the paper's ``0.1 h^3``).
    """

    gain: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _validate.positive("alpha.gain", self.gain))

    def __call__(self, h):
        h = np.asarray(h, dtype=float)
        # Three products, not h**3: numpy's SIMD pow and libm's differ in the last bit, and the
        # compiled engine (safewing.engine.kernel) computes exactly these products.
        return self.gain * (h * h * h)

    def derivative(self, h):
        """``d alpha / d h``, same shape as ``h``."""
        h = np.asarray(h, dtype=float)
        return 3.0 * self.gain * h**2
