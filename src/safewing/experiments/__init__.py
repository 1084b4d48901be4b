"""Experiments: the paper's (:mod:`.paper`, :mod:`.report`), the stress suite and the diagnosis."""

from .diagnosis import (
    DIAGNOSIS_COLUMNS,
    SHARED_TURN_FRACTION,
    STUCK_COLUMNS,
    Diagnosis,
    diagnose,
    diagnose_run,
    stuck_groups,
)
from .paper import PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, examples, sensing_sweep, twenty
from .report import write_report
from .stress import STRESS_CASES, stress

__all__ = [
    "DIAGNOSIS_COLUMNS",
    "PAPER_SWEEP_RANGES",
    "PAPER_SWEEP_SEPARATION",
    "SHARED_TURN_FRACTION",
    "STRESS_CASES",
    "STUCK_COLUMNS",
    "Diagnosis",
    "diagnose",
    "diagnose_run",
    "examples",
    "sensing_sweep",
    "stress",
    "stuck_groups",
    "twenty",
    "write_report",
]
