"""Running a batch: every job rendered with one loaded corpus and synthesiser per process.

Where the jobs run (:func:`run_batch`)
    ``workers=1``: in this process. ``workers=N``: N local processes (forked after the heavy
    modules are imported, so each starts in milliseconds),
    each opening the corpus once and keeping its :class:`~unitsel.synthesizer.Synthesizer`
    (the background is tracked once per process). ``engine="dask"``: the jobs are mapped to
    the workers of a Dask ``distributed`` cluster (a ``LocalCluster`` of N processes, or the
    scheduler at ``scheduler``), each reading the corpus from its path — a path all workers
    see.

Resuming
    A job whose ``OUTDIR/NAME.mp4`` exists is skipped: outputs are written to a temporary file
    beside the final name and renamed when complete (:mod:`unitsel.files`), so an existing
    name is a finished video. A batch killed in the middle (even ``kill -9``) loses only the
    jobs in flight: the local workers watch their parent and exit within a second of its
    death, and the next run removes their temporaries. A worker that dies marks the jobs it
    was running ``crashed``; the others go on in a fresh pool.
"""

from __future__ import annotations

import atexit
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from unitsel.batch.jobs import InvalidJob, Job
from unitsel.errors import UnitselError
from unitsel.files import watch_parent

#: Outcomes that count as success.
SUCCESS = ("done", "skipped")


@dataclass(frozen=True)
class BatchSettings:
    """What every job shares: the corpus, where outputs go, the default search weights and
    the JOBS file (named in failure messages)."""

    corpus: str
    outdir: str
    alpha: float
    beta: float
    jobs_file: str = "JOBS"


@dataclass
class JobOutcome:
    """What happened to one job (a row of the summary table)."""

    name: str
    line: int
    status: str  # done, skipped, invalid, failed, error, crashed
    seconds: float | None = None
    duration: float | None = None
    joins: int | None = None
    backoffs: int | None = None
    reason: str = ""
    clips: list[int] = field(default_factory=list)
    worker: str = ""
    started: float | None = None  # wall-clock time (time.time()) the job began and ended
    finished: float | None = None

    @property
    def real_time_factor(self) -> float | None:
        """Seconds of video made per second of work."""
        if self.seconds and self.duration is not None:
            return self.duration / self.seconds
        return None

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "real_time_factor": self.real_time_factor}


# --- in a worker -------------------------------------------------------------------------------

_LOCAL = threading.local()


def worker_synthesizer(settings: BatchSettings):
    """This process's (and thread's) :class:`~unitsel.synthesizer.Synthesizer` of the
    settings' corpus, opened on first use and kept."""
    cache: dict = getattr(_LOCAL, "synthesizers", None)
    if cache is None:
        cache = _LOCAL.synthesizers = {}
        atexit.register(close_synthesizers, cache)
    key = settings.corpus  # alpha and beta are set per job (render_job)
    if key not in cache:
        from unitsel.corpus import Corpus
        from unitsel.synthesizer import Synthesizer

        cache[key] = Synthesizer(Corpus.open(settings.corpus), alpha=settings.alpha,
                                 beta=settings.beta)
    return cache[key]


def close_synthesizers(cache: dict | None = None) -> None:
    """Close the kept synthesisers (their background decoders) and corpora: at the end of a
    batch in this process, and at the exit of a worker (before the interpreter tears the
    modules down, which would leave FFmpeg's log hook to complain)."""
    cache = getattr(_LOCAL, "synthesizers", None) if cache is None else cache
    while cache:
        _, synthesizer = cache.popitem()
        synthesizer.close()
        synthesizer.corpus.close()


def output_path(job: Job, settings: BatchSettings) -> Path:
    return Path(settings.outdir) / job.output_name


def render_job(job: Job, settings: BatchSettings) -> JobOutcome:
    """Make one job's video (skipped when it exists); never raises for the job's own
    failures, which come back as the outcome's status and reason."""
    out = output_path(job, settings)
    worker = f"{os.uname().nodename}:{os.getpid()}"
    if out.exists():
        return JobOutcome(job.name, job.line, "skipped", worker=worker)
    clock, started = time.perf_counter(), time.time()
    try:
        synthesizer = worker_synthesizer(settings)
        synthesizer.alpha = settings.alpha if job.alpha is None else job.alpha
        synthesizer.beta = settings.beta if job.beta is None else job.beta
        result = synthesizer.synthesize(text=job.text, alignment=job.alignment,
                                        audio=job.audio, lang=job.lang, rate=job.rate)
        result.save(out)
    except UnitselError as error:
        return JobOutcome(job.name, job.line, "failed",
                          seconds=time.perf_counter() - clock,
                          reason=f"{settings.jobs_file}:{job.line}: {error}", worker=worker,
                          started=started, finished=time.time())
    except Exception as error:  # a bug of unitsel: the job fails, the batch goes on
        return JobOutcome(job.name, job.line, "error", seconds=time.perf_counter() - clock,
                          reason=f"{settings.jobs_file}:{job.line}: unitsel bug: "
                          f"{type(error).__name__}: {error}\n{traceback.format_exc()}",
                          worker=worker, started=started, finished=time.time())
    selection = result.selection
    return JobOutcome(job.name, job.line, "done", seconds=time.perf_counter() - clock,
                      duration=result.duration, joins=int(selection.n_joins),
                      backoffs=len(selection.backoffs),
                      clips=[int(c) for c in selection.clips], worker=worker,
                      started=started, finished=time.time())


def _watch_parent(parent: int) -> None:
    """In a local worker: exit as soon as the batch process ``parent`` is gone (killed), so no
    worker renders on for a batch nobody waits for."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the batch process's to handle
    _LOCAL.synthesizers = None  # never a synthesiser (an open decoder) forked from the parent
    watch_parent(parent)


# --- the batch ---------------------------------------------------------------------------------

Progress = Callable[[JobOutcome], None]


def run_batch(jobs: Sequence[Job], settings: BatchSettings, *, workers: int = 1,
              engine: str = "local", scheduler: str | None = None,
              progress: Progress | None = None) -> list[JobOutcome]:
    """Run ``jobs`` (module docstring) and return their outcomes in job order; the finished
    ones are skipped without starting a worker for them.

    ``engine``: ``"local"`` (``workers`` processes; 1 = this process) or ``"dask"`` (a
    ``LocalCluster`` of ``workers`` processes, or the cluster of ``scheduler``)."""
    if workers < 1:
        raise UnitselError(f"--workers must be at least 1, got {workers}")
    Path(settings.outdir).mkdir(parents=True, exist_ok=True)
    outcomes: dict[str, JobOutcome] = {}
    todo = []
    for job in jobs:
        if output_path(job, settings).exists():
            outcomes[job.name] = JobOutcome(job.name, job.line, "skipped")
            if progress:
                progress(outcomes[job.name])
        else:
            todo.append(job)

    def record(outcome: JobOutcome) -> None:
        outcomes[outcome.name] = outcome
        if progress:
            progress(outcome)

    if todo:
        if engine == "dask":
            from unitsel.batch.dask import run_on_dask

            run_on_dask(todo, settings, workers, scheduler, record)
        elif engine != "local":
            raise UnitselError(f"unknown engine {engine!r}: use local or dask")
        elif workers == 1 or len(todo) == 1:
            try:
                for job in todo:
                    record(render_job(job, settings))
            finally:
                close_synthesizers()
        else:
            _run_local_pool(todo, settings, workers, record)
    return [outcomes[job.name] for job in jobs]


def prepare_fork(jobs: Sequence[Job], settings: BatchSettings) -> None:
    """Import what the jobs need once, before the workers fork, so each inherits it instead of
    importing it: the synthesis, PyAV, the alignment readers (when a job has an alignment) and
    the front-end modules of each language a text job uses (each worker still maps its
    tables). Measured on 12 GRID alignment jobs: a worker's first job took 0.6 s more CPU
    than the next ones with the synthesis alone imported here (PyAV, the readers and the
    English tables 0.3-0.4 s of it, in every worker).
    The compiled search is not loaded: small lattices are searched in numpy
    (:func:`unitsel.select.viterbi.search`), and a worker that meets a large one loads the
    kernel from numba's cache itself. Nothing stays open across the fork (no corpus, decoder
    or espeak-ng)."""
    import unitsel.synthesizer
    from unitsel.media.video import load_pyav

    load_pyav()
    if any(job.alignment for job in jobs):
        import unitsel.alignment
    languages = {job.lang for job in jobs if job.text}
    if None in languages:  # the corpus's language (opened and closed before the fork)
        from unitsel.corpus import Corpus

        try:
            with Corpus.open(settings.corpus) as corpus:
                languages.add(corpus.language)
        except (OSError, UnitselError):  # each job reports the corpus itself
            languages.update(("en", "zh"))
    if "en" in languages:
        import unitsel.text.english
    if "zh" in languages:
        import unitsel.text.mandarin  # noqa: F401


def _run_local_pool(jobs: Sequence[Job], settings: BatchSettings, workers: int,
                    record: Callable[[JobOutcome], None]) -> None:
    """``jobs`` on ``workers`` forked processes, at most ``workers`` in flight; a pool whose
    worker died is replaced and its jobs in flight are reported ``crashed``."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    if method == "fork":
        prepare_fork(jobs, settings)
    queue = list(reversed(jobs))
    while queue:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(queue)),
                                   mp_context=multiprocessing.get_context(method),
                                   initializer=_watch_parent, initargs=(os.getpid(),))
        running: dict = {}
        broken = False
        try:
            while queue or running:
                while queue and len(running) < workers and not broken:
                    job = queue.pop()
                    running[pool.submit(render_job, job, settings)] = job
                if not running:
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    job = running.pop(future)
                    try:
                        record(future.result())
                    except BrokenProcessPool:
                        broken = True
                        record(JobOutcome(job.name, job.line, "crashed", reason=(
                            f"{settings.jobs_file}:{job.line}: a worker process died while "
                            "this job was running (killed, or out of memory); run the batch "
                            "again to retry it")))
                if broken and not running:
                    break
        except KeyboardInterrupt:  # do not wait for the jobs in flight: the workers watch this
            pool.shutdown(wait=False, cancel_futures=True)  # process and exit when it does
            raise
        pool.shutdown(wait=True, cancel_futures=True)


# --- the summary -------------------------------------------------------------------------------

def invalid_outcomes(invalid: Iterable[InvalidJob]) -> list[JobOutcome]:
    return [JobOutcome(bad.name, bad.line, "invalid", reason=bad.reason) for bad in invalid]


def exit_status(outcomes: Sequence[JobOutcome]) -> int:
    """0 when every job is done or skipped; 1 when one hit a unitsel bug or crashed; else 2
    (invalid or failed jobs: the user's input)."""
    statuses = {o.status for o in outcomes}
    if statuses <= set(SUCCESS):
        return 0
    return 1 if statuses & {"error", "crashed"} else 2


def summary_table(outcomes: Sequence[JobOutcome]) -> str:
    """The per-job table (seconds, real-time factor, joins, backoffs, status) and the reasons
    of the jobs that did not finish."""
    def cell(value, spec: str) -> str:
        return "-".rjust(int(spec.split(".")[0].rstrip("df"))) if value is None else format(
            value, spec)

    width = max([3, *(len(o.name) for o in outcomes)])
    lines = [f"{'job':<{width}}  {'status':<8} {'seconds':>8} {'x real time':>11} "
             f"{'joins':>5} {'backoffs':>8}"]
    for o in outcomes:
        lines.append(f"{o.name:<{width}}  {o.status:<8} {cell(o.seconds, '8.2f')} "
                     f"{cell(o.real_time_factor, '11.1f')} {cell(o.joins, '5d')} "
                     f"{cell(o.backoffs, '8d')}")
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.status] = counts.get(o.status, 0) + 1
    lines.append(", ".join(f"{n} {status}" for status, n in counts.items()))
    for o in outcomes:
        if o.reason:
            lines.append(f"{o.status}: {o.reason.splitlines()[0]}")
    return "\n".join(lines)


def print_progress_bar(total: int, quiet: bool):
    """A tqdm bar over ``total`` jobs on stderr (None when quiet), and its update function."""
    if quiet or total == 0:
        return None, None
    from unitsel.progress import progress_bar

    bar = progress_bar("batch", "job", total)

    def update(outcome: JobOutcome) -> None:
        bar.set_postfix_str(f"{outcome.name}: {outcome.status}", refresh=False)
        bar.update(1)

    return bar, update


__all__ = ["SUCCESS", "BatchSettings", "JobOutcome", "close_synthesizers", "exit_status",
           "invalid_outcomes", "output_path", "prepare_fork", "print_progress_bar", "render_job",
           "run_batch", "summary_table", "worker_synthesizer"]
