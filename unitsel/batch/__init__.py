"""``unitsel batch``: many videos from one loaded corpus (issue #15).

:mod:`~unitsel.batch.jobs` reads and checks the job list (CSV or JSONL),
:mod:`~unitsel.batch.runner` runs it in this process or N local ones, resumably, and
:mod:`~unitsel.batch.dask` on a Dask ``distributed`` cluster (the optional extra ``dask``).
The command is :mod:`unitsel.cli.batch`. Names load on first use.
"""

from unitsel.lazy import attach

__getattr__, __dir__ = attach(__name__, {
    "Job": "jobs", "InvalidJob": "jobs", "read_jobs": "jobs",
    "BatchSettings": "runner", "JobOutcome": "runner", "run_batch": "runner",
    "render_job": "runner", "summary_table": "runner",
})

__all__ = ["BatchSettings", "InvalidJob", "Job", "JobOutcome", "read_jobs", "render_job",
           "run_batch", "summary_table"]
