"""Many runs: jobs, and the one place work is spread over processes (:func:`run_jobs`)."""

from .jobs import Job, grid, local_executor, run_job, run_jobs

__all__ = ["Job", "grid", "local_executor", "run_job", "run_jobs"]
