"""Experiments: the paper's, the stress suite and the diagnosis.

The paper's are :mod:`~safewing.experiments.paper` and :mod:`~safewing.experiments.report`.

The diagnosis (``safewing diagnose``) is the closest pair before a violation
(:mod:`.closest_pair`) and the groups of aircraft stuck together (:mod:`.stuck`). The
identification (``safewing identify``, :mod:`~safewing.experiments.identification`) measures a plant's step responses.
"""

from .closest_pair import DIAGNOSIS_COLUMNS, Diagnosis, diagnose, diagnose_run
from .identification import IDENTIFY_FILES, Identification, identify, write_identification
from .paper import PAPER_SWEEP_RANGES, PAPER_SWEEP_SEPARATION, examples, sensing_sweep, twenty
from .report import write_report
from .stress_suite import STRESS_CASES, stress
from .stuck import SHARED_TURN_FRACTION, STUCK_COLUMNS, stuck_groups

__all__ = [
    "DIAGNOSIS_COLUMNS",
    "IDENTIFY_FILES",
    "PAPER_SWEEP_RANGES",
    "PAPER_SWEEP_SEPARATION",
    "SHARED_TURN_FRACTION",
    "STRESS_CASES",
    "STUCK_COLUMNS",
    "Diagnosis",
    "Identification",
    "diagnose",
    "diagnose_run",
    "examples",
    "identify",
    "sensing_sweep",
    "stress",
    "stuck_groups",
    "twenty",
    "write_identification",
    "write_report",
]
