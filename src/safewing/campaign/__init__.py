"""Many runs: jobs and campaigns.

A :class:`Job` is one run to do (:mod:`~safewing.campaign.jobs`); jobs are spread over processes
by :func:`safewing.executors.run_jobs`. A campaign (:mod:`~safewing.campaign.spec`) draws
encounters from generators (:mod:`~safewing.campaign.encounters`), runs them with their
unfiltered twins on an executor (:mod:`~safewing.campaign.driver`: serial, process pool, Dask)
into a campaign folder (:mod:`~safewing.campaign.folder`) with a resumable SQLite ledger
(:mod:`~safewing.campaign.ledger`) and reports rates with confidence intervals
(:mod:`~safewing.campaign.stats`, :mod:`~safewing.campaign.report`). See docs/campaigns.md.
"""

from .driver import batch_size, check_methods, estimate, expand, rerun, run_campaign
from .jobs import Job, grid, run_job
from .ledger import LEDGER_NAME, read_rows
from .report import write_report
from .spec import load_spec, override_spec

__all__ = [
    "LEDGER_NAME",
    "Job",
    "batch_size",
    "check_methods",
    "estimate",
    "expand",
    "grid",
    "load_spec",
    "override_spec",
    "read_rows",
    "rerun",
    "run_campaign",
    "run_job",
    "write_report",
]
