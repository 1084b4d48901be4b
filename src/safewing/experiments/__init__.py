"""Experiments: the paper's (:mod:`.paper`, :mod:`.report`), the stress suite and the diagnosis."""

from .diagnose import DIAGNOSIS_COLUMNS, diagnose
from .paper import PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, examples, sensing_sweep, twenty
from .report import write_report
from .stress import STRESS_CASES, stress

__all__ = [
    "DIAGNOSIS_COLUMNS",
    "PAPER_SWEEP_RANGES",
    "PAPER_SWEEP_SEPARATION",
    "STRESS_CASES",
    "diagnose",
    "examples",
    "sensing_sweep",
    "stress",
    "twenty",
    "write_report",
]
