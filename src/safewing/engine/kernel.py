r"""The compiled step: one numba call advances every aircraft of every world by one step.

The kernel reproduces, operation for operation, the reference pipeline of
:class:`safewing.filters.SafetyFilter` (decentralised mode) followed by
:func:`safewing.dynamics.step`:

1. nominal commands clipped into the box when ``clip_nominal``;
2. sensing: every pair of the same world with 3-D distance ``<= R`` (a cell list of cells at
   least ``R`` wide, built per world, so the search stays linear at fixed density; every pair
   of the world when ``R`` is infinite);
3. per sensed pair ``(i, j)``, ``i < j``, in lexicographic order: ``h_turn`` (with ``eps``,
   ``sigma``, ``margin``, ``direction``) and its gradient in closed form
   (:mod:`safewing.barriers.turn`), the band ``psi`` of h~ when sensor compatible
   (:mod:`safewing.barriers.sensor_compatible`), the Lie derivatives ``a_ij``, ``a_ji``,
   ``alpha(h)`` and the two split rows ``a . u >= a . gamma - s / 2``
   (:mod:`safewing.filters.rows`), each owner's rows in neighbour-id order, then (with
   geofences) the aircraft's own static rows (:mod:`safewing.engine.fence_kernel`, the order of
   :func:`safewing.filters.geofence_rows.merge_rows`);
4. the batched QP through ``safewing.filters.qp_kernel._solve_batch_kernel`` (scaled inputs for
   ``weights = "range"``), then the filter's statuses, fallback to ``gamma`` (or, with
   ``recover``, :func:`safewing.filters.recovery.recover_one`) and the row check at the command
   flown (tolerance 1e-7);
5. exact zero-order-hold integration;
6. metrics: the smallest 3-D distance of every world (exact: from the pairs the cell list
   finds, and, for a world where no pair is within reach, by brute force or a ring search of
   the same grid), the smallest barrier value of every world, and the pairs closer than a
   given distance.

Aircraft of different worlds never sense each other.

Everything is a pure function of the inputs; scratch buffers are passed in and may be too
small, in which case the kernel reports the size it needs and writes nothing meaningful (the
caller grows them and calls again).

The kernel has two builds of the same code: :func:`advance` (serial) and
``advance_fenced_parallel`` (``parallel=True``). Its loops are written as ``numba.prange`` over
independent aircraft, pairs or chunks (no shared writes; reductions are done serially
afterwards), so both builds give the same bits (tested). The parallel build compiles in
roughly 15-40 s the first time (then it is cached) and costs some microseconds per call to
start its threads, so :class:`~safewing.engine.CompiledEngine` uses it only for large fleets.
"""

from __future__ import annotations

import math
import types

import numba
import numpy as np

from ..barriers.turn import _GAP_FLOOR, _TINY
from ..filters.qp import INFEASIBLE as QP_INFEASIBLE
from ..filters.qp import MAXITER as QP_MAXITER
from ..filters.qp import UNCONSTRAINED as QP_UNCONSTRAINED
from ..filters.qp_kernel import _solve_batch_kernel
from ..filters.recovery import recover_one
from ..filters.safety_filter import _ROW_TOL, FALLBACK, INFEASIBLE, OPTIMAL, RECOVERY, UNCONSTRAINED
from .fence_kernel import fence_rows

#: Kernel return codes.
OK = 0
NEIGHBOUR_OVERFLOW = 1
CLOSE_OVERFLOW = 2
GAMMA_MISMATCH = 3

_QP_TOL = 1e-9  # solve_batch's default
_CELL_SLACK = 1.0 + 1e-9  # cells a hair wider than the reach: a pair within reach is never two cells apart
_BRUTE_FORCE = 64  # worlds up to this size get the brute-force nearest distance
_SINC_EPS = np.finfo(np.float64).eps  # np.sinc's guard at 0


@numba.njit(cache=True)
def _world_members(world, n_worlds, world_start, world_members):
    """Counting sort of the aircraft by world (stable: ascending ids inside a world)."""
    count = world.shape[0]
    for w in range(n_worlds + 1):
        world_start[w] = 0
    for i in range(count):
        world_start[world[i] + 1] += 1
    for w in range(n_worlds):
        world_start[w + 1] += world_start[w]
    fill = world_start[:n_worlds].copy()
    for i in range(count):
        w = world[i]
        world_members[fill[w]] = i
        fill[w] += 1


@numba.njit(cache=True)
def _build_grid(states, world_start, world_members, reach, cell_size, dims, origin, cell_offset, cell_of):
    """Per-world grids of cells at least ``reach`` wide; returns the total number of cells.

    A world's cells grow (by 1.25x steps) until it has at most ``2 n_w + 27`` of them, so a
    sparse world never costs more cells than aircraft.
    """
    n_worlds = world_start.shape[0] - 1
    cell_offset[0] = 0
    low = np.empty(3)
    high = np.empty(3)
    for w in range(n_worlds):
        begin = world_start[w]
        end = world_start[w + 1]
        for d in range(3):
            low[d] = np.inf if end > begin else 0.0
            high[d] = -np.inf if end > begin else 0.0
        for m in range(begin, end):
            i = world_members[m]
            for d in range(3):
                value = states[i, 0] if d == 0 else (states[i, 1] if d == 1 else states[i, 3])
                if value < low[d]:
                    low[d] = value
                if value > high[d]:
                    high[d] = value
        size = reach * _CELL_SLACK
        cap = 2.0 * (end - begin) + 27.0
        while True:
            total = 1.0
            for d in range(3):
                total *= math.floor((high[d] - low[d]) / size) + 1.0
            if total <= cap:
                break
            size *= 1.25
        cell_size[w] = size
        for d in range(3):
            origin[w, d] = low[d]
            dims[w, d] = int(math.floor((high[d] - low[d]) / size)) + 1
        cell_offset[w + 1] = cell_offset[w] + dims[w, 0] * dims[w, 1] * dims[w, 2]
        for m in range(begin, end):
            i = world_members[m]
            cx = min(int(math.floor((states[i, 0] - low[0]) / size)), dims[w, 0] - 1)
            cy = min(int(math.floor((states[i, 1] - low[1]) / size)), dims[w, 1] - 1)
            cz = min(int(math.floor((states[i, 3] - low[2]) / size)), dims[w, 2] - 1)
            cell_of[i, 0] = cx
            cell_of[i, 1] = cy
            cell_of[i, 2] = cz
    return cell_offset[n_worlds]


@numba.njit(cache=True)
def _cell_index(w, cx, cy, cz, dims, cell_offset):
    return cell_offset[w] + (cx * dims[w, 1] + cy) * dims[w, 2] + cz


@numba.njit(cache=True)
def _nearest_ring(pos, perm, w, world_first, cell_size, dims, cell_offset, cell_of, cell_start):
    """Smallest squared distance of world ``w`` by a ring search of its grid (exact).

    ``pos`` holds the positions in the layout order (``perm[k]`` is the aircraft id).
    """
    best = np.inf
    size = cell_size[w]
    extent = max(dims[w, 0], max(dims[w, 1], dims[w, 2]))
    for k in range(world_first[w], world_first[w + 1]):
        i = perm[k]
        cx, cy, cz = cell_of[i, 0], cell_of[i, 1], cell_of[i, 2]
        for ring in range(extent + 1):
            if ring >= 1 and ((ring - 1) * size) ** 2 >= best:
                break
            for ax in range(max(cx - ring, 0), min(cx + ring, dims[w, 0] - 1) + 1):
                for ay in range(max(cy - ring, 0), min(cy + ring, dims[w, 1] - 1) + 1):
                    for az in range(max(cz - ring, 0), min(cz + ring, dims[w, 2] - 1) + 1):
                        if max(abs(ax - cx), max(abs(ay - cy), abs(az - cz))) != ring:
                            continue
                        c = _cell_index(w, ax, ay, az, dims, cell_offset)
                        for l in range(cell_start[c], cell_start[c + 1]):
                            if l != k:
                                dx = pos[k, 0] - pos[l, 0]
                                dy = pos[k, 1] - pos[l, 1]
                                dz = pos[k, 2] - pos[l, 2]
                                d2 = dx * dx + dy * dy + dz * dz
                                if d2 < best:
                                    best = d2
    return best


@numba.njit(cache=True, inline="always")  # inlined in numba's IR: 12% of the pair loop
def _turn_pair(xs, one, other, s1, c1, s2, c2, r, sigma, delta, eps, d_safe, compatible, xi, beta, out, first, second):
    """h~ (or h_turn) of the pair of states ``xs[one]``, ``xs[other]`` and its Lie derivatives; the
    operations of barriers/turn.py.

    ``s1, c1, s2, c2`` are the sines and cosines of the two headings. Writes
    ``out[first] = a_ij``, ``out[second] = a_ji`` and returns ``h``. (Rows are passed by index,
    not as views: a view per pair costs its reference counting, 15% of the pair loop.)
    """
    sr = sigma * r
    db = (xs[one, 0] - sr * s1) - (xs[other, 0] - r * s2)
    dc = (xs[one, 1] + sr * c1) - (xs[other, 1] + r * c2)
    dz = xs[one, 3] - xs[other, 3]
    dtheta = xs[one, 2] - xs[other, 2]
    p = sigma * s1 - s2
    q = c2 - sigma * c1
    r2 = r**2
    two_r = 2.0 * r
    big_a = db * db + dc * dc + dz * dz + (1.0 + sigma**2) * r2 - 2.0 * sigma * r2 * math.cos(dtheta) - 2.0 * delta
    big_x = two_r * (db * p + dc * q) + delta * (s1 - c1)
    big_y = two_r * (db * q - dc * p) - delta * (s1 + c1)
    amplitude = math.sqrt(big_x * big_x + big_y * big_y + eps**2)
    gap = big_a - amplitude
    h = math.sqrt(max(gap, 0.0)) - d_safe
    if compatible and h >= xi:
        # The band's constant (most pairs in range): h~ = (1 + beta) xi / 2 and a zero gradient
        # (the slope-0 products below, up to the sign of a zero).
        for c in range(3):
            out[first, c] = 0.0
            out[second, c] = 0.0
        return 0.5 * (1.0 + beta) * xi

    db_t1 = -sigma * r * c1
    db_t2 = r * c2
    dc_t1 = -sigma * r * s1
    dc_t2 = r * s2
    p_t1 = sigma * c1
    p_t2 = -c2
    q_t1 = sigma * s1
    q_t2 = -s2
    sin_dtheta = 2.0 * sigma * r2 * math.sin(dtheta)

    safe_amplitude = max(amplitude, _TINY)
    root = 2.0 * math.sqrt(max(gap, _GAP_FLOOR))
    # Position components of vehicle 1 (vehicle 2's are their negatives, built the same way).
    two = 2.0
    ga0 = two * db
    ga1 = two * dc
    ga3 = two * dz
    gx0 = two_r * p
    gx1 = two_r * q
    gy0 = two_r * q
    gy1 = -2.0 * r * p
    m_two = -1.0 * 2.0
    m_two_r = m_two * r
    ha0 = m_two * db
    ha1 = m_two * dc
    ha3 = m_two * dz
    hx0 = m_two_r * p
    hx1 = m_two_r * q
    hy0 = m_two_r * q
    hy1 = (1.0 * 2.0) * r * p
    ga2 = 2.0 * db * db_t1 + 2.0 * dc * dc_t1 + sin_dtheta
    ga6 = 2.0 * db * db_t2 + 2.0 * dc * dc_t2 - sin_dtheta
    gx2 = two_r * (db_t1 * p + db * p_t1 + dc_t1 * q + dc * q_t1) + delta * (c1 + s1)
    gx6 = two_r * (db_t2 * p + db * p_t2 + dc_t2 * q + dc * q_t2)
    gy2 = two_r * (db_t1 * q + db * q_t1 - dc_t1 * p - dc * p_t1) - delta * (c1 - s1)
    gy6 = two_r * (db_t2 * q + db * q_t2 - dc_t2 * p - dc * p_t2)

    g0 = (ga0 - (big_x * gx0 + big_y * gy0) / safe_amplitude) / root
    g1 = (ga1 - (big_x * gx1 + big_y * gy1) / safe_amplitude) / root
    g2 = (ga2 - (big_x * gx2 + big_y * gy2) / safe_amplitude) / root
    g3 = (ga3 - (big_x * 0.0 + big_y * 0.0) / safe_amplitude) / root
    g4 = (ha0 - (big_x * hx0 + big_y * hy0) / safe_amplitude) / root
    g5 = (ha1 - (big_x * hx1 + big_y * hy1) / safe_amplitude) / root
    g6 = (ga6 - (big_x * gx6 + big_y * gy6) / safe_amplitude) / root
    g7 = (ha3 - (big_x * 0.0 + big_y * 0.0) / safe_amplitude) / root

    if compatible:
        if h <= beta * xi:
            slope = 1.0
        else:  # beta xi < h < xi (h >= xi returned above)
            slope = (xi - h) / ((1.0 - beta) * xi)
            h = 0.5 * (1.0 + beta) * xi - (xi - h) ** 2 / (2.0 * (1.0 - beta) * xi)
        g0 *= slope
        g1 *= slope
        g2 *= slope
        g3 *= slope
        g4 *= slope
        g5 *= slope
        g6 *= slope
        g7 *= slope
    out[first, 0] = g0 * c1 + g1 * s1
    out[first, 1] = g2
    out[first, 2] = g3
    out[second, 0] = g4 * c2 + g5 * s2
    out[second, 1] = g6
    out[second, 2] = g7
    return h


@numba.njit(cache=True)
def _sort_by_id(values, begin, end, ids):
    """Insertion sort of ``values[begin:end]`` by ``ids[values]`` (short lists)."""
    for a in range(begin + 1, end):
        value = values[a]
        key = ids[value]
        b = a - 1
        while b >= begin and ids[values[b]] > key:
            values[b + 1] = values[b]
            b -= 1
        values[b + 1] = value


@numba.njit(cache=True)
def advance(
    states, u_hat, dt, world, n_worlds,
    sensing_range, close_distance,
    r, sigma, delta, eps, d_safe, compatible, xi, beta,
    cubic, gain, speed, turn_rate, lo, hi, scaled, clip_nominal, recover,
    chunks, neighbours, rows_a, rows_b, qp_a, close_buffer,
):  # fmt: skip
    """Advance every aircraft one step without geofences (see the module docstring): the first
    eleven outputs of :func:`advance_fenced` with no region."""
    no_fence = (
        np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0),
        np.zeros((0, 2), dtype=np.bool_), np.zeros((0, 2)), np.zeros(0), np.zeros(1, dtype=np.int64),
        np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0),
    )  # fmt: skip
    code, needed, next_states, u, status, degree, pairs, h, min_barrier, min_separation, n_close, _, _ = (
        advance_fenced(
            states, u_hat, dt, world, n_worlds, sensing_range, close_distance, r, sigma, delta, eps, d_safe,
            compatible, xi, beta, cubic, gain, speed, turn_rate, lo, hi, scaled, clip_nominal, recover, chunks,
            neighbours, rows_a, rows_b, qp_a, close_buffer, no_fence, (1.0, 0.0, 0.0, 0.0), 0.0,
            np.zeros(0, dtype=np.bool_), 1,
        )
    )  # fmt: skip
    return (code, needed, next_states, u, status, degree, pairs, h, min_barrier, min_separation, n_close)


@numba.njit(cache=True)
def advance_fenced(
    states, u_hat, dt, world, n_worlds,
    sensing_range, close_distance,
    r, sigma, delta, eps, d_safe, compatible, xi, beta,
    cubic, gain, speed, turn_rate, lo, hi, scaled, clip_nominal, recover,
    chunks, neighbours, rows_a, rows_b, qp_a, close_buffer,
    fence, fence_settings, fence_dt, fenced, fence_most,
):  # fmt: skip
    """Advance every aircraft one step (see the module docstring).

    Parameters
    ----------
    states : ndarray (N, 4) float64
    u_hat : ndarray (N, 3) float64
    dt : float, s
    world : ndarray (N,) int64, values in ``[0, n_worlds)``
    n_worlds : int
    sensing_range : float, m (``inf``: every pair of a world)
    close_distance : float, m; pairs with a distance ``<= close_distance`` are listed
    r, sigma, delta, eps, d_safe : float
        The turn barrier: signed radius (m), speed ratio, delta (m^2), eps (m^2), D_s (m).
    compatible : bool; xi, beta : float
        The h~ band (ignored when not compatible).
    cubic : bool; gain : float
        ``alpha(h) = gain h^3`` or ``gain h``.
    speed, turn_rate : float
        The evading manoeuvre of vehicle 2 (vehicle 1 flies ``sigma speed``).
    lo, hi : ndarray (3,)
        The actuator box.
    scaled : bool
        ``weights = "range"`` (the QP in units of the box's span).
    clip_nominal : bool
    recover : bool
        ``fallback = "recover"``: an aircraft whose QP is infeasible flies
        :func:`safewing.filters.recovery.recover_one` (status ``RECOVERY``) instead of ``gamma``.
    chunks : int
        The aircraft (in the layout order) are cut into this many chunks, each searched and
        solved on its own (the loops are ``prange`` loops: compiled with ``parallel=True`` they
        run the chunks on several threads); each owns ``K / chunks`` rows of the scratch and
        ``C / chunks`` close pairs. The results do not depend on it.
    neighbours : ndarray (K,) int64; rows_a, qp_a : ndarray (K, 3); rows_b : ndarray (K,)
        Scratch for the neighbour lists and the rows.
    close_buffer : ndarray (C, 2) int64
        Scratch for the close pairs.
    fence, fence_settings : tuple
        The geofence regions and the shared evading turn (:func:`safewing.engine.fence_kernel.pack`;
        no region: no static row).
    fence_dt : float
        The filter's held step for the geofence rows' zero-order-hold term, s (0: none).
    fenced : ndarray (N,) bool
        The aircraft that take geofence rows (read only when there are regions).
    fence_most : int
        The most rows of one region (>= 1; scratch of :func:`~safewing.engine.fence_kernel.fence_rows`).

    Returns
    -------
    code : int
        ``OK``, ``NEIGHBOUR_OVERFLOW`` / ``CLOSE_OVERFLOW`` (``needed`` is the size
        a chunk needed: call again with at least ``chunks * needed``) or ``GAMMA_MISMATCH``
        (``needed`` is the aircraft whose manoeuvre differs between its pairs, as the reference
        filter reports it).
    needed : int
    next_states : (N, 4); u : (N, 3); status : (N,) int8; degree : (N,) int64
    pairs : (P, 2) int64; h : (P,)
    min_barrier, min_separation : (n_worlds,)
    n_close : int (the first ``n_close`` rows of ``close_buffer``, unordered)
    fence_rows : (N,) int64
        The geofence rows each aircraft kept (those some command of the box breaks).
    fence_active : (N,) bool
        Whether one of them is active at the solution (False when the aircraft flew the fallback).
    """
    count = states.shape[0]
    n_regions = fence[0].shape[0]
    fence_end = np.empty(count, dtype=np.int64)
    fence_rows_out = np.zeros(count, dtype=np.int64)
    fence_active = np.zeros(count, dtype=np.bool_)
    next_states = np.empty((count, 4))
    u = np.empty((count, 3))
    status = np.zeros(count, dtype=np.int8)
    degree = np.zeros(count, dtype=np.int64)
    min_barrier = np.full(n_worlds, np.inf)
    best = np.full(n_worlds, np.inf)
    empty_pairs = np.empty((0, 2), dtype=np.int64)
    empty_h = np.empty(0)

    # ---- layout: the aircraft in cell order ---------------------------------------------------
    # All the work below runs on "internal" indices k, the aircraft sorted by world and cell
    # (perm[k] is the aircraft id), so that neighbours sit close in memory. Every result that
    # depends on ids (the order of an owner's rows, which vehicle is first in a pair, the pair
    # list) is taken from the ids, so the layout changes no bit of the results.
    world_start = np.empty(n_worlds + 1, dtype=np.int64)
    world_members = np.empty(count, dtype=np.int64)
    _world_members(world, n_worlds, world_start, world_members)
    unlimited = not math.isfinite(sensing_range)
    range2 = sensing_range * sensing_range
    close2 = close_distance * close_distance
    reach = max(sensing_range, close_distance)
    cell_size = np.empty(n_worlds)
    dims = np.ones((n_worlds, 3), dtype=np.int64)
    origin = np.zeros((n_worlds, 3))
    cell_offset = np.zeros(n_worlds + 1, dtype=np.int64)
    cell_of = np.zeros((count, 3), dtype=np.int64)
    if unlimited:
        perm = world_members
        cell_start = np.zeros(1, dtype=np.int64)
    else:
        n_cells = _build_grid(states, world_start, world_members, reach, cell_size, dims, origin, cell_offset, cell_of)
        cell_start = np.zeros(n_cells + 1, dtype=np.int64)
        cell_id = np.empty(count, dtype=np.int64)
        for i in range(count):
            c = _cell_index(world[i], cell_of[i, 0], cell_of[i, 1], cell_of[i, 2], dims, cell_offset)
            cell_id[i] = c
            cell_start[c + 1] += 1
        for c in range(n_cells):
            cell_start[c + 1] += cell_start[c]
        fill = cell_start[:n_cells].copy()
        perm = np.empty(count, dtype=np.int64)
        for i in range(count):
            c = cell_id[i]
            perm[fill[c]] = i
            fill[c] += 1
    # Everything an aircraft's work reads is gathered into the layout once, and its outputs are
    # written in the layout and scattered to the ids at the end: reads and writes by id, spread
    # over the arrays at random in most fleets, cost 15-20% of a step at N = 1e5 when
    # interleaved with the work.
    pos = np.empty((count, 3))  # [px, py, pz] in the layout
    xs = np.empty((count, 4))  # the states in the layout
    sines = np.empty(count)
    cosines = np.empty(count)
    world_l = np.empty(count, dtype=np.int64)
    cell_l = np.empty((count, 3), dtype=np.int64)
    u_hat_l = np.empty((count, 3))
    for k in numba.prange(count):
        i = perm[k]
        world_l[k] = world[i]
        for d in range(3):
            cell_l[k, d] = cell_of[i, d]
            u_hat_l[k, d] = u_hat[i, d]
        for d in range(4):
            xs[k, d] = states[i, d]
        pos[k, 0] = xs[k, 0]
        pos[k, 1] = xs[k, 1]
        pos[k, 2] = xs[k, 3]
        sines[k] = math.sin(xs[k, 2])
        cosines[k] = math.cos(xs[k, 2])
    # Internal index range of each world (worlds are contiguous in the layout).
    world_first = np.empty(n_worlds + 1, dtype=np.int64)
    for w in range(n_worlds + 1):
        world_first[w] = world_start[w] if unlimited else cell_start[cell_offset[w]]

    # ---- sensing: neighbour lists (internal indices) sorted by aircraft id, chunk by chunk -----
    chunks = max(1, min(chunks, count))
    chunk_rows = neighbours.shape[0] // chunks
    chunk_close = close_buffer.shape[0] // chunks
    row_begin = np.empty(count, dtype=np.int64)
    row_end = np.empty(count, dtype=np.int64)
    n_lower = np.zeros(count, dtype=np.int64)
    nearest2 = np.full(count, np.inf)  # nearest higher-id aircraft of each, squared
    pair_min = np.full(count, np.inf)  # smallest h of each aircraft's higher-id pairs
    chunk_used = np.zeros(chunks, dtype=np.int64)
    chunk_closes = np.zeros(chunks, dtype=np.int64)
    for chunk in numba.prange(chunks):
        base = chunk * chunk_rows
        close_base = chunk * chunk_close
        cursor = 0
        n_close = 0
        fence_scratch = np.empty((fence_most, 6))
        for k in range(chunk * count // chunks, (chunk + 1) * count // chunks):
            row_begin[k] = base + cursor
            i = perm[k]
            w = world_l[k]
            px, py, pz = pos[k, 0], pos[k, 1], pos[k, 2]
            x_lo = x_hi = y_lo = y_hi = z_lo = z_hi = 0
            columns = False
            if unlimited:
                n_blocks = 1
            else:
                cx, cy, cz = cell_l[k, 0], cell_l[k, 1], cell_l[k, 2]
                x_lo, x_hi = max(cx - 1, 0), min(cx + 1, dims[w, 0] - 1)
                y_lo, y_hi = max(cy - 1, 0), min(cy + 1, dims[w, 1] - 1)
                z_lo, z_hi = max(cz - 1, 0), min(cz + 1, dims[w, 2] - 1)
                # When the z range is the world's whole height (a flat world: up to 3 layers of
                # cells), the cells (ax, y_lo..y_hi, every z) are one contiguous run.
                columns = z_lo == 0 and z_hi == dims[w, 2] - 1
                n_blocks = (x_hi - x_lo + 1) if columns else (x_hi - x_lo + 1) * (y_hi - y_lo + 1)
            lower = 0
            nearest = np.inf
            for block in range(n_blocks):
                if unlimited:
                    first, last = world_first[w], world_first[w + 1]
                elif columns:
                    first = cell_start[_cell_index(w, x_lo + block, y_lo, z_lo, dims, cell_offset)]
                    last = cell_start[_cell_index(w, x_lo + block, y_hi, z_hi, dims, cell_offset) + 1]
                else:
                    # One block: the cells (ax, ay, z_lo..z_hi), contiguous in the layout.
                    ax = x_lo + block // (y_hi - y_lo + 1)
                    ay = y_lo + block % (y_hi - y_lo + 1)
                    first = cell_start[_cell_index(w, ax, ay, z_lo, dims, cell_offset)]
                    last = cell_start[_cell_index(w, ax, ay, z_hi, dims, cell_offset) + 1]
                for l in range(first, last):
                    if l == k:
                        continue
                    dx = px - pos[l, 0]
                    dy = py - pos[l, 1]
                    dz = pz - pos[l, 2]
                    d2 = dx * dx + dy * dy + dz * dz
                    other = perm[l]
                    # Branch-free where the outcome is a coin toss (a candidate in range, a
                    # higher id): the slot after the list is written and kept only when in range.
                    inside = d2 <= range2
                    higher = other > i
                    if cursor < chunk_rows:
                        neighbours[base + cursor] = l
                    cursor += 1 if inside else 0
                    lower += 1 if (inside and not higher) else 0
                    nearest = min(nearest, d2 if higher else np.inf)
                    if d2 <= close2 and higher:
                        if n_close < chunk_close:
                            close_buffer[close_base + n_close, 0] = i
                            close_buffer[close_base + n_close, 1] = other
                        n_close += 1
            n_lower[k] = lower
            nearest2[k] = nearest
            row_end[k] = base + cursor
            if cursor <= chunk_rows:
                _sort_by_id(neighbours, row_begin[k], base + cursor, perm)
            if n_regions and fenced[i]:  # the aircraft's own geofence rows after its pair rows
                cursor += fence_rows(
                    px, py, pz, sines[k], cosines[k], fence, fence_settings, fence_dt, cubic, gain, lo, hi,
                    fence_scratch, rows_a, rows_b, base + cursor, base + chunk_rows,
                )  # fmt: skip
            fence_end[k] = base + cursor
        chunk_used[chunk] = cursor
        chunk_closes[chunk] = n_close
    needed_rows = chunk_used.max()
    needed_close = chunk_closes.max()
    if needed_rows > chunk_rows:
        return (NEIGHBOUR_OVERFLOW, needed_rows, next_states, u, status, degree, empty_pairs, empty_h,
                min_barrier, best, 0, fence_rows_out, fence_active)  # fmt: skip
    if needed_close > chunk_close:
        return (CLOSE_OVERFLOW, needed_close, next_states, u, status, degree, empty_pairs, empty_h,
                min_barrier, best, 0, fence_rows_out, fence_active)  # fmt: skip
    # Close pairs packed at the front of the buffer.
    n_close = 0
    for chunk in range(chunks):
        for c in range(chunk_closes[chunk]):
            close_buffer[n_close, 0] = close_buffer[chunk * chunk_close + c, 0]
            close_buffer[n_close, 1] = close_buffer[chunk * chunk_close + c, 1]
            n_close += 1

    # Exact nearest distance of every world; worlds where no pair lies within reach get a
    # brute-force or ring search. (The nearest candidate of the neighbouring cells is the nearest
    # pair only when it is within a cell's width: a farther one may have a nearer pair two cells apart.)
    for k in range(count):
        w = world_l[k]
        if nearest2[k] < best[w]:
            best[w] = nearest2[k]
    min_separation = np.full(n_worlds, np.inf)
    for w in range(n_worlds):
        size = world_first[w + 1] - world_first[w]
        if size >= 2 and (best[w] == np.inf or (not unlimited and best[w] > cell_size[w] * cell_size[w])):
            if unlimited or size <= _BRUTE_FORCE:
                for a in range(world_first[w], world_first[w + 1]):
                    for b in range(a + 1, world_first[w + 1]):
                        dx = pos[a, 0] - pos[b, 0]
                        dy = pos[a, 1] - pos[b, 1]
                        dz = pos[a, 2] - pos[b, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < best[w]:
                            best[w] = d2
            else:
                best[w] = _nearest_ring(pos, perm, w, world_first, cell_size, dims, cell_offset, cell_of, cell_start)
        min_separation[w] = math.sqrt(best[w])

    # ---- pairs, barrier, rows ---------------------------------------------------------------
    # Pairs are computed in the layout order (aircraft k's higher-id neighbours, in id order,
    # from slot layout_start[k]), then copied to the outputs ``pairs`` and ``h``, lexicographic
    # in the ids (aircraft i's pairs from slot pair_start[i]).
    pair_start = np.empty(count + 1, dtype=np.int64)
    pair_start[0] = 0
    layout_start = np.empty(count + 1, dtype=np.int64)
    layout_start[0] = 0
    for k in range(count):
        higher = row_end[k] - row_begin[k] - n_lower[k]
        degree[perm[k]] = row_end[k] - row_begin[k]
        pair_start[perm[k] + 1] = higher
        layout_start[k + 1] = layout_start[k] + higher
    for i in range(count):
        pair_start[i + 1] += pair_start[i]
    n_pairs = pair_start[count]
    is_first = np.zeros(count, dtype=np.bool_)  # by internal index
    pairs = np.empty((n_pairs, 2), dtype=np.int64)
    h_out = np.empty(n_pairs)
    gamma1_v = sigma * speed
    pairs_l = np.empty((n_pairs, 2), dtype=np.int64)
    h_l = np.empty(n_pairs)
    for k in numba.prange(count):
        i = perm[k]
        out = layout_start[k]
        for row in range(row_begin[k] + n_lower[k], row_end[k]):
            l = neighbours[row]
            is_first[k] = True
            mirror = row_begin[l]
            while neighbours[mirror] != k:
                mirror += 1
            h = _turn_pair(xs, k, l, sines[k], cosines[k], sines[l], cosines[l], r, sigma, delta, eps, d_safe,
                           compatible, xi, beta, rows_a, row, mirror)  # fmt: skip
            own_first = rows_a[row, 0] * gamma1_v + rows_a[row, 1] * turn_rate + rows_a[row, 2] * 0.0
            own_second = rows_a[mirror, 0] * speed + rows_a[mirror, 1] * turn_rate + rows_a[mirror, 2] * 0.0
            # sw.Cubic computes gain * (h * h * h), the same three products (not a pow call,
            # whose last bit differs between numpy's SIMD loop and libm).
            alpha = gain * (h * h * h) if cubic else gain * h
            half_slack = 0.5 * (own_first + own_second + alpha)
            rows_b[row] = own_first - half_slack
            rows_b[mirror] = own_second - half_slack
            pairs_l[out, 0] = i
            pairs_l[out, 1] = perm[l]
            h_l[out] = h
            if h < pair_min[k]:
                pair_min[k] = h
            out += 1
    for k in numba.prange(count):
        out = pair_start[perm[k]]
        for p in range(layout_start[k], layout_start[k + 1]):
            pairs[out, 0] = pairs_l[p, 0]
            pairs[out, 1] = pairs_l[p, 1]
            h_out[out] = h_l[p]
            out += 1
    for k in range(count):
        w = world_l[k]
        if pair_min[k] < min_barrier[w]:
            min_barrier[w] = pair_min[k]

    # The shared-manoeuvre check of the reference (_fleet_gamma): only sigma != 1 can fail it.
    if abs(gamma1_v - speed) > 1e-12:
        first_of_id = np.zeros(count, dtype=np.bool_)
        for k in range(count):
            first_of_id[perm[k]] = is_first[k]
        for p in range(n_pairs):
            if first_of_id[pairs[p, 1]]:
                return (GAMMA_MISMATCH, pairs[p, 1], next_states, u, status, degree, pairs, h_out,
                        min_barrier, min_separation, n_close, fence_rows_out, fence_active)  # fmt: skip

    # ---- the batched QP, chunk by chunk (every aircraft's QP is independent of the others) ---
    scale = np.ones(3)
    if scaled:
        for c in range(3):
            scale[c] = hi[c] - lo[c]
    qp_lo = np.empty(3)
    qp_hi = np.empty(3)
    for c in range(3):
        qp_lo[c] = lo[c] / scale[c] if scaled else lo[c]
        qp_hi[c] = hi[c] / scale[c] if scaled else hi[c]
    nominal = np.empty((count, 3))
    qp_u_hat = np.empty((count, 3))
    qp_u = np.empty((count, 3))
    qp_status = np.empty(count, dtype=np.int8)
    active = np.zeros(neighbours.shape[0], dtype=np.bool_)
    for chunk in numba.prange(chunks):
        k_begin = chunk * count // chunks
        k_end = (chunk + 1) * count // chunks
        base = chunk * chunk_rows
        used = chunk_used[chunk]
        for k in range(k_begin, k_end):
            for c in range(3):
                value = u_hat_l[k, c]
                if clip_nominal:  # the reference clips before anything else
                    value = min(max(value, lo[c]), hi[c])
                nominal[k, c] = value
                qp_u_hat[k, c] = value / scale[c] if scaled else value
        for row in range(base, base + used):
            for c in range(3):
                qp_a[row, c] = rows_a[row, c] * scale[c] if scaled else rows_a[row, c]
        local_start = np.empty(k_end - k_begin + 1, dtype=np.int64)
        for k in range(k_begin, k_end):
            local_start[k - k_begin] = row_begin[k] - base
        local_start[k_end - k_begin] = used
        _solve_batch_kernel(
            qp_u_hat[k_begin:k_end], qp_lo, qp_hi, qp_a[base:base + used], rows_b[base:base + used], local_start,
            _QP_TOL, -1, qp_u[k_begin:k_end], qp_status[k_begin:k_end], active[base:base + used],
            np.zeros(used), np.zeros((k_end - k_begin, 3), dtype=np.int8),
            np.zeros(k_end - k_begin, dtype=np.int32),
        )  # fmt: skip

    # ---- statuses, fallback, integration ------------------------------------------------------
    pi2 = 2.0 * np.pi
    u_l = np.empty((count, 3))
    status_l = np.empty(count, dtype=np.int8)
    next_l = np.empty((count, 4))
    fence_kept = np.empty(count, dtype=np.int64)
    fence_on = np.empty(count, dtype=np.bool_)
    for k in numba.prange(count):
        has_active = False
        for row in range(row_begin[k], fence_end[k]):
            if active[row]:
                has_active = True
        code = OPTIMAL if has_active else UNCONSTRAINED
        qs = qp_status[k]
        if qs == QP_INFEASIBLE or qs == QP_MAXITER:
            u_l[k, 0] = gamma1_v if is_first[k] else speed
            u_l[k, 1] = turn_rate
            u_l[k, 2] = 0.0
            lam = -1.0
            if recover:
                # The reference recovers from gamma clipped into the box (the manoeuvre it flies).
                flown_gamma = np.empty(3)
                recovered = np.empty(3)
                for c in range(3):
                    flown_gamma[c] = min(max(u_l[k, c], lo[c]), hi[c])
                lam = recover_one(nominal[k], lo, hi, scale, scaled, rows_a[row_begin[k]:fence_end[k]],
                                  rows_b[row_begin[k]:fence_end[k]], flown_gamma, recovered)  # fmt: skip
                if lam >= 0.0:
                    for c in range(3):
                        u_l[k, c] = recovered[c]
            violated = False
            for row in range(row_begin[k], fence_end[k]):
                margin = (rows_a[row, 0] * u_l[k, 0] + rows_a[row, 1] * u_l[k, 1] + rows_a[row, 2] * u_l[k, 2]
                          - rows_b[row])  # fmt: skip
                if margin < -_ROW_TOL:
                    violated = True
            code = RECOVERY if lam >= 0.0 else (INFEASIBLE if violated else FALLBACK)
        elif scaled and qs == QP_UNCONSTRAINED:
            for c in range(3):
                u_l[k, c] = nominal[k, c]
        elif scaled:
            for c in range(3):
                u_l[k, c] = min(max(qp_u[k, c] * scale[c], lo[c]), hi[c])
        else:
            for c in range(3):
                u_l[k, c] = qp_u[k, c]
        status_l[k] = code
        fence_kept[k] = fence_end[k] - row_end[k]
        failed = qs == QP_INFEASIBLE or qs == QP_MAXITER
        fence_on[k] = False
        if not failed:  # the reference clears the active rows of an aircraft that flew the fallback
            for row in range(row_end[k], fence_end[k]):
                if active[row]:
                    fence_on[k] = True
        # dynamics.step: the exact arc under a zero-order hold.
        theta = xs[k, 2]
        turn = u_l[k, 1] * dt
        y = np.pi * (turn / pi2)
        if y == 0.0:
            y = _SINC_EPS
        chord = u_l[k, 0] * dt * (math.sin(y) / y)
        mid = theta + 0.5 * turn
        next_l[k, 0] = xs[k, 0] + chord * math.cos(mid)
        next_l[k, 1] = xs[k, 1] + chord * math.sin(mid)
        next_l[k, 2] = theta + turn
        next_l[k, 3] = xs[k, 3] + u_l[k, 2] * dt
    for k in numba.prange(count):
        i = perm[k]
        status[i] = status_l[k]
        for c in range(3):
            u[i, c] = u_l[k, c]
        for d in range(4):
            next_states[i, d] = next_l[k, d]
        fence_rows_out[i] = fence_kept[k]
        fence_active[i] = fence_on[k]
    return (OK, 0, next_states, u, status, degree, pairs, h_out, min_barrier, min_separation, n_close, fence_rows_out,
            fence_active)  # fmt: skip


def _parallel_build(function):
    """``function`` compiled with ``parallel=True``, cached under its own name.

    numba's cache is keyed by the function's qualified name, line and bytecode, not by its
    compile flags, so the parallel build is made from a copy of the function with another
    name: the two builds never overwrite each other's cache files.
    """
    source = function.py_func
    twin = types.FunctionType(source.__code__, source.__globals__, source.__name__ + "_parallel", source.__defaults__)
    twin.__qualname__ = source.__qualname__ + "_parallel"
    twin.__doc__ = source.__doc__
    return numba.njit(parallel=True, cache=True)(twin)


#: :func:`advance_fenced` compiled with ``parallel=True`` (compiled on its first call).
advance_fenced_parallel = _parallel_build(advance_fenced)
