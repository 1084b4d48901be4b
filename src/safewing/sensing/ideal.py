"""The range sensor: which pairs of aircraft can see each other.

Vehicle i knows vehicle j's state only when their 3-D distance is at most ``R`` (the paper's
sensing set ``S = {d_12 <= R^2}``). This module is the only view of the fleet a filter gets:
a pair outside range contributes nothing. In-range pairs are found with a KD-tree
(``scipy.spatial.cKDTree``), never an all-pairs loop; unlimited range gives every pair.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics import PX, PY, PZ

__all__ = ["nearest_distance", "positions", "sensed_pairs"]


def positions(states: np.ndarray) -> np.ndarray:
    """3-D positions ``[px, py, pz]`` of states of shape (N, 4); shape (N, 3).

    Parameters
    ----------
    states : ndarray (N, 4)
        ``[px, py, theta, pz]``, m, m, rad, m.
    """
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
    from scipy.spatial import cKDTree  # here: a run on the compiled engine never imports scipy.spatial

    pairs = cKDTree(positions(states)).query_pairs(sensing_range, output_type="ndarray")
    if pairs.size == 0:
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.sort(pairs.astype(np.int64), axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]


def nearest_distance(states: np.ndarray, closer_than: float = 0.0) -> tuple[float, np.ndarray]:
    """The smallest 3-D distance in the fleet, and the pairs closer than ``closer_than``.

    Parameters
    ----------
    states : ndarray, shape (N, 4)
    closer_than : float
        Metres; pairs ``(i, j)``, ``i < j``, strictly closer than this are returned.

    Returns
    -------
    (float, ndarray of shape (K, 2) int64)
        ``inf`` and no pairs for fewer than two aircraft.
    """
    none = np.empty((0, 2), dtype=np.int64)
    if states.shape[0] < 2:
        return math.inf, none
    p = positions(states)
    if states.shape[0] == 2:  # summed over x, y, z in order, as the KD-tree does for more
        d = p[0] - p[1]
        distance = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        return distance, (np.array([[0, 1]]) if distance < closer_than else none)
    from scipy.spatial import cKDTree

    tree = cKDTree(p)
    distance = float(tree.query(p, k=2)[0][:, 1].min())
    if distance >= closer_than:
        return distance, none
    pairs = tree.query_pairs(closer_than * (1.0 - 1e-12), output_type="ndarray")
    return distance, np.sort(pairs.astype(np.int64), axis=1)
