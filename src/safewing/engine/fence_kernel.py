"""The geofence rows of the compiled engine: the regions as flat arrays and one aircraft's rows.

:func:`pack` turns a filter's :class:`~safewing.barriers.geofence.GeofenceBarrier` regions into
the flat arrays the kernel reads (once per engine); :func:`fence_rows` writes one aircraft's
static rows ``A u >= b`` after its pair rows, as :func:`safewing.filters.geofence_rows.geofence_rows`
builds them: region by region, each region's rows (a planar row with the ``- tau w`` zero-order-
hold term), then the region's planar rows again with ``+ tau w``, leaving out the rows that every
command of the actuator box meets. The same floating-point operations in the same order as the
reference (:mod:`safewing.barriers.geofence`), so the rows are the same bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Codes of ``kind`` and ``shape`` in the packed arrays.
KEEP_OUT, KEEP_IN = 0, 1
NO_SHAPE, CIRCLE, POLYGON = 0, 1, 2

# Floor under a distance in a gradient, m (safewing.barriers.geofence._TINY).
_TINY = 1e-12


def pack(geofences) -> tuple[tuple, tuple, int]:
    """The regions of ``geofences`` (a sequence of GeofenceBarrier) as the kernel's arrays.

    Returns
    -------
    arrays : tuple of ndarray
        :func:`pack_regions` of the regions, with each barrier's ``buffer_m``.
    settings : tuple of float
        ``(r, speed, turn_rate, omega_max)``: the shared evading turn (signed radius, m; m/s;
        rad/s) and the turn-rate limit (rad/s).
    rows : int
        The most rows one aircraft can take (every region's, with the ZOH rows).
    """
    arrays = pack_regions([fence.region for fence in geofences], [fence.buffer_m for fence in geofences])
    most = sum(2 * fence.row_count for fence in geofences)
    first = geofences[0] if len(geofences) else None
    settings = (
        (float(first.radius), float(first.speed), float(first.turn_rate), float(first.limits.omega_max))
        if first is not None
        else (1.0, 0.0, 0.0, 0.0)
    )
    return arrays, settings, most


def pack_regions(regions, buffers=None) -> tuple:
    """Regions (a sequence of :class:`~safewing.barriers.geofence.Region`) as flat arrays.

    ``(kind, shape, center (R, 2), radius, bounds (R, 2), levels (R, 2), buffer, edge_first
    (R + 1,), start, direction, normals (E, 2), offsets, squared (E,))``: ``bounds[g] = (has
    floor, has ceiling)``, ``levels[g] = (floor, ceiling)``, ``buffer`` the robustness buffers
    (``buffers``, default 0), and the edges of polygon ``g`` are ``edge_first[g]:edge_first[g + 1]``
    (counter-clockwise, the region's own edge arrays).
    """
    count = len(regions)
    kind = np.zeros(count, dtype=np.int64)
    shape = np.zeros(count, dtype=np.int64)
    center = np.zeros((count, 2))
    radius = np.zeros(count)
    bounds = np.zeros((count, 2), dtype=np.bool_)
    levels = np.zeros((count, 2))
    buffer = np.zeros(count) if buffers is None else np.array(buffers, dtype=np.float64).reshape(count)
    edge_first = np.zeros(count + 1, dtype=np.int64)
    columns: list[list[np.ndarray]] = [[], [], [], [], []]
    for g, region in enumerate(regions):
        kind[g] = KEEP_IN if region.kind == "keep_in" else KEEP_OUT
        shape[g] = {None: NO_SHAPE, "circle": CIRCLE, "polygon": POLYGON}[region.shape]
        if region.shape == "circle":
            center[g] = region.center
            radius[g] = region.radius
        for column, level in enumerate((region.floor, region.ceiling)):
            if level is not None:
                bounds[g, column] = True
                levels[g, column] = level
        start, _, normals, offsets, direction, squared = region._edge_arrays
        for column, array in enumerate((start, direction, normals, offsets, squared)):
            columns[column].append(array)
        edge_first[g + 1] = edge_first[g] + len(start)
    planes = [np.ascontiguousarray(np.concatenate(c) if c else np.empty(0), dtype=np.float64) for c in columns]
    start, direction, normals = (plane.reshape(-1, 2) for plane in planes[:3])
    return (kind, shape, center, radius, bounds, levels, buffer, edge_first, start, direction, normals, planes[3],
            planes[4])  # fmt: skip


def empty() -> tuple[tuple, tuple, int]:
    """No region (:func:`pack` of an empty sequence)."""
    return pack(())


@numba.njit(cache=True, inline="always")
def _emit(a0, a1, a2, bound, lo, hi, rows_a, rows_b, slot, limit):
    """Write the row ``a . u >= bound`` at ``slot`` when some command of the box breaks it;
    returns 1 if kept (written only below ``limit``), else 0."""
    reach = min(a0 * lo[0], a0 * hi[0]) + min(a1 * lo[1], a1 * hi[1]) + min(a2 * lo[2], a2 * hi[2])
    if not reach < bound:
        return 0
    if slot < limit:
        rows_a[slot, 0] = a0
        rows_a[slot, 1] = a1
        rows_a[slot, 2] = a2
        rows_b[slot] = bound
    return 1


@numba.njit(cache=True)
def fence_rows(px, py, pz, sin, cos, arrays, settings, dt, cubic, gain, lo, hi, scratch, rows_a, rows_b, slot, limit):
    """One aircraft's static rows at ``rows_a[slot:]``, ``rows_b[slot:]`` (see the module docstring).

    ``px, py, pz`` its position, ``sin, cos`` those of its heading; ``arrays, settings`` from
    :func:`pack`; ``dt`` the filter's held step (0: no ZOH rows); ``cubic, gain`` the class-K
    function; ``lo, hi`` the box; ``scratch`` a (K, 6) float array with K at least the most rows
    of one region. Rows are written only below ``limit``. Returns how many rows were kept.
    """
    kind, shape, center, radius, bounds, levels, buffer, edge_first, start, direction, normals, offsets, squared = (
        arrays
    )
    r, speed, turn_rate, omega_max = settings
    rho = abs(r)
    c0 = px - r * sin
    c1 = py + r * cos
    spread = hi[0] + abs(r) * hi[1]  # the largest |s| in the box
    kept = 0
    for g in range(kind.shape[0]):
        b = buffer[g]
        n = 0  # the region's rows in scratch: h, gx, gy, gtheta, gz, tau
        if kind[g] == KEEP_IN:
            if shape[g] == POLYGON:
                for e in range(edge_first[g], edge_first[g + 1]):
                    n0 = normals[e, 0]
                    n1 = normals[e, 1]
                    inward = (c0 * n0 + c1 * n1) - offsets[e]
                    scratch[n, 0] = (inward - rho) - b
                    scratch[n, 1] = n0
                    scratch[n, 2] = n1
                    scratch[n, 3] = -r * (n0 * cos + n1 * sin)
                    scratch[n, 4] = 0.0
                    n += 1
            elif shape[g] == CIRCLE:
                off0 = c0 - center[g, 0]
                off1 = c1 - center[g, 1]
                distance = math.hypot(off0, off1)
                floor = max(distance, _TINY)
                gx = -off0 / floor
                gy = -off1 / floor
                scratch[n, 0] = ((radius[g] - distance) - rho) - b
                scratch[n, 1] = gx
                scratch[n, 2] = gy
                scratch[n, 3] = -r * (gx * cos + gy * sin)
                scratch[n, 4] = 0.0
                n += 1
            if bounds[g, 0]:
                scratch[n, 0] = (pz - levels[g, 0]) - b
                scratch[n, 1] = 0.0
                scratch[n, 2] = 0.0
                scratch[n, 3] = 0.0
                scratch[n, 4] = 1.0
                n += 1
            if bounds[g, 1]:
                scratch[n, 0] = (levels[g, 1] - pz) - b
                scratch[n, 1] = 0.0
                scratch[n, 2] = 0.0
                scratch[n, 3] = 0.0
                scratch[n, 4] = -1.0
                n += 1
        else:
            if shape[g] == CIRCLE:
                off0 = c0 - center[g, 0]
                off1 = c1 - center[g, 1]
                distance = math.hypot(off0, off1)
                floor = max(distance, _TINY)
                sd_x = -off0 / floor
                sd_y = -off1 / floor
                sd = radius[g] - distance
                outside = (radius[g] - sd) - rho
                value = (abs(outside) - radius[g]) - b
                gx = -sd_x if outside >= 0.0 else sd_x
                gy = -sd_y if outside >= 0.0 else sd_y
            else:  # a convex polygon: Region.planar_signed_distance
                inner = np.inf
                which = -1
                outer = np.inf
                gap0 = 0.0
                gap1 = 0.0
                for e in range(edge_first[g], edge_first[g + 1]):
                    inward = (c0 * normals[e, 0] + c1 * normals[e, 1]) - offsets[e]
                    if which < 0 or inward < inner:
                        inner = inward
                        which = e
                    rel0 = c0 - start[e, 0]
                    rel1 = c1 - start[e, 1]
                    t = (rel0 * direction[e, 0] + rel1 * direction[e, 1]) / squared[e]
                    t = t if t > 0.0 else 0.0  # np.clip's order: the max, then the min
                    t = t if t < 1.0 else 1.0
                    e0 = c0 - (start[e, 0] + t * direction[e, 0])
                    e1 = c1 - (start[e, 1] + t * direction[e, 1])
                    d = math.hypot(e0, e1)
                    if e == edge_first[g] or d < outer:
                        outer = d
                        gap0 = e0
                        gap1 = e1
                if inner >= 0.0:
                    sd = inner
                    sd_x = normals[which, 0]
                    sd_y = normals[which, 1]
                else:
                    sd = -outer
                    floor = max(outer, _TINY)
                    sd_x = -gap0 / floor
                    sd_y = -gap1 / floor
                value = (-sd - rho) - b
                gx = -sd_x
                gy = -sd_y
            gtheta = -r * (gx * cos + gy * sin)
            gz = 0.0
            for column in (1, 0):  # the ceiling's piece first, then the floor's (as the reference)
                if bounds[g, column]:
                    sign = 1.0 if column == 1 else -1.0
                    piece = sign * (pz - levels[g, column]) - b
                    if piece > value:
                        value = piece
                        gx = 0.0
                        gy = 0.0
                        gtheta = 0.0
                        gz = sign
            scratch[0, 0] = value
            scratch[0, 1] = gx
            scratch[0, 2] = gy
            scratch[0, 3] = gtheta
            scratch[0, 4] = gz
            n = 1
        # ZOH coefficients (GeofenceBarrier.zoh_coefficients): the curvature term on row 0 of a circle.
        for q in range(n):
            scratch[q, 5] = 0.5 * dt * omega_max
        if dt > 0.0 and shape[g] == CIRCLE:
            distance = math.hypot(c0 - center[g, 0], c1 - center[g, 1])
            concave = distance < rho if kind[g] == KEEP_OUT else True
            kappa = 1.0 / max(distance, _TINY) if concave else 0.0
            scratch[0, 5] = scratch[0, 5] + 0.5 * dt * kappa * spread
        # The rows (L_g h = [h_px cos + h_py sin, h_theta, h_pz]), then the planar ones' + tau w twins.
        for q in range(n):
            h = scratch[q, 0]
            a0 = scratch[q, 1] * cos + scratch[q, 2] * sin
            a1 = scratch[q, 3]
            a2 = scratch[q, 4]
            alpha = gain * (h * h * h) if cubic else gain * h
            bound = (a0 * speed + a1 * turn_rate + a2 * 0.0) - alpha
            scratch[q, 0] = bound
            if dt > 0.0 and a2 == 0.0:
                tau = scratch[q, 5]
                a0 = a0 - tau * 1.0
                a1 = a1 - tau * -r
                a2 = a2 - tau * 0.0
            kept += _emit(a0, a1, a2, bound, lo, hi, rows_a, rows_b, slot + kept, limit)
        if dt > 0.0:
            for q in range(n):
                if scratch[q, 4] != 0.0:
                    continue
                tau = scratch[q, 5]
                a0 = (scratch[q, 1] * cos + scratch[q, 2] * sin) + tau * 1.0
                a1 = scratch[q, 3] + tau * -r
                a2 = scratch[q, 4] + tau * 0.0
                kept += _emit(a0, a1, a2, scratch[q, 0], lo, hi, rows_a, rows_b, slot + kept, limit)
    return kept


@numba.njit(cache=True)
def _clearance(x, y, z, g, arrays):
    """:meth:`safewing.barriers.geofence.Region.clearance` of the point ``(x, y, z)`` to region ``g``
    (the same operations: the planar signed distance, then the altitude faces)."""
    kind, shape, center, radius, bounds, levels, _, edge_first, start, direction, normals, offsets, squared = arrays
    sd = np.inf
    if shape[g] == CIRCLE:
        sd = radius[g] - math.hypot(x - center[g, 0], y - center[g, 1])
    elif shape[g] == POLYGON:
        inner = np.inf
        outer = np.inf
        first = True
        for e in range(edge_first[g], edge_first[g + 1]):
            inward = (x * normals[e, 0] + y * normals[e, 1]) - offsets[e]
            t = ((x - start[e, 0]) * direction[e, 0] + (y - start[e, 1]) * direction[e, 1]) / squared[e]
            t = t if t > 0.0 else 0.0
            t = t if t < 1.0 else 1.0
            d = math.hypot(x - (start[e, 0] + t * direction[e, 0]), y - (start[e, 1] + t * direction[e, 1]))
            if first or inward < inner:
                inner = inward
            if first or d < outer:
                outer = d
            first = False
        sd = inner if inner >= 0.0 else -outer
    low = z - levels[g, 0] if bounds[g, 0] else np.inf
    high = levels[g, 1] - z if bounds[g, 1] else np.inf
    if kind[g] == KEEP_IN:
        return min(sd, min(low, high))
    return max(-sd, max(-low, -high))


@numba.njit(cache=True)
def clearances(points, arrays):
    """Every point's clearance to every region, (M, R), m (``points`` (M, 3): ``x, y, z``)."""
    out = np.empty((points.shape[0], arrays[0].shape[0]))
    for m in range(points.shape[0]):
        for g in range(arrays[0].shape[0]):
            out[m, g] = _clearance(points[m, 0], points[m, 1], points[m, 2], g, arrays)
    return out


@numba.njit(cache=True)
def record_clearances(states, ids, world, arrays, violations, closest):
    """The GeofenceRecorder's step: for the aircraft ``ids`` (their ``states`` rows ``[px, py,
    theta, pz]``, world ``world[id]``), ``violations[w] += 1`` for each with a negative clearance
    to some region and ``closest[w, g]`` lowered to each clearance (in place)."""
    for m in range(ids.shape[0]):
        i = ids[m]
        w = world[i]
        broken = False
        for g in range(arrays[0].shape[0]):
            value = _clearance(states[i, 0], states[i, 1], states[i, 3], g, arrays)
            if value < 0.0:
                broken = True
            if value < closest[w, g]:
                closest[w, g] = value
        if broken:
            violations[w] += 1
