"""Independent worlds packed as contiguous blocks of one fleet: who may sense whom.

:class:`Worlds` finds each world's sensed pairs and nearest distances with the same arithmetic
as :func:`safewing.sensing.ideal.sensed_pairs` and :func:`~safewing.sensing.ideal.nearest_distance`
of each world alone (the same bits), with per-world reductions for the recorders.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ParameterError
from .ideal import positions

__all__ = ["BRUTE_FORCE_PAIRS_PER_AIRCRAFT", "Worlds"]


#: :meth:`Worlds.pairs` tests every pair of each world (instead of a KD-tree search) when the
#: worlds have at most this many pairs per aircraft (worlds of up to about 60 aircraft).
BRUTE_FORCE_PAIRS_PER_AIRCRAFT = 30


class Worlds:
    """Independent worlds packed as contiguous blocks of one fleet: who may sense whom.

    Parameters
    ----------
    counts : sequence of int
        Aircraft per world, in fleet order (world ``w`` owns the aircraft
        ``offsets[w] .. offsets[w] + counts[w] - 1``).

    Notes
    -----
    Distances are those of :func:`safewing.sensing.sensed_pairs` and
    :func:`safewing.sensing.nearest_distance` bit for bit: the squared distance summed over x, y,
    z in that order, compared with ``R * R`` (what ``cKDTree`` does), so a world packed with
    others sees exactly the pairs it sees alone.
    """

    def __init__(self, counts: Sequence[int]):
        self.counts = np.array(counts, dtype=np.int64).reshape(-1)
        if not len(self.counts) or np.any(self.counts < 1):
            raise ParameterError(f"counts: expected one count >= 1 per world, got {list(counts)!r}")
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(np.int64)
        self.total = int(self.counts.sum())
        self.world = np.repeat(np.arange(len(self.counts)), self.counts)
        self.local = np.arange(self.total) - self.offsets[self.world]
        self._pair_count = int(np.sum(self.counts * (self.counts - 1) // 2))
        self._all_pairs: np.ndarray | None = None
        self._squared: tuple[np.ndarray, np.ndarray] | None = None
        self._blocks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._any_two = False

    def __len__(self) -> int:
        return len(self.counts)

    def block(self, w: int) -> slice:
        """The fleet indices of world ``w``."""
        start = int(self.offsets[w])
        return slice(start, start + int(self.counts[w]))

    def segment_max(self, values: np.ndarray) -> np.ndarray:
        """Per-world maximum of per-aircraft ``values`` (N, ...) -> (W, ...)."""
        return np.maximum.reduceat(values, self.offsets, axis=0)

    def segment_sum(self, values: np.ndarray) -> np.ndarray:
        """Per-world sum of per-aircraft ``values`` (N, ...) -> (W, ...)."""
        return np.add.reduceat(values, self.offsets, axis=0)

    @property
    def all_pairs(self) -> np.ndarray:
        """Every pair ``(i, j)``, ``i < j``, of one world, (P, 2) int64, sorted lexicographically."""
        if self._all_pairs is None:
            blocks = []
            for offset, count in zip(self.offsets.tolist(), self.counts.tolist(), strict=True):
                first, second = np.triu_indices(count, k=1)
                blocks.append(np.column_stack([first, second]).astype(np.int64) + offset)
            self._all_pairs = np.concatenate(blocks) if blocks else np.empty((0, 2), dtype=np.int64)
        return self._all_pairs

    def _all_squared(self, p: np.ndarray) -> np.ndarray:
        """Squared distance of every pair of :attr:`all_pairs` at positions ``p`` (N, 3); the
        last result is kept, so the sensor's search and the separation metric of one step share it."""
        if self._squared is not None and self._squared[0].shape == p.shape and np.array_equal(self._squared[0], p):
            return self._squared[1]
        squared = _squared_distance(p, self.all_pairs)
        self._squared = (p.copy(), squared)
        return squared

    def pairs(self, states: np.ndarray, sensing_range: float) -> np.ndarray:
        """Pairs of one world within ``sensing_range`` (3-D), as :func:`~safewing.sensing.sensed_pairs`.

        Parameters
        ----------
        states : ndarray (N, 4)
        sensing_range : float
            m (``math.inf``: every pair of a world).

        Returns
        -------
        ndarray (P, 2) int64
            ``i < j``, sorted lexicographically (so by world, then as each world alone).
        """
        if math.isinf(sensing_range):
            return self.all_pairs
        p = positions(states)
        if self._pair_count <= BRUTE_FORCE_PAIRS_PER_AIRCRAFT * self.total:
            # Small worlds: every pair of each world, kept by the same squared-distance test as
            # below (the KD-tree only proposes candidates), already in lexicographic order.
            return self.all_pairs[self._all_squared(p) <= sensing_range * sensing_range]
        if len(self) == 1:
            search = p
        else:  # worlds side by side along x, further apart than R: the search alone is offset
            span = float(p[:, 0].max() - p[:, 0].min()) + 2.0 * sensing_range + 1.0
            search = p.copy()
            search[:, 0] += self.world * span
        radius = sensing_range * (1.0 + 1e-9) + 1e-6
        from scipy.spatial import cKDTree  # only the reference path needs it (see sensing.py)

        candidates = cKDTree(search).query_pairs(radius, output_type="ndarray")
        if candidates.size == 0:
            return np.empty((0, 2), dtype=np.int64)
        candidates = np.sort(candidates.astype(np.int64), axis=1)
        keep = _squared_distance(p, candidates) <= sensing_range * sensing_range
        candidates = candidates[keep]
        return candidates[np.lexsort((candidates[:, 1], candidates[:, 0]))]

    def nearest(self, states: np.ndarray, closer_than: float) -> tuple[np.ndarray, np.ndarray]:
        """Smallest distance per world and the pairs closer than ``closer_than``, as
        :func:`~safewing.sensing.nearest_distance` of each world alone.

        Returns
        -------
        (ndarray (W,), ndarray (C, 2) int64)
            ``inf`` for a world of one aircraft; pairs in fleet indices, ``i < j``.
        """
        pairs = self.all_pairs
        squared = self._all_squared(positions(states))
        owner, two, paired, starts = self._pair_blocks()
        least = np.full(len(self), np.inf)
        if len(squared):  # each world's pairs are one block of all_pairs: a segment minimum
            least[paired] = np.minimum.reduceat(squared, starts)
        distance = np.sqrt(least)
        # Alone, two aircraft are close when closer than closer_than; more, when the smallest
        # distance is and then by cKDTree.query_pairs(closer_than * (1 - 1e-12)).
        limit = closer_than * (1.0 - 1e-12)
        if not self._any_two:
            close = (squared <= limit * limit) & (distance[owner] < closer_than)
        else:
            close = np.where(
                two, np.sqrt(squared) < closer_than, (squared <= limit * limit) & (distance[owner] < closer_than)
            )
        return distance, np.compress(close, pairs, axis=0)

    def _pair_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per pair of :attr:`all_pairs`: its world and whether that world has two aircraft; the
        worlds with pairs and where their blocks start (computed once)."""
        if self._blocks is None:
            owner = self.world[self.all_pairs[:, 0]]
            two = self.counts[owner] == 2
            paired = np.flatnonzero(self.counts >= 2)
            sizes = self.counts[paired] * (self.counts[paired] - 1) // 2
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            self._blocks = (owner, two, paired, starts)
            self._any_two = bool(two.any())
        return self._blocks


def _squared_distance(p: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    # np.take with contiguous indices: the same rows as p[pairs[:, 0]], several times faster.
    d = np.take(p, np.ascontiguousarray(pairs[:, 0]), axis=0) - np.take(p, np.ascontiguousarray(pairs[:, 1]), axis=0)
    return d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
