"""The replay recorder: what an HTML replay needs beyond a run's own arrays.

A run's core arrays already hold the states, commands and statuses at the recorded steps and
the minimum separation and barrier at every step. :class:`ReplayRecorder` adds, at the run's
``record_every``, every sensed pair with its barrier value ``h~`` and which of its two split rows
is active, and, at every step, where separation was lost and the closest approach between
sensed aircraft (exact step, pair and position, so the page can mark it on the map).

Arrays (``SimResult.extras`` as ``"replay.key"``, saved in ``trajectory.npz``), with F the number
of recorded steps (the final state has no filter call, hence no pairs) and M the sensed pairs
summed over them:

``frame_offsets`` (F + 1,) int64
    Pairs of recorded step ``n`` are rows ``frame_offsets[n]:frame_offsets[n + 1]``.
``pairs`` (M, 2) uint16 (int32 above 65535 aircraft)
    ``(i, j)``, ``i < j``.
``h`` (M,) float16
    Barrier value of the pair, m (quantised: about 3 significant digits, clipped to +-65504).
``active`` (M,) uint8
    Bit 0: the row of ``i`` (its constraint from ``j``) is active at the solution; bit 1: the row
    of ``j``. A centralised filter's pair row sets both.
``losses`` (L, 8) float64
    One row per interval of consecutive steps during which a sensed pair was closer than D_s:
    ``start_step, end_step, step_of_minimum, i, j, minimum_distance_m, x_m, y_m`` (x, y: the
    pair's midpoint at its minimum). At most ``max_losses`` intervals are
    kept (the statistic ``replay.loss_intervals`` counts all).
``airborne`` (F, N) bool, only when some aircraft was out of the airspace
    Which aircraft were in the airspace at the recorded step (from ``StepData.active`` where the
    simulator provides it: missions with spawn times or removal on arrival).
``closest`` (7,) float64
    ``step, i, j, distance_m, x_m, y_m, z_m`` of the smallest distance between sensed aircraft in
    the run (NaN when nobody was ever sensed, e.g. an unfiltered run).
"""

from __future__ import annotations

import math

import numpy as np

from ..sim import RecorderOutput, RunInfo, StepData

__all__ = ["ROW_OF_FIRST", "ROW_OF_SECOND", "ReplayRecorder"]

#: Bits of ``replay.active``: the row of the pair's first (lower-index) and second aircraft.
ROW_OF_FIRST, ROW_OF_SECOND = 1, 2

_FLOAT16_MAX = float(np.finfo(np.float16).max)
_XYZ = [0, 1, 3]


def active_bits(result) -> np.ndarray:
    """Per sensed pair (P,), which of its split rows is active (bits :data:`ROW_OF_FIRST`, ``_SECOND``).

    Parameters
    ----------
    result : FilterResult
        ``rows`` None (centralised) means one row per pair: both bits follow it.
    """
    pairs = result.pairs
    bits = np.zeros(len(pairs), dtype=np.uint8)
    if not len(pairs):
        return bits
    if result.rows is None:
        bits[np.asarray(result.row_active, dtype=bool)] = ROW_OF_FIRST | ROW_OF_SECOND
        return bits
    rows = result.rows
    active = np.asarray(result.row_active, dtype=bool)
    pair_index = rows.pair_index[active]
    value = np.where(rows.owner[active] == pairs[pair_index, 0], ROW_OF_FIRST, ROW_OF_SECOND).astype(np.uint8)
    np.bitwise_or.at(bits, pair_index, value)
    return bits


class ReplayRecorder:
    """Sensed pairs with ``h~`` and active rows at the recorded steps; losses and closest approach.

    Parameters
    ----------
    max_losses : int
        Loss-of-separation intervals kept (the rest are counted, not stored).

    Examples
    --------
    >>> import safewing as sw
    >>> scenario = sw.load_scenario("head-on", ["sim.duration=1.0"])
    >>> result = sw.simulate(scenario, record_every=20, recorders=[ReplayRecorder()])
    >>> result.extras["replay.frame_offsets"].shape, result.extras["replay.h"].dtype
    ((11,), dtype('float16'))
    """

    name = "replay"

    def __init__(self, max_losses: int = 10_000):
        self.max_losses = int(max_losses)

    #: It reads the filter's rows (which are active): the simulator takes the reference pipeline.
    needs_filter_result = True

    def start(self, info: RunInfo) -> None:
        self.every = info.record_every
        self.count = info.count
        self.d_safe = info.d_safe
        self.offsets = [0]
        self.pair_log: list[np.ndarray] = []
        self.h_log: list[np.ndarray] = []
        self.active_log: list[np.ndarray] = []
        self.open: dict[tuple[int, int], list[float]] = {}
        self.closed: list[list[float]] = []
        self.loss_count = 0
        self.closest = [math.nan] * 7
        self.airborne_log: list[np.ndarray | None] = []

    def record(self, step: StepData) -> None:
        out = step.result
        pairs = out.pairs
        if len(pairs):
            self._distances(step.k, step.states, pairs)
        elif self.open:
            self._close(set())
        if step.k % self.every:
            return
        self.offsets.append(self.offsets[-1] + len(pairs))
        airborne = getattr(step, "active", None)
        self.airborne_log.append(None if airborne is None else np.asarray(airborne, dtype=bool).copy())
        if len(pairs):
            self.pair_log.append(np.asarray(pairs))
            self.h_log.append(np.clip(out.h, -_FLOAT16_MAX, _FLOAT16_MAX).astype(np.float16))
            self.active_log.append(active_bits(out))

    def _distances(self, k: int, states: np.ndarray, pairs: np.ndarray) -> None:
        first, second = states[pairs[:, 0]][:, _XYZ], states[pairs[:, 1]][:, _XYZ]
        distance = np.linalg.norm(first - second, axis=1)
        nearest = int(np.argmin(distance))
        if not distance[nearest] >= self.closest[3]:  # also true while closest is NaN
            middle = 0.5 * (first[nearest] + second[nearest])
            self.closest = [k, *pairs[nearest].tolist(), float(distance[nearest]), *middle.tolist()]
        below = np.flatnonzero(distance < self.d_safe)
        if not below.size and not self.open:
            return
        seen = set()
        for index in below.tolist():
            key = (int(pairs[index, 0]), int(pairs[index, 1]))
            seen.add(key)
            d = float(distance[index])
            interval = self.open.get(key)
            if interval is None:
                middle = 0.5 * (first[index] + second[index])
                self.open[key] = [k, k, k, key[0], key[1], d, float(middle[0]), float(middle[1])]
                continue
            interval[1] = k
            if d < interval[5]:
                middle = 0.5 * (first[index] + second[index])
                interval[2], interval[5], interval[6], interval[7] = k, d, float(middle[0]), float(middle[1])
        self._close(seen)

    def _close(self, still_open: set) -> None:
        for key in [key for key in self.open if key not in still_open]:
            interval = self.open.pop(key)
            self.loss_count += 1
            if len(self.closed) < self.max_losses:
                self.closed.append(interval)

    def finish(self, final_states: np.ndarray) -> RecorderOutput:
        self._close(set())
        index_type = np.uint16 if self.count <= np.iinfo(np.uint16).max + 1 else np.int32
        pairs = np.concatenate(self.pair_log) if self.pair_log else np.empty((0, 2))
        arrays = {
            "frame_offsets": np.asarray(self.offsets, dtype=np.int64),
            "pairs": pairs.astype(index_type).reshape(-1, 2),
            "h": np.concatenate(self.h_log) if self.h_log else np.empty(0, dtype=np.float16),
            "active": np.concatenate(self.active_log) if self.active_log else np.empty(0, dtype=np.uint8),
            "losses": np.asarray(sorted(self.closed), dtype=float).reshape(-1, 8),
            "closest": np.asarray(self.closest, dtype=float),
        }
        if any(mask is not None for mask in self.airborne_log):
            everyone = np.ones(self.count, dtype=bool)
            arrays["airborne"] = np.array([everyone if m is None else m for m in self.airborne_log], dtype=bool)
        return RecorderOutput(arrays, {"loss_intervals": self.loss_count})
