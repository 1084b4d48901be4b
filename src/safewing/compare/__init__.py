"""One harness against the alternatives: safewing, ORCA (pyrvo) and BlueSky's MVP on the same encounters.

``safewing compare SPEC --methods ... --out DIR`` is :func:`load_specs` + :func:`compare` +
:func:`write_comparison`. Each method (:class:`~safewing.methods.Method`, by name from the one
registry :data:`safewing.methods.METHODS`) flies the same scenario: same aircraft, limits,
nominal guidance (the scenario's controller), dt, duration and recorders, and returns a
:class:`~safewing.methods.MethodRun` with the same :class:`~safewing.metrics.Summary` keys plus
arrival, delay, smoothness and throughput (:mod:`safewing.methods.base`).
"""

from ..methods import ARRIVAL_RADIUS, EXTRA_KEYS, METHODS, Method, MethodRun, MethodUnavailable, fly, get_method
from .harness import (
    COLUMNS,
    GROUPS,
    Comparison,
    check_comparison_folder,
    compare,
    format_value,
    load_specs,
    shipped_specs,
    write_comparison,
)

__all__ = [
    "ARRIVAL_RADIUS",
    "COLUMNS",
    "EXTRA_KEYS",
    "GROUPS",
    "METHODS",
    "Comparison",
    "Method",
    "MethodRun",
    "MethodUnavailable",
    "check_comparison_folder",
    "compare",
    "fly",
    "format_value",
    "get_method",
    "load_specs",
    "shipped_specs",
    "write_comparison",
]
