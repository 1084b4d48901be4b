"""Safety filters: constraint rows, the small-QP solver seam, decentralised and centralised.

The public names are the filters and their result; the rows, the QP entry point and its oracles
are in their modules (:mod:`~safewing.filters.rows`, :mod:`~safewing.filters.qp`,
:mod:`~safewing.filters.qp_reference`).
"""

from .safety_filter import (
    MODES,
    STATUS_NAMES,
    WEIGHTS,
    FilterResult,
    SafetyFilter,
    SafetyFilterLike,
    Unfiltered,
)
from .status import FilterStatus, QPStatus

__all__ = [
    "MODES",
    "STATUS_NAMES",
    "WEIGHTS",
    "FilterResult",
    "FilterStatus",
    "QPStatus",
    "SafetyFilter",
    "SafetyFilterLike",
    "Unfiltered",
]
