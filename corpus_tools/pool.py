"""Where a corpus build measures its recordings: here, in a pool of worker processes, or on Dask.

A build asks a *measurer* for two things: the face size of a few probe videos (which sets the
patch resolution, ``corpus_tools.build.choose_patch_geometry``) and the measurements of every
recording, in input order (``corpus_tools.measure.measure_recording``). The measurements come
back as ``("ok", RecordingTrack)`` or ``("error", message)``: a recording that cannot be
measured is reported and the others go on, so the build can name every failure. The corpus is
written in one place, the build's own process, through the one corpus writer.

:class:`LocalMeasurer`
    Measures in this process (``--workers 1``).
:class:`MeasurePool`
    ``N`` worker processes that start once, before the first recording, and stay: each has dlib's
    models loaded once, runs OpenCV on one thread (the workers already fill the cores), watches its
    parent and exits within :data:`unitsel.files.PARENT_POLL` seconds of its death. Where the
    platform has a fork server (Linux, macOS), the workers are forked from it after it has imported
    the measuring code and loaded the models once (:data:`PRELOAD`), so each starts in milliseconds
    and shares the models' memory; spawned workers would spend ~3 s of CPU each on imports and the
    100 MB predictor, a third of a 40-clip build on two cores. (Forking the build's own process
    instead is not safe: a worker hangs in OpenCV when the parent had used OpenCV's threads.)
    Recordings are streamed to the workers, at most :data:`WINDOW_PER_WORKER` measured tracks per
    worker waiting at a time, and the build writes one recording while the workers measure the
    next ones.
:class:`DaskMeasurer`
    Maps recordings to the workers of a Dask distributed cluster (``pip install
    'unitsel[dask]'``): a ``LocalCluster`` of ``N`` single-threaded worker processes, or the
    scheduler at an address. Every worker must see the recordings at the same paths (shared
    storage) and have unitsel installed; the tracks travel back to the build, which writes.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from unitsel.errors import UnitselError
from unitsel.files import watch_parent

if TYPE_CHECKING:
    from corpus_tools.recording import RecordingTrack
    from unitsel.face.canonical import PatchGeometry

Measured = tuple[str, "RecordingTrack | str"]

#: Measured tracks that may wait for the writer, per worker.
WINDOW_PER_WORKER = 2
#: Where ``--dask`` without ``--scheduler`` runs: a LocalCluster on this machine.
LOCAL_CLUSTER = "local"

_worker_slot = 0


def one_thread_per_worker() -> None:
    """OpenCV on one thread in this process (a worker among others that fill the cores)."""
    import cv2

    cv2.setNumThreads(1)


def _init_worker(slots: Any, lock: Any, parent: int) -> None:
    """Pool worker initializer: die with the parent, one OpenCV thread, the face models loaded
    (a worker forked from the preloaded fork server has them already), a progress-bar row and
    tqdm's shared lock."""
    global _worker_slot
    watch_parent(parent)
    one_thread_per_worker()
    from unitsel.face.tracker import load_face_models

    with contextlib.suppress(UnitselError):  # a missing model: each job reports it
        load_face_models()
    if lock is not None:
        from tqdm import tqdm

        tqdm.set_lock(lock)
    with slots.get_lock():  # a shared counter (a queue would start a thread before a fork)
        _worker_slot = slots.value
        slots.value += 1


def progress_bar(name: str, position: int, enabled: bool):
    """A per-recording tqdm bar on stderr (None when progress is off)."""
    from unitsel.progress import progress_bar

    return progress_bar(Path(name).name, "frame", enabled=enabled, position=position,
                        leave=False)


def measure_video(video: str | Path, geometry: PatchGeometry, show_progress: bool = False,
                  position: int = 0) -> Measured:
    """``("ok", track)`` or ``("error", message)`` for one recording (errors travel as text, so
    each arrives intact from any worker)."""
    from corpus_tools.measure import measure_recording

    bar = progress_bar(str(video), position, show_progress)
    try:
        return "ok", measure_recording(Path(video), progress=bar, geometry=geometry)
    except UnitselError as error:
        return "error", str(error)
    except Exception as error:  # an unexpected failure of one recording must not stop the rest
        return "error", (f"unexpected {type(error).__name__} while measuring: {error} "
                         "(please report this)")
    finally:
        if bar is not None:
            bar.close()


def timed_measure(video: str | Path, geometry: PatchGeometry, show_progress: bool = False,
                  position: int = 0) -> tuple[Measured, float]:
    """:func:`measure_video` and the CPU seconds it took in this process."""
    start = time.process_time()
    measured = measure_video(video, geometry, show_progress, position)
    return measured, time.process_time() - start


def _pool_job(video: str, geometry: PatchGeometry, show_progress: bool
              ) -> tuple[Measured, float]:
    return timed_measure(video, geometry, show_progress, _worker_slot + 1)


def _dask_job(video: str, geometry: PatchGeometry) -> tuple[Measured, float]:
    one_thread_per_worker()
    return timed_measure(video, geometry)


def probe_face_size(video: str) -> float:
    """:func:`corpus_tools.measure.face_size` of one video (a worker's job)."""
    from corpus_tools.measure import face_size

    return face_size(Path(video))


def worker_deaths() -> tuple[type[BaseException], ...]:
    """The exceptions a future raises when its worker process died (not a bug of ours)."""
    from concurrent.futures.process import BrokenProcessPool

    deaths: tuple[type[BaseException], ...] = (BrokenProcessPool,)
    distributed = sys.modules.get("distributed")  # only a Dask build has imported it
    killed = getattr(distributed, "KilledWorker", None)
    return (*deaths, killed) if killed is not None else deaths


def in_order(submit: Callable[[str], Any], result: Callable[[Any], Measured],
             videos: Sequence[Path], window: int) -> Iterator[Measured]:
    """Results of ``videos`` in input order, at most ``window`` submitted and not yet taken."""
    pending: deque = deque()
    queue = iter(videos)
    for video in queue:
        pending.append(submit(str(video)))
        if len(pending) >= window:
            break
    while pending:
        done = result(pending.popleft())
        nxt = next(queue, None)
        if nxt is not None:
            pending.append(submit(str(nxt)))
        yield done


class LocalMeasurer:
    """Measure in this process, one recording after the other.

    ``cpu_seconds`` adds up the CPU time the measurements took, wherever they ran (worker
    start-up excluded): what the benchmarks divide the frames by for a per-worker rate.
    """

    workers = 1

    def __init__(self, show_progress: bool = False):
        self.show_progress = show_progress
        self.cpu_seconds = 0.0

    def _taken(self, timed: tuple[Measured, float]) -> Measured:
        measured, seconds = timed
        self.cpu_seconds += seconds
        return measured

    def _taken_from(self, future) -> Measured:
        """A worker's result, or the recording's failure when its worker died with it (killed,
        out of memory: a broken pool, Dask's KilledWorker), which is no bug of the input."""
        try:
            timed = future.result()
        except worker_deaths() as error:
            return "error", (f"the worker measuring it died ({type(error).__name__}: {error}); "
                             "if it was out of memory, build with fewer --workers")
        return self._taken(timed)

    def face_sizes(self, videos: Sequence[Path]) -> list[float]:
        from corpus_tools.measure import face_size
        from unitsel.face.tracker import load_face_models

        models = load_face_models() if videos else None
        return [face_size(video, models=models) for video in videos]

    def measure(self, videos: Sequence[Path], geometry: PatchGeometry) -> Iterator[Measured]:
        for video in videos:
            yield self._taken(timed_measure(video, geometry, self.show_progress, 1))

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: What the fork server of a pool imports before it forks the workers.
PRELOAD = "corpus_tools.worker_preload"


def start_method() -> str:
    """``forkserver`` where the platform has it (module docstring), else ``spawn``."""
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


class MeasurePool(LocalMeasurer):
    """``workers`` processes that measure recordings (module docstring); started here."""

    def __init__(self, workers: int, show_progress: bool = False,
                 preload: Sequence[str] = (PRELOAD,)):
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        super().__init__(show_progress)
        self.workers = workers
        self.method = start_method()
        context = get_context(self.method)
        if self.method == "forkserver":  # (applies when this process starts its fork server)
            context.set_forkserver_preload(list(preload))
        slots = context.Value("i", 0)
        lock = None
        if show_progress:  # one lock (made in the pool's context) for every process's bars
            from tqdm import tqdm

            lock = context.RLock()
            tqdm.set_lock(lock)
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                        initializer=_init_worker,
                                        initargs=(slots, lock, os.getpid()))
        for _ in range(workers):  # start the workers now, before the first recording
            self.pool.submit(int)

    def face_sizes(self, videos: Sequence[Path]) -> list[float]:
        return list(self.pool.map(probe_face_size, [str(v) for v in videos]))

    def map(self, function: Callable, *arguments: Sequence) -> Iterator:
        """``function`` over ``arguments`` on the workers, results in order (any picklable
        module-level function: the demo corpus renders its recordings this way)."""
        return self.pool.map(function, *arguments)

    def measure(self, videos: Sequence[Path], geometry: PatchGeometry) -> Iterator[Measured]:
        return in_order(lambda v: self.pool.submit(_pool_job, v, geometry, self.show_progress),
                        self._taken_from, videos,
                        WINDOW_PER_WORKER * self.workers)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskMeasurer(LocalMeasurer):
    """Measure on a Dask distributed cluster (module docstring).

    Parameters
    ----------
    scheduler : str
        :data:`LOCAL_CLUSTER` for a LocalCluster of ``workers`` processes on this machine, or a
        scheduler address (``tcp://HOST:8786``).
    """

    def __init__(self, scheduler: str, workers: int = 2, show_progress: bool = False):
        from unitsel.batch.dask import open_client

        super().__init__(show_progress)
        self.client, self.cluster = open_client(None if scheduler == LOCAL_CLUSTER
                                                else scheduler, workers)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})) or workers)

    def face_sizes(self, videos: Sequence[Path]) -> list[float]:
        futures = self.client.map(probe_face_size, [str(v) for v in videos], pure=False)
        return self.client.gather(futures)

    def measure(self, videos: Sequence[Path], geometry: PatchGeometry) -> Iterator[Measured]:
        return in_order(lambda v: self.client.submit(_dask_job, v, geometry, pure=False),
                        self._taken_from, videos,
                        WINDOW_PER_WORKER * self.workers)

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
        if self.cluster is not None:
            self.cluster.close()


def open_measurer(workers: int, show_progress: bool = False, dask: str | None = None
                  ) -> LocalMeasurer:
    """The measurer of a build: Dask when ``dask`` is given (:data:`LOCAL_CLUSTER` or a
    scheduler address), a :class:`MeasurePool` for ``workers > 1``, else this process."""
    if dask is not None:
        return DaskMeasurer(dask, max(1, workers), show_progress)
    if workers > 1:
        return MeasurePool(workers, show_progress)
    return LocalMeasurer(show_progress)


__all__ = [
    "LOCAL_CLUSTER",
    "PRELOAD",
    "DaskMeasurer",
    "LocalMeasurer",
    "MeasurePool",
    "in_order",
    "measure_video",
    "open_measurer",
    "probe_face_size",
    "start_method",
]
