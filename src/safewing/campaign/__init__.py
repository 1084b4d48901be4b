"""Many runs: jobs, the one place work is spread over processes (:func:`run_jobs`), and campaigns.

A campaign (:mod:`~safewing.campaign.spec`) draws encounters from generators
(:mod:`~safewing.campaign.encounters`), runs them with their unfiltered twins on an executor
(:mod:`~safewing.campaign.driver`: serial, process pool, Dask) into a campaign folder
(:mod:`~safewing.campaign.folder`) with a resumable SQLite ledger
(:mod:`~safewing.campaign.ledger`) and reports rates with confidence intervals
(:mod:`~safewing.campaign.stats`, :mod:`~safewing.campaign.report`). See docs/campaigns.md.
"""

from .jobs import Job, grid, local_executor, run_job, run_jobs

__all__ = ["Job", "grid", "local_executor", "run_job", "run_jobs"]
