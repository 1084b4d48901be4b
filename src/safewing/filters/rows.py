r"""Constraint rows of the safety filters (pure functions of the sensed pairs).

For a sensed pair ``(i, j)``, ``i < j``, with barrier value ``h_ij`` (vehicle ``i`` is the
barrier's vehicle 1), ``a_ij = L_{g_i} h_ij``, ``a_ji = L_{g_j} h_ij`` and the shared evading
manoeuvre ``gamma``, the pair condition is (no drift, ``L_f h = 0``)

.. math::  a_{ij}\cdot u_i + a_{ji}\cdot u_j + \alpha(h_{ij}) \ge 0 .

The composition method splits it so each vehicle can solve alone: vehicle ``i`` may depart from
its evading manoeuvre by at most half of the pair's slack at ``gamma``,
``s_ij = a_ij . gamma_i + a_ji . gamma_j + alpha(h_ij)``:

.. math::  a_{ij}\cdot u_i \ge a_{ij}\cdot\gamma_i - \tfrac12 s_{ij} .

The two split rows add up to the full pair condition whatever the neighbour's QP returns, and
``u = gamma`` meets every row of every vehicle whenever ``s_ij >= 0`` (for h_turn,
``a_ij.gamma_i + a_ji.gamma_j = 0`` exactly, so that is ``h_ij >= 0``).

Any other split keeps both properties: with a share ``w_ij`` in [0, 1] of the slack given to
``i`` and ``1 - w_ij`` to ``j`` (``share`` of :func:`split_rows`; the composition paper's is
1/2), the rows ``a_ij.u_i >= a_ij.gamma_i - w_ij s_ij`` and
``a_ji.u_j >= a_ji.gamma_j - (1 - w_ij) s_ij`` still add up to the pair condition, and gamma
still meets them when ``s_ij >= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..barriers.base import PairBarrier, lie_derivative
from ..barriers.lag import LagTurnBarrier, lag_rows
from ..barriers.sensor_compatible import SensorCompatible
from ..errors import ParameterError


@dataclass(frozen=True)
class PairTerms:
    """Barrier quantities of every sensed pair, vectorised (P pairs).

    Attributes
    ----------
    pairs : ndarray (P, 2) int64
        ``(i, j)``, ``i < j``, lexicographically sorted.
    h : ndarray (P,)
        Barrier values, m.
    a_first, a_second : ndarray (P, 3)
        ``L_{g_i} h`` and ``L_{g_j} h``.
    gamma_first, gamma_second : ndarray (P, 3)
        The evading manoeuvre of ``i`` and of ``j``.
    alpha : ndarray (P,)
        ``alpha(h)``.
    drift : ndarray (P,) or None
        ``L_f h`` of a lagged pair (:func:`lag_pair_terms`); None (the kinematic model's ``f = 0``).
    """

    pairs: np.ndarray
    h: np.ndarray
    a_first: np.ndarray
    a_second: np.ndarray
    gamma_first: np.ndarray
    gamma_second: np.ndarray
    alpha: np.ndarray
    drift: np.ndarray | None = None

    @classmethod
    def empty(cls) -> PairTerms:
        """No sensed pair (P = 0)."""
        none = np.empty((0, 3))
        return cls(np.empty((0, 2), dtype=np.int64), np.empty(0), none, none, none, none, np.empty(0))

    @property
    def slack(self) -> np.ndarray:
        """Pair slack at the evading manoeuvre, ``a_ij.gamma_i + a_ji.gamma_j (+ L_f h) + alpha(h)``, (P,)."""
        slack = (
            np.einsum("pk,pk->p", self.a_first, self.gamma_first)
            + np.einsum("pk,pk->p", self.a_second, self.gamma_second)
            + self.alpha
        )
        return slack if self.drift is None else slack + self.drift


def pair_terms(barrier: PairBarrier, alpha, states: np.ndarray, pairs: np.ndarray) -> PairTerms:
    """Evaluate the barrier, its Lie derivatives and gamma on the sensed pairs."""
    pair_barrier = barrier.for_pairs(pairs[:, 0], pairs[:, 1])
    x1 = states[pairs[:, 0]]
    x2 = states[pairs[:, 1]]
    h, grad = pair_barrier.value_and_grad_unchecked(x1, x2)
    a_first, a_second = lie_derivative(grad, x1, x2)
    gamma_first, gamma_second = pair_barrier.evading_inputs(x1, x2)
    return PairTerms(pairs, h, a_first, a_second, gamma_first, gamma_second, alpha(h))


def lag_pair_terms(
    barrier: PairBarrier,
    lag: LagTurnBarrier,
    alpha,
    states: np.ndarray,
    inputs: np.ndarray,
    pairs: np.ndarray,
    level_drop: float | None = None,
) -> PairTerms:
    """:func:`pair_terms` of lagged aircraft: ``h_lag`` from the states and the actual ``inputs``.

    ``barrier`` is the filter's (a turn barrier, or one wrapped in :class:`SensorCompatible`,
    whose ``psi`` is applied to ``h_lag`` with xi lowered by :func:`lag_level_drop`, or by
    ``level_drop`` when given); the rows carry the drift ``L_f h`` (:func:`safewing.barriers.lag.lag_rows`).
    """
    lagged = np.concatenate([states, inputs], axis=1)
    s1, s2 = lagged[pairs[:, 0]], lagged[pairs[:, 1]]
    h, grad = lag.value_and_grad_unchecked(s1, s2)
    if isinstance(barrier, SensorCompatible):
        xi = barrier.level - (lag_level_drop(lag, lag.turn.limits) if level_drop is None else level_drop)
        beta = barrier.beta
        plateau = 0.5 * (1.0 + beta) * xi
        band_value = plateau - (xi - h) ** 2 / (2.0 * (1.0 - beta) * xi)
        band_slope = (xi - h) / ((1.0 - beta) * xi)
        low, high = h <= beta * xi, h >= xi
        slope = np.where(low, 1.0, np.where(high, 0.0, band_slope))
        h = np.where(low, h, np.where(high, plateau, band_value))
        grad = slope[..., None] * grad
    gamma_first, gamma_second = lag.evading_inputs(s1, s2)
    a_first, a_second, drift = lag_rows(grad, s1, s2, lag.lags, gamma_first, gamma_second)
    return PairTerms(pairs, h, a_first, a_second, gamma_first, gamma_second, alpha(h), drift)


def lag_level_drop(lag: LagTurnBarrier, limits) -> float:
    """How much lower xi is for ``h_lag`` than for ``h_turn``: ``4 B_max``, m.

    A pair farther apart than the sensing range R has ``h_turn(x~) >= xi - B_1 - B_2`` (the virtual
    aircraft are within ``B`` of the real ones and ``h_turn``'s range bound grows at least as fast
    as the distance), so ``h_lag >= xi - 2 (B_1 + B_2) >= xi - 4 B_max``, with ``B_max`` the
    transient bound at the corners of the input box.
    """
    corners = [
        [0.0, 0.0, 0.0, 0.0, v, w, limits.zeta_max]
        for w in (-limits.omega_max, limits.omega_max)
        for v in (limits.v_min, limits.v_max)
    ]
    return 4.0 * float(lag.virtual(np.array(corners))[2].max())


@dataclass(frozen=True)
class SplitRows:
    """The decentralised rows ``A u >= b`` packed per aircraft (CSR-like).

    Attributes
    ----------
    A : ndarray (2P, 3)
    b : ndarray (2P,)
    row_start : ndarray (N + 1,) int64
        Aircraft ``i`` owns rows ``row_start[i]:row_start[i+1]``, in neighbour-id order.
    owner, neighbour : ndarray (2P,) int64
    pair_index : ndarray (2P,) int64
        The pair (index into :class:`PairTerms`) each row comes from.
    """

    A: np.ndarray
    b: np.ndarray
    row_start: np.ndarray
    owner: np.ndarray
    neighbour: np.ndarray
    pair_index: np.ndarray


def split_rows(terms: PairTerms, count: int, share: np.ndarray | None = None) -> SplitRows:
    """Build the two split rows of every pair and pack them by owning aircraft.

    Parameters
    ----------
    terms : PairTerms
    count : int
        Number of aircraft N.
    share : ndarray (P,), optional
        Fraction of each pair's slack given to its first (lower-id) aircraft, in [0, 1];
        default 1/2 (the composition paper's even split). Any share keeps the guarantee.
    """
    pairs = terms.pairs
    slack = terms.slack
    if share is None:
        first_slack = second_slack = 0.5 * slack
    else:
        first_slack = share * slack
        second_slack = slack - first_slack
    A = np.concatenate([terms.a_first, terms.a_second])
    b = np.concatenate(
        [
            np.einsum("pk,pk->p", terms.a_first, terms.gamma_first) - first_slack,
            np.einsum("pk,pk->p", terms.a_second, terms.gamma_second) - second_slack,
        ]
    )
    owner = np.concatenate([pairs[:, 0], pairs[:, 1]])
    neighbour = np.concatenate([pairs[:, 1], pairs[:, 0]])
    pair_index = np.concatenate([np.arange(len(pairs)), np.arange(len(pairs))])
    order = np.lexsort((neighbour, owner))
    row_start = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=count), out=row_start[1:])
    return SplitRows(A[order], b[order], row_start, owner[order], neighbour[order], pair_index[order])


def buffered_value_and_grad(
    barrier: PairBarrier, x1: np.ndarray, x2: np.ndarray, buffer: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Value and gradient of each pair's barrier with its own buffer ``buffer`` (P,), m.

    For a barrier whose value is ``(...) - certified_distance`` (the turn and straight
    barriers) that is ``h - b``; for ``h~`` of one, ``psi`` with ``xi - b`` applied to the inner
    ``h - b`` (the xi ``with_buffer`` derives again, so the plateau stays where the pair's
    distance leaves the sensing bound). Equal to ``barrier.with_buffer(b)`` for a constant ``b``.
    """
    buffer = np.asarray(buffer, dtype=float)
    if isinstance(barrier, SensorCompatible):
        h, grad = barrier.barrier.value_and_grad_unchecked(x1, x2)
        xi = barrier.level - buffer
        if np.any(xi <= 0.0):
            raise ParameterError(
                f"buffer: expected buffers below the barrier's xi = {barrier.level!r} m "
                f"(the sensing range leaves no room for more), got {float(buffer.max())!r}"
            )
        beta = barrier.beta
        h = h - buffer
        plateau = 0.5 * (1.0 + beta) * xi
        band_value = plateau - (xi - h) ** 2 / (2.0 * (1.0 - beta) * xi)
        band_slope = (xi - h) / ((1.0 - beta) * xi)
        low, high = h <= beta * xi, h >= xi
        value = np.where(low, h, np.where(high, plateau, band_value))
        slope = np.where(low, 1.0, np.where(high, 0.0, band_slope))
        return value, slope[..., None] * grad
    h, grad = barrier.value_and_grad_unchecked(x1, x2)
    return h - buffer, grad
