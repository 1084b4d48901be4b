r"""What every pairwise barrier provides, and the Lie derivative the QP rows are built from.

A pair barrier ``h(x)`` takes the 8-number pair state ``x = [x_1, x_2]`` (two vehicle states
``[px, py, theta, pz]``). The first vehicle is the lower-id aircraft of the pair: barriers whose
formula is not symmetric (the delta phase of ``h_turn``) take it from ``x_1`` so that both
aircraft of a pair compute the same number.

Because the model has no drift (``f = 0``), the barrier condition of vehicle ``i`` involves only

.. math::  L_{g_i} h = [h_{p_x} \cos\theta_i + h_{p_y} \sin\theta_i,\; h_\theta,\; h_{p_z}],

the part of the gradient that belongs to vehicle ``i`` (see :func:`lie_derivative`).
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np

from .. import _validate
from ..dynamics import PX, PY, PZ, THETA
from ..errors import ParameterError


class PairBarrier(abc.ABC):
    """A control barrier function of a pair of aircraft built from an evading manoeuvre.

    Subclasses implement ``_value_and_grad`` (the kernel behind :meth:`value_and_grad` and
    :meth:`value_and_grad_unchecked`) and :meth:`evading_inputs`; the base class validates inputs
    and derives the rest.

    Two distances: ``d_safe`` is D_s, the separation the run must keep and every metric measures;
    ``buffer_m`` (default 0) is a robustness buffer the barrier adds to it, so the barrier
    certifies :attr:`certified_distance` ``= d_safe + buffer_m`` (the closed forms use that
    sum wherever the paper writes D_s).
    """

    #: Safe distance D_s, metres: what a run must keep and what its metrics measure.
    d_safe: float
    #: Robustness buffer added to D_s inside the barrier, metres (>= 0).
    buffer_m: float = 0.0

    @property
    def certified_distance(self) -> float:
        """``d_safe + buffer_m``: the separation the barrier's safe set guarantees, m."""
        return self.d_safe + self.buffer_m

    @abc.abstractmethod
    def _value_and_grad(self, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unvalidated kernel of :meth:`value_and_grad` (inputs already broadcast)."""

    @abc.abstractmethod
    def evading_inputs(self, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The evading manoeuvre gamma for each vehicle of the pair.

        Parameters
        ----------
        x1, x2 : ndarray, shape (..., 4)

        Returns
        -------
        (ndarray, ndarray), each shape (..., 3)
            ``[v, omega, zeta]`` of vehicle 1 and of vehicle 2.
        """

    def value_and_grad_unchecked(self, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`value_and_grad` without validation: float arrays of one broadcast shape (..., 4).

        The hot path (the filter's rows, the compiled engine's reference) calls this after it has
        validated the fleet once.
        """
        return self._value_and_grad(x1, x2)

    def with_buffer(self, buffer_m: float) -> PairBarrier:
        """The same barrier certifying ``d_safe + buffer_m`` (D_s itself unchanged).

        Barriers that are frozen dataclasses with a ``buffer_m`` field get it replaced; others
        raise :class:`ParameterError`.
        """
        fields = getattr(self, "__dataclass_fields__", {})
        if "buffer_m" not in fields or not fields["buffer_m"].init:
            raise ParameterError(f"buffer_m: {type(self).__name__} takes no robustness buffer")
        return dataclasses.replace(self, buffer_m=buffer_m)  # type: ignore[type-var]

    @property
    def unwrapped(self) -> PairBarrier:
        """The innermost barrier under any stack of wrappers (``self`` for a plain barrier)."""
        return self

    def derived(self) -> dict[str, float]:
        """Numbers this barrier derives from its parameters, keyed with their units (JSON-ready).

        The base gives ``d_safe_m`` and ``buffer_m``; barriers add theirs (the turn barrier: ``eps_m2``,
        ``turn_radius_m``, ``min_sensing_range_m``; the sensor-compatible wrapper: ``xi_m``).
        """
        return {"d_safe_m": float(self.d_safe), "buffer_m": float(self.buffer_m)}

    def value_and_grad(self, x1, x2) -> tuple[np.ndarray, np.ndarray]:
        """Barrier value and gradient with respect to the pair state.

        Parameters
        ----------
        x1, x2 : array_like, shape (..., 4)
            States of the lower-id and of the higher-id aircraft; broadcast against each other.

        Returns
        -------
        h : ndarray, shape (...)
            Metres.
        grad : ndarray, shape (..., 8)
            ``dh/d[x_1, x_2]``.
        """
        x1, x2 = pair_states(x1, x2)
        return self._value_and_grad(x1, x2)

    def for_pairs(self, first: np.ndarray, second: np.ndarray) -> PairBarrier:
        """The barrier to evaluate on the fleet pairs ``(first[p], second[p])``, ``first < second``.

        Barriers whose parameters do not depend on which aircraft fly the pair return
        themselves; a barrier with per-aircraft parameters (the straight manoeuvre's speeds)
        returns one whose parameters are arrays aligned with the pairs.
        """
        return self

    def value(self, x1, x2) -> np.ndarray:
        """Barrier value only, shape (...)."""
        return self.value_and_grad(x1, x2)[0]

    def min_sensing_range(self) -> float:
        """R_min: the smallest range a sensor-compatible version of this barrier admits, m.

        Barriers that cannot be made sensor compatible raise :class:`ParameterError`.
        """
        raise ParameterError(
            f"{type(self).__name__} has no minimum sensing range (it cannot be made sensor compatible)"
        )

    def xi_for_range(self, sensing_range: float) -> float:
        """The largest xi with ``{h <= xi}`` inside the sensing set, for a sensor of this range.

        Barriers that cannot be made sensor compatible raise :class:`ParameterError`.
        """
        raise ParameterError(f"{type(self).__name__} has no sensing bound: pass xi= explicitly to SensorCompatible")


def evading_speed(limits, margin: float) -> float:
    """Speed of the evading manoeuvre, ``v = v_min + m (v_max - v_min)`` (paper, Section II), m/s.

    The one place this formula lives: the turn barrier's speed, the straight barrier's base speed
    and the scenario check of the straight manoeuvre's speeds all call it.

    Parameters
    ----------
    limits : FixedWingLimits
        The actuator box (``v_min``, ``v_max``, m/s).
    margin : float
        ``m`` in [0, 1) (0.1 in the paper).
    """
    return limits.v_min + margin * (limits.v_max - limits.v_min)


def pair_states(x1, x2) -> tuple[np.ndarray, np.ndarray]:
    """Validate and broadcast two state arrays of shape (..., 4)."""
    x1 = _validate.state_array("x1", x1, 4)
    x2 = _validate.state_array("x2", x2, 4)
    try:
        shape = np.broadcast_shapes(x1.shape, x2.shape)
    except ValueError:
        raise ParameterError(f"x1, x2: expected shapes that broadcast, got {x1.shape} and {x2.shape}") from None
    return np.broadcast_to(x1, shape), np.broadcast_to(x2, shape)


def lie_derivative(grad: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split ``L_g h`` into the rows of vehicle 1 and vehicle 2.

    Parameters
    ----------
    grad : ndarray, shape (..., 8)
        ``dh/d[x_1, x_2]``.
    x1, x2 : ndarray, shape (..., 4)

    Returns
    -------
    (ndarray, ndarray), each shape (..., 3)
        ``a_1 = L_{g_1} h`` and ``a_2 = L_{g_2} h``, so that ``dh/dt = a_1 . u_1 + a_2 . u_2``.
    """
    out = []
    for offset, x in ((0, x1), (4, x2)):
        theta = x[..., THETA]
        a = np.empty(grad.shape[:-1] + (3,))
        a[..., 0] = grad[..., offset + PX] * np.cos(theta) + grad[..., offset + PY] * np.sin(theta)
        a[..., 1] = grad[..., offset + THETA]
        a[..., 2] = grad[..., offset + PZ]
        out.append(a)
    return out[0], out[1]
