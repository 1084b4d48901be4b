"""Shared timing helper of the benchmark scripts."""

from __future__ import annotations

import math
import time


def best_time(function, repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls of ``function()``, seconds."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best
