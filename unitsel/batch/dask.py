"""``unitsel batch --dask`` / ``--scheduler ADDRESS``: the jobs mapped to Dask workers.

Dask ``distributed`` is an optional dependency (``pip install 'unitsel[dask]'``). Without a
scheduler address a ``LocalCluster`` of ``workers`` processes (one thread each) runs on this
machine; with one, the jobs go to that cluster's workers, which must see the corpus and the
output folder at the same paths (shared storage) and have unitsel installed. Each worker
process opens the corpus once (:func:`unitsel.batch.runner.worker_synthesizer`) and keeps it for
the jobs it is given.
"""

from __future__ import annotations

import argparse
import logging
import uuid
from collections.abc import Callable, Sequence

from unitsel.batch.jobs import Job
from unitsel.batch.runner import BatchSettings, JobOutcome, render_job
from unitsel.errors import UnitselError


def add_engine_arguments(parser: argparse.ArgumentParser, work: str, shared: str) -> None:
    """``--dask`` and ``--scheduler ADDRESS`` (exclusive) for a command that runs ``work`` on
    Dask workers; ``shared`` says what every worker must see at the same paths."""
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--dask", action="store_true",
                        help=f"{work} on a Dask LocalCluster of N (--workers) processes (needs "
                        "pip install 'unitsel[dask]')")
    engine.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"{work} on the Dask cluster of this scheduler (tcp://HOST:8786); "
                        f"every worker must see {shared} at the same paths")


def check_distributed():
    """The ``distributed`` module, or a ``UnitselError`` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise UnitselError("--dask and --scheduler need Dask distributed: pip install "
                           "'unitsel[dask]'") from None
    return distributed


def open_client(scheduler: str | None, workers: int):
    """``(client, cluster)``: a ``distributed.Client`` of the scheduler at the address
    ``scheduler``, or, when it is None, of a new ``LocalCluster`` of ``workers`` processes of
    one thread each (``cluster``; None for an address). The caller closes both (the cluster
    after the client). Used by ``unitsel batch`` and ``corpus-tools build``.

    Raises
    ------
    UnitselError
        Without distributed installed, or when the scheduler cannot be reached (a wrong
        address scheme included).
    """
    distributed = check_distributed()
    if scheduler is None:
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           silence_logs=logging.WARNING)
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError, TypeError) as error:  # ValueError: a bad
        # address ("unknown address scheme")
        raise UnitselError(f"--scheduler {scheduler}: cannot reach the Dask scheduler "
                           f"{scheduler} ({error})") from None


def run_on_dask(jobs: Sequence[Job], settings: BatchSettings, workers: int,
                scheduler: str | None, record: Callable[[JobOutcome], None]) -> None:
    """Run ``jobs`` on a Dask cluster, calling ``record`` with each outcome as it arrives."""
    distributed = check_distributed()
    client, cluster = open_client(scheduler, workers)
    try:
        with client:
            batch = uuid.uuid4().hex[:12]  # keys unique to this batch on a shared scheduler
            futures = {client.submit(render_job, job, settings, pure=False,
                                     key=f"unitsel-batch-{batch}-{job.line}-{job.name}"): job
                       for job in jobs}
            for future in distributed.as_completed(futures):
                job = futures[future]
                try:
                    record(future.result())
                except Exception as error:  # a worker died with the job (KilledWorker) etc.
                    record(JobOutcome(job.name, job.line, "crashed", reason=(
                        f"{settings.jobs_file}:{job.line}: the Dask worker running it failed "
                        f"({type(error).__name__}: {error}); run the batch again to retry "
                        "it")))
    finally:
        if cluster is not None:
            cluster.close()


__all__ = ["add_engine_arguments", "check_distributed", "open_client", "run_on_dask"]
