r"""The nominal controllers of a scenario, compiled (numba): one call per step for the whole chain.

:func:`safewing.scenarios.build.build_controller` stacks the product's nominal as
``AltitudeLayers(Arrive(GoAround(CruiseSpeeds(PointController or HeadingController))))`` (each
wrapper present when its key asks for it). In numpy each layer is a dozen array operations and
recomputes the aircraft-frame goal; here one loop over the aircraft does the whole stack, the same
arithmetic in the same order, so the commands are the same bits as the numpy code
(:mod:`safewing.controllers` keeps it as ``reference``, the oracle of the tests). The controllers
call :func:`nominal_commands` themselves (``controller(t, states, goals)``); nothing else needs to.

What stays in numpy: ``arctan2``. numpy's float64 ``arctan2`` is its own vectorised routine and
differs from the C library's ``atan2`` (which numba calls) by one unit in the last place in about
8 % of arguments on this project's machine, so the bearings (the layer sectors, the heading
controller's heading error) are computed by numpy and handed in. ``sin``, ``cos``, ``sqrt`` and
``hypot`` are the C library's in both (checked bit for bit over millions of arguments), and
``floor`` and the clip follow numpy's definitions below.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["HEADING", "POINT", "chain_command", "nominal_commands", "settled_sector"]

#: The base controller of a chain: :class:`~safewing.controllers.PointController` or
#: :class:`~safewing.controllers.HeadingController`.
POINT, HEADING = 0, 1


@numba.njit(cache=True, inline="always")
def _clip(value, lower, upper):
    """``numpy.clip`` of one float: its loop's ``min(max(value, lower), upper)`` with
    ``max(a, b) = a if isnan(a) or a > b else b`` (a tie gives the bound: clip(-0.0, 0.0, ...) is
    +0.0) and the same for ``min``."""
    value = value if math.isnan(value) or value > lower else lower
    return value if math.isnan(value) or value < upper else upper


@numba.njit(cache=True, inline="always")
def _beyond(dx, dy, distance):
    """``hypot(dx, dy) > distance``, decided as the C library's ``hypot`` decides it.

    The sum of squares settles it outside a band of relative width 1e-9 around ``distance^2``:
    ``hypot`` is within an ulp of the true length and the sum within a few ulps of its square
    (both in the normal range), so outside the band they agree; inside it, or out of that range,
    ``hypot`` itself decides (5x faster than calling it for every aircraft).
    """
    square = dx * dx + dy * dy
    limit = distance * distance
    if 1e-200 < square < 1e200 and 1e-200 < limit < 1e200:
        if square > limit * (1.0 + 1e-9):
            return True
        if square < limit * (1.0 - 1e-9):
            return False
    return math.hypot(dx, dy) > distance


@numba.njit(cache=True, inline="always")
def _sector(bearing, sectors):
    """``floor((b + pi) / (2 pi) sectors) mod sectors`` as numpy computes it (a float).

    For a bearing in ``[-pi, pi]`` the floor is one of ``0, ..., sectors``, whose remainder is
    itself (a zero +0.0, as numpy's) or +0.0; other values take the general (slower) float
    remainder.
    """
    sector = np.floor((bearing + math.pi) / (2.0 * math.pi) * sectors)
    if 0.0 <= sector < sectors:
        return sector + 0.0
    if sector == sectors:
        return 0.0
    return sector % sectors


@numba.njit(cache=True, inline="always")
def _layer_goal_z(goal_z, dx, dy, bearing, spacing, sectors, handover):
    """The altitude :class:`~safewing.controllers.AltitudeLayers` hands on: ``z_g + spacing (s + 1)``
    beyond ``handover`` (``s`` the bearing's sector), ``z_g + 0`` inside."""
    return goal_z + (spacing * (_sector(bearing, sectors) + 1.0) if _beyond(dx, dy, handover) else 0.0)


@numba.njit(cache=True, inline="always")
def _go_around(speed, omega, ahead, left, v_min, v_max, omega_max):
    """:class:`~safewing.controllers.GoAround`: 0 turn while the goal is strictly inside the
    turning circle on its side."""
    radius = _clip(speed, v_min, v_max) / omega_max
    gap = abs(left) - radius
    return 0.0 if ahead * ahead + gap * gap < radius * radius else omega


@numba.njit(cache=True, inline="always")
def _arrive(speed, omega, ahead, left, v_min, v_max, omega_max):
    """:class:`~safewing.controllers.Arrive`: 0 inside the turning circle, else at least the arc's
    turn rate toward the goal (``omega_max`` when it is behind); unchanged at the goal itself."""
    square = ahead * ahead + left * left
    if not square > 0.0:  # at the goal (d = 0), or NaN: the wrapped command is left alone
        return omega
    speed = _clip(speed, v_min, v_max)
    if square < 2.0 * (speed / omega_max) * abs(left):
        return 0.0
    side = -1.0 if left < 0.0 else 1.0
    need = 2.0 * speed * abs(left) / square if ahead > 0.0 else omega_max
    return side * need if side * omega < need else omega


@numba.njit(cache=True, inline="always")
def chain_command(
    theta, z, dx, dy, goal_z, bearing, error, kind, gain, offset, speed, cruise, own_speed, cap, go_around,
    go_limits, arrive, arrive_limits, layers, spacing, sectors, handover,
):  # fmt: skip
    """``(v, omega, zeta)`` of one aircraft (heading ``theta``, altitude ``z``, goal offset ``dx,
    dy`` and goal altitude ``goal_z``) under a chain (:func:`nominal_commands`' parameters, the
    aircraft's own ``bearing``, ``error`` and cruise speed ``own_speed``)."""
    if layers:
        goal_z = _layer_goal_z(goal_z, dx, dy, bearing, spacing, sectors, handover)
    c, s = math.cos(theta), math.sin(theta)
    if kind == POINT:  # d = k (goal - p) in the aircraft's frame, the look-ahead offset l
        px, py = gain * dx, gain * dy
        v = c * px + s * py
        omega = (-s * px + c * py) / offset
    else:
        v = speed
        omega = gain * error
    zeta = gain * (goal_z - z)
    if cruise:
        v = (v if v <= own_speed or math.isnan(v) else own_speed) if cap else own_speed
    if go_around or arrive:
        ahead, left = c * dx + s * dy, -s * dx + c * dy
        if go_around:
            omega = _go_around(v, omega, ahead, left, go_limits[0], go_limits[1], go_limits[2])
        if arrive:
            omega = _arrive(v, omega, ahead, left, arrive_limits[0], arrive_limits[1], arrive_limits[2])
    return v, omega, zeta


@numba.njit(cache=True, inline="always")
def settled_sector(dx, dy, bearing, sectors, handover):
    """Whether numpy's ``arctan2(dy, dx)`` gives the layer :func:`chain_command` takes from
    ``bearing`` (the C library's ``atan2(dy, dx)``, which numba calls).

    The two differ by at most one unit in the last place (measured over millions of arguments)
    and agree exactly on an axis (``dx`` or ``dy`` zero). The sector is a monotone function of the
    bearing (each floating-point operation of ``_sector`` is), so when the bearings 64 units
    in the last place either side give one sector, numpy's gives it too. Inside the handover the
    sector is not read.
    """
    if dx == 0.0 or dy == 0.0 or not _beyond(dx, dy, handover):
        return True
    margin = max(abs(bearing) * 2.0**-46, 1e-300)
    return _sector(bearing - margin, sectors) == _sector(bearing + margin, sectors)


@numba.njit(cache=True)
def nominal_commands(
    states, goals, bearing, error, kind, gain, offset, speed, cruise, speeds, cap, go_around, go_limits, arrive,
    arrive_limits, layers, spacing, sectors, handover, out,
):  # fmt: skip
    """The commands ``u_hat`` of a chain into ``out`` (N, 3), in place.

    ``states`` (N, 4) and ``goals`` (N, 3) are C-contiguous float64; ``bearing`` (N,) is numpy's
    ``arctan2(y_g - y, x_g - x)`` (read when ``layers``), ``error`` (N,) the heading controller's
    heading error (read when ``kind == HEADING``). The base controller (``kind``: ``gain``,
    ``offset`` of the point controller, ``speed`` of the heading controller), then
    :class:`~safewing.controllers.CruiseSpeeds` when ``cruise`` (``speeds`` (N,), ``cap``), then
    :class:`~safewing.controllers.GoAround` when ``go_around`` and
    :class:`~safewing.controllers.Arrive` when ``arrive`` (their limits ``[v_min, v_max,
    omega_max]``), all on the goals of :class:`~safewing.controllers.AltitudeLayers` when
    ``layers`` (``spacing``, ``sectors``, ``handover``).
    """
    for i in range(states.shape[0]):
        v, omega, zeta = chain_command(
            states[i, 2], states[i, 3], goals[i, 0] - states[i, 0], goals[i, 1] - states[i, 1], goals[i, 2],
            bearing[i] if layers else 0.0, error[i] if kind == HEADING else 0.0, kind, gain, offset, speed, cruise,
            speeds[i] if cruise else 0.0, cap, go_around, go_limits, arrive, arrive_limits, layers, spacing, sectors,
            handover,
        )  # fmt: skip
        out[i, 0] = v
        out[i, 1] = omega
        out[i, 2] = zeta
