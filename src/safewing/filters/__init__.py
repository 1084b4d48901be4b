"""Safety filters: constraint rows, the small-QP solver seam, decentralised and centralised."""

from .qp import QPBatchSolution, solve_batch, solve_reference
from .rows import PairTerms, SplitRows, pair_terms, split_rows
from .safety_filter import (
    FALLBACK,
    INFEASIBLE,
    MODES,
    OPTIMAL,
    STATUS_NAMES,
    UNCONSTRAINED,
    WEIGHTS,
    FilterResult,
    SafetyFilter,
    Unfiltered,
)

__all__ = [
    "FALLBACK",
    "INFEASIBLE",
    "MODES",
    "OPTIMAL",
    "STATUS_NAMES",
    "UNCONSTRAINED",
    "WEIGHTS",
    "FilterResult",
    "PairTerms",
    "QPBatchSolution",
    "SafetyFilter",
    "SplitRows",
    "Unfiltered",
    "pair_terms",
    "solve_batch",
    "solve_reference",
    "split_rows",
]
