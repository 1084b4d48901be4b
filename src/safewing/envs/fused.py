"""One compiled call per decision: the physics steps of :func:`safewing.envs.core.transition_worlds`.

When the traffic flies the point controller, bare (the built-in scenarios' nominal controller) or
in the product's chain (:class:`~safewing.controllers.AltitudeLayers`,
:class:`~safewing.controllers.Arrive`, :class:`~safewing.controllers.GoAround` around it:
:func:`safewing.engine.nominal.chain_command`), a whole decision of every world (``substeps`` physics steps of
the compiled engine's kernel, :func:`safewing.engine.kernel.advance`, the scripted aircraft's
nominal commands recomputed at every one, and every measure of the step) runs in one numba
call instead of one Python iteration per physics step. The arithmetic is that of
:func:`~safewing.envs.core.transition_worlds` operation for operation (the same bits; tested):
the controllers' expressions, the norms summed over the three components in order, the
minima and maxima. The one exception is the layers' bearing: numba's ``atan2`` may differ from
numpy's ``arctan2`` in the last place, so for a bearing within 64 units in the last place of a
sector's edge (:func:`safewing.engine.nominal.settled_sector`: an aircraft flying along a sector's
edge) numpy computes it (:func:`numpy_bearings`, one call from the compiled loop per physics step that has any).

numba is imported with this module, which the environments import only when they fly compiled.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..engine import kernel
from ..engine.nominal import POINT, chain_command, settled_sector

__all__ = ["decide", "numpy_bearings"]


def numpy_bearings(dy: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
    """numpy's ``arctan2(dy, dx)`` into ``out``, as :class:`~safewing.controllers.AltitudeLayers`
    computes it (its float64 loop gives an element the same bits alone as within an array)."""
    np.arctan2(dy, dx, out=out)


@numba.njit(cache=True, inline="always")
def _script(x, goals, i, k, bearing, u_hat, chain):
    """Row ``k`` of ``u_hat``: the chain's command of aircraft ``i`` (state ``x[k]``)."""
    gain, offset, go_around, go_limits, arrive, arrive_limits, layers, spacing, sectors, handover = chain
    v, omega, zeta = chain_command(
        x[k, 2], x[k, 3], goals[i, 0] - x[k, 0], goals[i, 1] - x[k, 1], goals[i, 2], bearing, 0.0, POINT, gain,
        offset, 0.0, False, 0.0, True, go_around, go_limits, arrive, arrive_limits, layers, spacing, sectors,
        handover,
    )  # fmt: skip
    u_hat[k, 0] = v
    u_hat[k, 1] = omega
    u_hat[k, 2] = zeta


@numba.njit(cache=True)
def decide(
    states, goals, active, commands, scripted, world_of, own_substeps, longest, chain, dt,
    lo, hi, scale, d_safe, arrival_radius, settings, flags,
    applied, fleet_min, change_sum, change_max, flown, min_barrier, status, min_separation, lost, arrived, taken,
):  # fmt: skip
    """Fly up to ``longest`` physics steps of every world, updating the arrays in place.

    Parameters
    ----------
    states : ndarray (T, 4); goals : ndarray (T, 3); active : ndarray (T,) bool
        The packed worlds (``states`` and ``active`` are advanced in place).
    commands : ndarray (T, 3)
        The held commands of the aircraft that are not scripted.
    scripted : ndarray (T,) bool
        Aircraft that fly the point controller (``gain``, ``offset``) instead.
    world_of : ndarray (T,) int64; own_substeps : ndarray (W,) int64
        Each aircraft's world and each world's physics steps in this decision.
    longest : int
    chain : tuple
        ``(gain, offset, go_around, go_limits, arrive, arrive_limits, layers, spacing, sectors,
        handover)``: the point controller's ``k`` (1/s) and ``l`` (m) and its wrappers
        (:func:`safewing.engine.nominal.chain_command`).
    dt : float
    lo, hi, scale : ndarray (3,)
        The actuator box and its span.
    d_safe, arrival_radius : float
    settings : tuple
        The engine's 14 settings (:class:`safewing.engine.CompiledEngine`).
    flags : tuple
        ``(scaled, clip_nominal, recover)``.
    applied, fleet_min, change_sum, change_max, flown, min_barrier, status, min_separation, lost, arrived, taken
        The measures of :func:`~safewing.envs.core.transition_worlds`, accumulated in place.

    Returns
    -------
    (code, aircraft) : (int, int)
        ``kernel.OK``, or ``kernel.GAMMA_MISMATCH`` and the aircraft the engine named (the caller
        reruns the decision through the engine's own step for the message).
    """
    total = states.shape[0]
    worlds = own_substeps.shape[0]
    (sensing_range, close_distance, r, sigma, delta, eps, barrier_d, compatible, xi, beta, cubic, alpha_gain,
     speed, turn_rate) = settings  # fmt: skip
    scaled, clip_nominal, recover = flags
    layers, sectors, handover = chain[6], chain[8], chain[9]
    size = max(16, 8 * total)
    neighbours = np.empty(size, dtype=np.int64)
    rows_a = np.empty((size, 3))
    rows_b = np.empty(size)
    qp_a = np.empty((size, 3))
    close_buffer = np.empty((16, 2), dtype=np.int64)
    index = np.empty(total, dtype=np.int64)
    local_world = np.empty(total, dtype=np.int64)
    rank = np.empty(worlds, dtype=np.int64)
    edge = np.empty(total, dtype=np.int64)
    edge_dy, edge_dx, edge_bearing = np.empty(total), np.empty(total), np.empty(total)
    for sub in range(longest):
        flying = 0
        for i in range(total):
            if active[i] and own_substeps[world_of[i]] > sub:
                index[flying] = i
                flying += 1
        if flying == 0:
            continue
        rank[:] = -1
        present = 0
        for k in range(flying):
            w = world_of[index[k]]
            if rank[w] < 0:
                rank[w] = 0
        for w in range(worlds):
            if rank[w] == 0:
                rank[w] = present
                present += 1
                taken[w] += 1
        x = np.empty((flying, 4))
        u_hat = np.empty((flying, 3))
        edges = 0  # scripted aircraft on a layer sector's edge this step: numpy's bearing, in one call
        for k in range(flying):
            i = index[k]
            for d in range(4):
                x[k, d] = states[i, d]
            local_world[k] = rank[world_of[i]]
            if scripted[i]:
                dx = goals[i, 0] - x[k, 0]
                dy = goals[i, 1] - x[k, 1]
                bearing = 0.0
                if layers:
                    bearing = math.atan2(dy, dx)
                    if not settled_sector(dx, dy, bearing, sectors, handover):
                        edge[edges] = k
                        edge_dy[edges] = dy
                        edge_dx[edges] = dx
                        edges += 1
                        continue
                _script(x, goals, i, k, bearing, u_hat, chain)
            else:
                for d in range(3):
                    u_hat[k, d] = commands[i, d]
        if edges:
            with numba.objmode():
                numpy_bearings(edge_dy[:edges], edge_dx[:edges], edge_bearing[:edges])
            for e in range(edges):
                k = edge[e]
                _script(x, goals, index[k], k, edge_bearing[e], u_hat, chain)
        while True:
            code, needed, x_next, u, step_status, _, pairs, h, _, _, _ = (
                kernel.advance(
                    x, u_hat, dt, local_world[:flying], present, sensing_range, close_distance, r, sigma, delta,
                    eps, barrier_d, compatible, xi, beta, cubic, alpha_gain, speed, turn_rate, lo, hi, scaled,
                    clip_nominal, recover, 1, neighbours, rows_a, rows_b, qp_a, close_buffer,
                )
            )  # fmt: skip
            if code == kernel.NEIGHBOUR_OVERFLOW:
                grown = int(needed * 1.5)
                neighbours = np.empty(grown, dtype=np.int64)
                rows_a = np.empty((grown, 3))
                rows_b = np.empty(grown)
                qp_a = np.empty((grown, 3))
            elif code == kernel.CLOSE_OVERFLOW:
                close_buffer = np.empty((int(needed * 2 + 16), 2), dtype=np.int64)
            else:
                break
        if code != kernel.OK:
            return code, needed
        local_barrier = np.full(flying, np.inf)
        nearest = np.full(flying, np.inf)
        for q in range(pairs.shape[0]):
            a = pairs[q, 0]
            b = pairs[q, 1]
            local_barrier[a] = min(local_barrier[a], h[q])
            local_barrier[b] = min(local_barrier[b], h[q])
            d0 = x_next[a, 0] - x_next[b, 0]
            d1 = x_next[a, 1] - x_next[b, 1]
            d2 = x_next[a, 3] - x_next[b, 3]
            distance = math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
            nearest[a] = min(nearest[a], distance)
            nearest[b] = min(nearest[b], distance)
        for k in range(flying):
            i = index[k]
            e0 = (u[k, 0] - min(max(u_hat[k, 0], lo[0]), hi[0])) / scale[0]
            e1 = (u[k, 1] - min(max(u_hat[k, 1], lo[1]), hi[1])) / scale[1]
            e2 = (u[k, 2] - min(max(u_hat[k, 2], lo[2]), hi[2])) / scale[2]
            change = math.sqrt((e0 * e0 + e1 * e1) + e2 * e2)
            change_sum[i] += change
            change_max[i] = max(change_max[i], change)
            flown[i] += 1
            min_barrier[i] = min(min_barrier[i], local_barrier[k])
            status[i] = max(status[i], step_status[k])
            for d in range(3):
                applied[sub, i, d] = u[k, d]
            for d in range(4):
                states[i, d] = x_next[k, d]
            min_separation[i] = min(min_separation[i], nearest[k])
            if nearest[k] < d_safe:
                lost[i] = True
            w = world_of[i]
            fleet_min[sub, w] = min(fleet_min[sub, w], nearest[k])
            g0 = x_next[k, 0] - goals[i, 0]
            g1 = x_next[k, 1] - goals[i, 1]
            g2 = x_next[k, 3] - goals[i, 2]
            if math.sqrt((g0 * g0 + g1 * g1) + g2 * g2) <= arrival_radius:
                arrived[i] = True
                active[i] = False
    return kernel.OK, 0
