"""The per-step bookkeeping of the recorders, compiled (numba): one call per recorder and step.

At a thousand aircraft a step of the compiled engine costs well under a millisecond, and the
recorders' numpy bookkeeping around it (a dozen array operations each) cost as much again. These
loops do the same arithmetic in the same order, so the statistics are the same bits as the numpy
expressions they replace (documented beside each); the recorders (:mod:`safewing.sim.recorders`)
keep their arrays and call them. Worlds are contiguous blocks (``world[i]`` of aircraft ``i``); a
world that is not ``running`` (its run has ended) is not counted.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["command_step", "liveness_step", "neighbour_step", "status_step"]


@numba.njit(cache=True)
def command_step(
    u, u_hat, lower, upper, nominal, previous, previous_nominal, threshold, lower_bound, upper_bound, world, running,
    has_previous, max_step, flips, filter_flips, streak, longest, filter_streak, filter_longest, violations,
):  # fmt: skip
    """The command statistics of one step (:class:`safewing.sim.CommandRecorder`), in place.

    ``nominal`` (scratch) receives ``u_hat`` clipped to ``[lower, upper]``;
    ``lower_bound``/``upper_bound`` are the box less/plus 1e-9 (the violation test), ``threshold``
    the flip size ``FLIP_FRACTION * (upper - lower)``; ``previous``/``previous_nominal`` are
    overwritten with ``u``/``nominal`` at the end.
    """
    count = u.shape[0]
    if max_step.shape[0] == 1 and running[0]:  # one world, running: the same in running totals
        _command_one_world(
            u, u_hat, lower, upper, nominal, previous, previous_nominal, threshold, lower_bound, upper_bound,
            has_previous, max_step, flips, filter_flips, streak, longest, filter_streak, filter_longest, violations,
        )  # fmt: skip
        return
    for i in range(count):
        w = world[i]
        for c in range(3):  # the nominal clipped to the box as numpy.clip does (NaN stays NaN)
            value = u_hat[i, c]
            if not math.isnan(value):
                value = value if value > lower[c] else lower[c]
                value = value if value < upper[c] else upper[c]
            nominal[i, c] = value
        outside = 0
        for c in range(3):
            if u[i, c] < lower_bound[c] or u[i, c] > upper_bound[c]:
                outside += 1
        if running[w]:
            violations[w] += outside
        if has_previous:
            for c in range(3):
                change = abs(u[i, c] - previous[i, c])
                flip = change >= threshold[c]
                own = flip and not (abs(nominal[i, c] - previous_nominal[i, c]) >= threshold[c])
                filter_streak[i, c] = filter_streak[i, c] + 1 if own else 0
                streak[i, c] = streak[i, c] + 1 if flip else 0
                if running[w]:
                    if change > max_step[w, c] or math.isnan(change):
                        max_step[w, c] = change
                    if flip:
                        flips[w, c] += 1
                    if own:
                        filter_flips[w, c] += 1
                    if filter_streak[i, c] > filter_longest[w, c]:
                        filter_longest[w, c] = filter_streak[i, c]
                    if streak[i, c] > longest[w, c]:
                        longest[w, c] = streak[i, c]
        for c in range(3):
            previous[i, c] = u[i, c]
            previous_nominal[i, c] = nominal[i, c]


@numba.njit(cache=True, inline="always")
def _clipped(value, low, high):
    """``value`` clipped to ``[low, high]`` as :func:`command_step` clips (NaN stays NaN)."""
    if not math.isnan(value):
        value = value if value > low else low
        value = value if value < high else high
    return value


@numba.njit(cache=True)
def _command_one_world(
    u, u_hat, lower, upper, nominal, previous, previous_nominal, threshold, lower_bound, upper_bound, has_previous,
    max_step, flips, filter_flips, streak, longest, filter_streak, filter_longest, violations,
):  # fmt: skip
    """:func:`command_step` of one running world (every aircraft is counted): channel by
    channel, the world's maximum, counts and longest streaks kept in locals and stored at the
    end. The same bits: the counts are integer sums and the streak maxima integer maxima; the
    largest change is the first NaN change when there is one (``change > most or isnan(change)``
    keeps NaN once it is taken), else the largest change, either way."""
    count = u.shape[0]
    outside = 0
    for i in range(count):
        for c in range(3):
            if u[i, c] < lower_bound[c] or u[i, c] > upper_bound[c]:
                outside += 1
    violations[0] += outside
    for c in range(3):
        low, high, size = lower[c], upper[c], threshold[c]
        most, flipped, own_flips = max_step[0, c], flips[0, c], filter_flips[0, c]
        run_longest, own_longest = longest[0, c], filter_longest[0, c]
        for i in range(count):
            value = u[i, c]
            clipped = _clipped(u_hat[i, c], low, high)
            if has_previous:
                change = abs(value - previous[i, c])
                flip = change >= size
                own = flip and not (abs(clipped - previous_nominal[i, c]) >= size)
                own_run = filter_streak[i, c] + 1 if own else 0
                run = streak[i, c] + 1 if flip else 0
                filter_streak[i, c] = own_run
                streak[i, c] = run
                if change > most or math.isnan(change):
                    most = change
                if flip:
                    flipped += 1
                if own:
                    own_flips += 1
                if own_run > own_longest:
                    own_longest = own_run
                if run > run_longest:
                    run_longest = run
            nominal[i, c] = clipped
            previous[i, c] = value
            previous_nominal[i, c] = clipped
        max_step[0, c], flips[0, c], filter_flips[0, c] = most, flipped, own_flips
        longest[0, c], filter_longest[0, c] = run_longest, own_longest


@numba.njit(cache=True)
def liveness_step(
    states, previous, has_previous, active, status, optimal, dt, missions_arrived, world, running,
    arrived_at, path, path_at_arrival, constrained, airborne,
):  # fmt: skip
    """The every-step part of :class:`safewing.sim.LivenessRecorder`, in place.

    ``active`` (N,) bool (all True when every aircraft is in the airspace); arrivals are taken
    from ``missions_arrived`` while the aircraft's world runs; the path grows by the 3-D distance
    flown (``sqrt(dx^2 + dy^2 + dz^2)`` summed in that order, as ``numpy.linalg.norm`` does); the
    constrained time by ``dt`` at an optimal status, the airborne time by ``dt`` in the airspace of
    a running world; ``previous`` becomes the positions.
    """
    count = states.shape[0]
    for i in range(count):
        live = running[world[i]]
        flying = live and active[i]
        if math.isnan(arrived_at[i]) and not math.isnan(missions_arrived[i]) and live:
            arrived_at[i] = missions_arrived[i]
        px, py, pz = states[i, 0], states[i, 1], states[i, 3]
        if has_previous and flying:
            dx, dy, dz = px - previous[i, 0], py - previous[i, 1], pz - previous[i, 2]
            path[i] += math.sqrt(dx * dx + dy * dy + dz * dz)
        previous[i, 0], previous[i, 1], previous[i, 2] = px, py, pz
        if not math.isnan(arrived_at[i]) and math.isnan(path_at_arrival[i]):
            path_at_arrival[i] = path[i]
        if flying:
            airborne[i] += dt
            if status[i] == optimal:
                constrained[i] += dt


@numba.njit(cache=True)
def neighbour_step(counts, world, running, most):
    """The per-world maximum of ``counts`` folded into ``most`` for the running worlds, in place
    (:class:`safewing.sim.NeighbourRecorder`; integers: ``maximum(most, segment_max(counts))``)."""
    for i in range(counts.shape[0]):
        w = world[i]
        if running[w] and counts[i] > most[w]:
            most[w] = counts[i]


@numba.njit(cache=True)
def status_step(status, world, running, counts):
    """Each running world's count of every filter status this step, added to ``counts`` (W, S)
    in place (:class:`safewing.sim.FilterRecorder`; integers: the ``bincount`` of the same)."""
    statuses = counts.shape[1]
    for i in range(status.shape[0]):
        w = world[i]
        s = status[i]
        if running[w] and 0 <= s < statuses:
            counts[w, s] += 1


def warm() -> None:
    """Compile (or load from the cache) the kernels on tiny inputs."""
    f8 = np.zeros((1, 3))
    i8 = np.zeros((1, 3), dtype=np.int64)
    command_step(
        f8, f8, -np.ones(3), np.ones(3), f8.copy(), f8.copy(), f8.copy(), np.ones(3), -np.ones(3), np.ones(3),
        np.zeros(1, np.int64), np.ones(1, np.bool_), True, f8.copy(), i8.copy(), i8.copy(), i8.copy(), i8.copy(),
        i8.copy(), i8.copy(), np.zeros(1, np.int64),
    )  # fmt: skip
    liveness_step(
        np.zeros((1, 4)), f8.copy(), True, np.ones(1, np.bool_), np.zeros(1, np.int8), 1, 0.1, np.full(1, np.nan),
        np.zeros(1, np.int64), np.ones(1, np.bool_), np.full(1, np.nan), np.zeros(1), np.full(1, np.nan), np.zeros(1),
        np.zeros(1),
    )  # fmt: skip
    neighbour_step(np.zeros(1, np.int64), np.zeros(1, np.int64), np.ones(1, np.bool_), np.zeros(1, np.int64))
    status_step(np.zeros(1, np.int8), np.zeros(1, np.int64), np.ones(1, np.bool_), np.zeros((1, 4), np.int64))
