"""The range sensor: which pairs of aircraft can see each other.

Vehicle i knows vehicle j's state only when their 3-D distance is at most ``R`` (the paper's
sensing set ``S = {d_12 <= R^2}``). This module is the only view of the fleet a filter gets:
a pair outside range contributes nothing. In-range pairs are found with a KD-tree
(``scipy.spatial.cKDTree``), never an all-pairs loop; unlimited range gives every pair.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .dynamics import PX, PY, PZ


def positions(states: np.ndarray) -> np.ndarray:
    """3-D positions ``[px, py, pz]`` of states of shape (N, 4); shape (N, 3)."""
    return states[:, [PX, PY, PZ]]


def sensed_pairs(states: np.ndarray, sensing_range: float) -> np.ndarray:
    """Pairs ``(i, j)`` with ``i < j`` whose 3-D distance is ``<= sensing_range``.

    Parameters
    ----------
    states : ndarray, shape (N, 4)
    sensing_range : float
        Metres; ``math.inf`` for unlimited sensing.

    Returns
    -------
    ndarray, shape (P, 2), int64
        Sorted lexicographically, so every aircraft sees its neighbours in id order whatever
        the rest of the fleet does.
    """
    count = states.shape[0]
    if count < 2:
        return np.empty((0, 2), dtype=np.int64)
    if math.isinf(sensing_range):
        first, second = np.triu_indices(count, k=1)
        return np.column_stack([first, second]).astype(np.int64)
    pairs = cKDTree(positions(states)).query_pairs(sensing_range, output_type="ndarray")
    if pairs.size == 0:
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.sort(pairs.astype(np.int64), axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]


def pair_distances(states: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """3-D distances of the given pairs, shape (P,)."""
    p = positions(states)
    return np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)


def nearest_distance(states: np.ndarray) -> float:
    """The smallest 3-D distance between any two aircraft (inf for fewer than two)."""
    if states.shape[0] < 2:
        return math.inf
    distance, _ = cKDTree(positions(states)).query(positions(states), k=2)
    return float(distance[:, 1].min())
