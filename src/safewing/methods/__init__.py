"""Who avoids: safewing's filter, ORCA (pyrvo), BlueSky's MVP and unfiltered flight, in one registry.

:data:`METHODS` maps a name to a factory of a :class:`Method`; :func:`get_method` makes one. The
comparison (``safewing compare --methods``, :mod:`safewing.compare`) and campaigns (a variant's
``method``, :mod:`safewing.campaign`) take the same names (:mod:`~safewing.methods.registry`).
Every method flies the same scenario (same aircraft, limits, nominal guidance, dt, duration and
recorders) and returns a :class:`MethodRun`: the :class:`~safewing.metrics.Summary` keys plus
arrival, delay, smoothness and throughput (:mod:`~safewing.methods.base`). The peers:
:mod:`~safewing.methods.orca`, :mod:`~safewing.methods.mvp`.
"""

from .base import (
    ARRIVAL_RADIUS,
    EXTRA_KEYS,
    ArrivalRecorder,
    Method,
    MethodRun,
    MethodUnavailable,
    SmoothnessRecorder,
    comparison_recorders,
    fly,
    method_run,
    record_every_for,
)
from .registry import METHODS, SCENARIO_METHOD, get_method

__all__ = [
    "ARRIVAL_RADIUS",
    "EXTRA_KEYS",
    "METHODS",
    "SCENARIO_METHOD",
    "ArrivalRecorder",
    "Method",
    "MethodRun",
    "MethodUnavailable",
    "SmoothnessRecorder",
    "comparison_recorders",
    "fly",
    "get_method",
    "method_run",
    "record_every_for",
]
