"""Where every aircraft is going: waypoints, arrival, removal, and safe spawns over time.

A :class:`Missions` object is the simulator's view of the fleet's missions. Every aircraft has a
list of waypoints (the last is its goal), a time it wants to depart (0 for the aircraft of an
ordinary scenario) and reacts to reaching its final waypoint in one of three ways:

* ``"loiter"``: it keeps flying to the goal (it circles it); the paper's behaviour;
* ``"remove"``: it leaves the airspace (it is no longer sensed, flown or measured);
* ``"next"``: it flies on to its first waypoint again (a patrol).

Intermediate waypoints are always passed on to the next one. An aircraft is *active* from its
spawn until its removal; only active aircraft are sensed, filtered, integrated and measured.
A later spawn happens only where it is safe: :meth:`Missions.update` asks ``safe_to_spawn(i,
active)`` and holds the departure otherwise (a held spawn counts as departure delay); the
aircraft with spawn time 0 are the scenario's initial fleet and are there from the start.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numba
import numpy as np

from . import _validate
from .errors import ParameterError

__all__ = ["ON_ARRIVAL", "Missions"]

ON_ARRIVAL = ("loiter", "remove", "next")


class Missions:
    """The missions of a fleet, advanced step by step (stateful; one per run).

    Parameters
    ----------
    waypoints : sequence of array_like (K_i, 3)
        Each aircraft's waypoints, m; the last is its goal.
    arrival_radius : float
        An aircraft reaches a waypoint within this 3-D distance, m (> 0).
    on_arrival : {"loiter", "remove", "next"}
        What an aircraft does at its final waypoint.
    spawn_times : array_like (N,), optional
        When each aircraft wants to depart, s (default: all at 0).
    """

    def __init__(
        self,
        waypoints: Sequence[np.ndarray],
        arrival_radius: float,
        on_arrival: str = "loiter",
        spawn_times: np.ndarray | None = None,
    ):
        # Routes that are float64 (K, 3) arrays already (a plan's) are kept as they are: no view each.
        self.waypoints = [
            w if type(w) is np.ndarray and w.dtype == np.float64 and w.ndim == 2 and w.shape[1] == 3
            else np.asarray(w, dtype=float).reshape(-1, 3)
            for w in waypoints
        ]  # fmt: skip
        if any(len(w) == 0 for w in self.waypoints):
            raise ParameterError("waypoints: expected at least one waypoint per aircraft, got an empty list")
        count = len(self.waypoints)
        self.arrival_radius = _validate.positive("arrival_radius", arrival_radius)
        if on_arrival not in ON_ARRIVAL:
            raise ParameterError(f"on_arrival: expected one of {', '.join(map(repr, ON_ARRIVAL))}, got {on_arrival!r}")
        self.on_arrival = on_arrival
        self.spawn_times = np.zeros(count) if spawn_times is None else np.asarray(spawn_times, dtype=float)
        if self.spawn_times.shape != (count,) or not np.all(np.isfinite(self.spawn_times) & (self.spawn_times >= 0)):
            raise ParameterError(f"spawn_times: expected {count} finite times >= 0, got {spawn_times!r}")
        self.index = np.zeros(count, dtype=np.int64)  # current waypoint of each aircraft
        self.spawned_at = np.full(count, np.nan)
        self.arrived_at = np.full(count, np.nan)  # first arrival at the final waypoint
        self.removed = np.zeros(count, dtype=bool)
        self.active = np.zeros(count, dtype=bool)
        # The waypoints end to end, (sum K_i, 3), each aircraft's from first[i] (compiled updates).
        self._sizes = np.fromiter(map(len, self.waypoints), dtype=np.int64, count=count)
        self._first = np.cumsum(self._sizes) - self._sizes
        self._every = np.concatenate(self.waypoints) if count else np.empty((0, 3))
        self.goals = self._every[self._first]
        self._unspawned = count  # aircraft not spawned yet (nothing to check once it is 0)
        self._gone = 0  # aircraft removed so far

    @property
    def everyone_active(self) -> bool:
        """Whether every aircraft is in the airspace (all spawned, none removed) after the last
        update: ``active.all()`` without the scan (the simulator's loop asks at every step)."""
        return self._unspawned == 0 and self._gone == 0

    @property
    def final_waypoints(self) -> np.ndarray:
        """Each aircraft's final waypoint (its goal), m, (N, 3): a new array."""
        return self._every[self._first + self._sizes - 1]

    @property
    def count(self) -> int:
        """Number of aircraft N (spawned or not)."""
        return len(self.waypoints)

    def path_length(self, start: np.ndarray) -> np.ndarray:
        """Length of each aircraft's route from its start through its waypoints, m, (N,)."""
        # Routes of the same number of waypoints at once: the same legs, the same norm (x^2 + y^2
        # + z^2 summed in that order, then the root), the same sum of each route's legs.
        start = np.asarray(start, dtype=float)
        lengths = np.empty(self.count)
        sizes, first, every = self._sizes, self._first, self._every
        for size in np.unique(sizes):
            rows = np.flatnonzero(sizes == size)
            points = np.empty((len(rows), size + 1, 3))
            points[:, 0] = start[rows, :3]
            points[:, 1:] = every[first[rows, None] + np.arange(size)]
            legs = np.linalg.norm(np.diff(points, axis=1), axis=2)
            lengths[rows] = legs.sum(axis=1)
        return lengths

    def update(
        self,
        t: float,
        positions: np.ndarray,
        safe_to_spawn: Callable[[int, np.ndarray], bool] | None = None,
    ) -> None:
        """Spawn, pass waypoints, arrive and remove, for the state at time ``t``.

        Parameters
        ----------
        t : float
            Time of ``positions``, s.
        positions : ndarray (N, 3)
            3-D positions of every aircraft (those of inactive ones are ignored).
        safe_to_spawn : callable, optional
            ``safe_to_spawn(i, active) -> bool``: may aircraft ``i`` appear now among the
            ``active`` ones; default always.
        """
        self._update(t, np.ascontiguousarray(positions, dtype=float), 2, safe_to_spawn)

    def update_states(
        self,
        t: float,
        states: np.ndarray,
        safe_to_spawn: Callable[[int, np.ndarray], bool] | None = None,
    ) -> None:
        """:meth:`update` from the states ``[px, py, theta, pz]`` (N, 4) instead of the positions:
        the same bits, without the positions' copy (the simulator's loop calls it every step).

        Parameters
        ----------
        t : float
            Time of ``states``, s.
        states : ndarray (N, 4)
            States of every aircraft (those of inactive ones are ignored).
        safe_to_spawn : callable, optional
            As in :meth:`update`.
        """
        self._update(t, np.ascontiguousarray(states, dtype=float), 3, safe_to_spawn)

    def _update(self, t: float, rows: np.ndarray, height: int, safe_to_spawn) -> None:
        """:meth:`update` of rows whose columns ``0, 1, height`` are x, y, z."""
        if self._unspawned:
            waiting = np.flatnonzero(~self.active & ~self.removed & np.isnan(self.spawned_at) & (self.spawn_times <= t))
            for i in waiting:  # in id order: an earlier spawn this step is seen by a later one
                # The scenario's initial fleet (spawn time 0) is there from the start, whatever its
                # geometry: a start that is not safe is the caller's to refuse (the CLI does).
                if self.spawn_times[i] <= 0.0 or safe_to_spawn is None or safe_to_spawn(int(i), self.active):
                    self.active[i] = True
                    self.spawned_at[i] = t
                    self._unspawned -= 1
        # The aircraft in the airspace within the arrival radius of their waypoint (3-D distance,
        # summed over x, y, z in that order as numpy.linalg.norm does).
        self._gone += _arrive(
            rows,
            height,
            self.goals,
            self.active,
            self.arrival_radius,
            t,
            ON_ARRIVAL.index(self.on_arrival),
            self.index,
            self._sizes,
            self._first,
            self._every,
            self.arrived_at,
            self.removed,
        )


@numba.njit(cache=True)
def _arrive(positions, height, goals, active, radius, t, mode, index, sizes, first, every, arrived_at, removed):
    """Pass waypoints, arrive and remove, in id order (each aircraft changes only its own row; the
    positions' z is their column ``height``, 2 of positions, 3 of states):
    an aircraft within ``radius`` of its waypoint goes on to the next; at its last one it arrives
    (its first arrival time kept) and, by ``mode`` (``ON_ARRIVAL``'s index), loiters, is removed
    or starts its route again. Returns how many were removed."""
    gone = 0
    for i in range(len(positions)):
        if not active[i]:
            continue
        dx = positions[i, 0] - goals[i, 0]
        dy = positions[i, 1] - goals[i, 1]
        dz = positions[i, height] - goals[i, 2]
        if not math.sqrt(dx * dx + dy * dy + dz * dz) <= radius:
            continue
        if index[i] != sizes[i] - 1:
            index[i] += 1
            goals[i, :] = every[first[i] + index[i]]
            continue
        if np.isnan(arrived_at[i]):
            arrived_at[i] = t
        if mode == 1:
            active[i] = False
            removed[i] = True
            gone += 1
        elif mode == 2:
            index[i] = 0
            goals[i, :] = every[first[i]]
    return gone
