r"""The static rows of the safety filter: one set per aircraft and geofence, local (no split).

For aircraft ``i`` and a row ``h_g`` of a region's :class:`~safewing.barriers.geofence.GeofenceBarrier`
(``a_g = L_{g_i} h_g``), the continuous-time condition is ``a_g . u_i >= a_g . gamma_i - alpha(h_g)``,
the pair rows' form with the whole slack (the row belongs to one aircraft). A planar row depends
on the state only through the evading circle's centre ``c``, so ``a_g = g [1, -r, 0]`` and
``a_g . u = g s`` with ``s = v - r omega`` (0 at ``gamma``). Over one held step the row's value
changes by ``dt a_g . u + e`` with ``|e| <= tau dt |s|`` (the one-step zero-order-hold error,
:meth:`~safewing.barriers.geofence.GeofenceBarrier.zoh_coefficients`); the filter takes the bound
in linear form, as two rows

.. math::  (a_g \mp \tau w) \cdot u \ge a_g \cdot \gamma_i - \alpha(h_g), \qquad w = [1, -r, 0],

so that ``h_g(x_{k+1}) >= h_g(x_k) - dt alpha(h_g(x_k))`` holds for the held step itself, not only
in the limit. At ``u = gamma`` (``w . gamma = 0``) both rows reduce to ``alpha(h_g) >= 0``: the
shared manoeuvre still meets every geofence row and every pair row at once (docs/math.md,
"Geofences"). An altitude row (``a_g = [0, 0, +-1]``) is exact under the hold and stays one row.

Rows that every command of the actuator box meets (``min over the box of A u >= b``) cannot bind
and are left out: the QP's answer is the same, and far from every region an aircraft has none.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..barriers.geofence import GeofenceBarrier
from .rows import SplitRows


@dataclass(frozen=True)
class GeofenceRows:
    """The static rows kept at one step (G rows), before they join the pair rows.

    Attributes
    ----------
    owner : ndarray (G,) int64
        The aircraft of each row.
    region : ndarray (G,) int64
        Index of the region (into the filter's ``geofences``).
    h : ndarray (G,)
        The row's barrier value, m.
    A : ndarray (G, 3)
    b : ndarray (G,)
        The rows ``A u >= b`` (the two ZOH rows of a planar piece are two entries).
    gamma : ndarray (G, 3)
        The evading manoeuvre of the row's aircraft.
    """

    owner: np.ndarray
    region: np.ndarray
    h: np.ndarray
    A: np.ndarray
    b: np.ndarray
    gamma: np.ndarray

    @classmethod
    def empty(cls) -> GeofenceRows:
        """No row."""
        none = np.empty((0, 3))
        return cls(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0), none, np.empty(0), none)


def geofence_rows(
    barriers: Sequence[GeofenceBarrier],
    alpha,
    states: np.ndarray,
    owners: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    dt: float,
) -> GeofenceRows:
    """Every static row of the aircraft ``owners`` that some command of the box could break.

    Parameters
    ----------
    barriers : sequence of GeofenceBarrier
    alpha : safewing.alpha.ClassK
    states : ndarray (N, 4)
    owners : ndarray (M,) int64
        The aircraft that take geofence rows (cooperative, in the airspace).
    lower, upper : ndarray (3,)
        The actuator box.
    dt : float
        The held step, s (0: the continuous-time rows, no ZOH term).
    """
    if not len(barriers) or not len(owners):
        return GeofenceRows.empty()
    x = states[owners]
    cos, sin = np.cos(x[:, 2]), np.sin(x[:, 2])
    parts: list[tuple[np.ndarray, ...]] = []
    for index, barrier in enumerate(barriers):
        h, grad, centres = barrier.evaluate(x)  # (M, K), (M, K, 4), (M, 2)
        rows = h.shape[1]
        # L_g h = [h_px cos + h_py sin, h_theta, h_pz] (lie_derivative of one vehicle)
        lie = np.empty((len(x), rows, 3))
        lie[..., 0] = grad[..., 0] * cos[:, None] + grad[..., 1] * sin[:, None]
        lie[..., 1] = grad[..., 2]
        lie[..., 2] = grad[..., 3]
        a = lie.reshape(-1, 3)
        flat_h = h.reshape(-1)
        gamma = np.broadcast_to(np.array([barrier.speed, barrier.turn_rate, 0.0]), a.shape)
        # Elementwise, not a matrix product (BLAS may fuse the products): the compiled engine's
        # operations (safewing.engine.fence_kernel).
        bound = (a[:, 0] * barrier.speed + a[:, 1] * barrier.turn_rate + a[:, 2] * 0.0) - alpha(flat_h)
        owner = np.repeat(owners, rows)
        planar = grad.reshape(-1, 4)[:, 3] == 0.0
        if dt > 0.0 and planar.any():
            spread = float(upper[0] + abs(barrier.radius) * upper[1])  # the largest |s| in the box
            tau = barrier.zoh_coefficients(x, dt, spread, centres).reshape(-1)
            w = np.array([1.0, -barrier.radius, 0.0])
            tightened = a[planar] + tau[planar, None] * w
            a = np.concatenate([np.where(planar[:, None], a - tau[:, None] * w, a), tightened])
            bound = np.concatenate([bound, bound[planar]])
            owner = np.concatenate([owner, owner[planar]])
            flat_h = np.concatenate([flat_h, flat_h[planar]])
            gamma = np.broadcast_to(gamma[0], a.shape)
        region = np.full(len(owner), index, dtype=np.int64)
        parts.append((owner, region, flat_h, a, bound, gamma))
    owner, region, h, a, bound, gamma = (np.concatenate(items) for items in zip(*parts, strict=True))
    # Keep the rows some command of the box breaks: min over the box of A u < b.
    least = np.minimum(a * lower, a * upper)
    reach = least[:, 0] + least[:, 1] + least[:, 2]
    keep = reach < bound
    return GeofenceRows(owner[keep], region[keep], h[keep], a[keep], bound[keep], gamma[keep])


def merge_rows(pair_rows: SplitRows, static: GeofenceRows, count: int) -> SplitRows:
    """The pair rows and the static rows packed together by owner (pair rows first).

    A static row has ``neighbour = -1 - region`` and ``pair_index = -1``.
    """
    if not len(static.owner):
        return pair_rows
    owner = np.concatenate([pair_rows.owner, static.owner])
    neighbour = np.concatenate([pair_rows.neighbour, -1 - static.region])
    pair_index = np.concatenate([pair_rows.pair_index, np.full(len(static.owner), -1, dtype=np.int64)])
    A = np.concatenate([pair_rows.A, static.A])
    b = np.concatenate([pair_rows.b, static.b])
    order = np.argsort(owner, kind="stable")
    row_start = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(np.bincount(owner, minlength=count), out=row_start[1:])
    return SplitRows(A[order], b[order], row_start, owner[order], neighbour[order], pair_index[order])
