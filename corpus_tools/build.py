"""Corpus building: recordings + alignments → unit clips → corpus directory (DESIGN.md §6).

For each recording: read its alignment (bad labels fail here, before any video is decoded),
measure the video (``corpus_tools.measure.measure_recording``: face track, canonical landmarks,
lips, patches), check that the alignment fits the video, turn every aligned unit into a clip and
write it all with :class:`unitsel.corpus.CorpusWriter`. With several workers (or on Dask) the
recordings are measured elsewhere (``corpus_tools.pool``) while this process writes, in input
order (so the same inputs always give the same unit ids and the same corpus). Once every
recording is in, each one's mouth offset is estimated on its rest frames and removed
(``corpus_tools.normalise``, DESIGN.md §4); statistics (``corpus_tools.stats``) are then
computed over the whole, normalised corpus.

A recording that fails
    fails the build (:class:`BuildError`): every recording is still read (alignments first,
    before any video is decoded; then measured), so the error lists all that failed, but no
    corpus is written under the final name and an existing corpus there stays as it was.
    One failure gives one line naming the recording and the reason. With ``keep_going`` the
    others are indexed and the failures listed in :attr:`BuildResult.failures`; a build that
    indexed nothing still raises.

An alignment longer than the video
    by up to :data:`~unitsel.synthesis.inputs.AUDIO_TOLERANCE` (an audio track outlasting its
    video by AAC priming and padding, and so the built-in aligner's output) is clipped to the
    video with a note (:func:`check_alignment_fits`); by more, the recording fails.

Workers
    start once, before the first recording, and stay (``corpus_tools.pool.MeasurePool``); they
    die with the build: each watches its parent's PID and exits when the parent is gone (even
    after ``kill -9``), so no orphan keeps measuring; the temporary corpus folder of a killed
    build is removed by the next build (``unitsel.corpus.writer.recover_interrupted``).

Frame-centre rule
    Frame ``k`` (presentation time ``t_k``) shows the instant ``t_k + 0.5 / fps``, the centre of
    its display interval. A unit ``[start, end)`` gets the frames whose centre lies inside it, so
    consecutive units share no frame and together cover every frame once. A unit shorter than a
    frame (or falling between two centres) gets the one frame whose centre is nearest to the
    unit's midpoint and is flagged ``short``.

Usable units
    A unit with a lost-face frame, or with more than half of its frames flagged unreliable, is
    kept with ``usable = 0`` and the reason; the search does not choose it, but contiguity and
    context stay intact.
"""

from __future__ import annotations

import contextlib
import math
import os
import sqlite3
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corpus_tools.normalise import RecordingMouth, mouth_offset, mouth_reference, recording_mouth
from corpus_tools.pool import LocalMeasurer, open_measurer
from corpus_tools.recording import RecordingTrack
from unitsel.corpus import CorpusWriter, UnitClip, is_corpus, lip_summary
from unitsel.errors import AlignmentError, UnitselError
from unitsel.files import describe_os_error
from unitsel.text.utterance import Utterance

if TYPE_CHECKING:
    from unitsel.face.canonical import PatchGeometry

#: Media file endings the folder form of ``build`` treats as recordings.
VIDEO_SUFFIXES = (".mp4", ".mpg", ".mpeg", ".mov", ".avi", ".mkv", ".webm", ".m4v")
#: Alignment file endings, in the order they are preferred when several exist.
ALIGNMENT_SUFFIXES = (".textgrid", ".align", ".lab", ".json")
#: Sub-folders searched for alignments next to a ``video/`` folder (GRID layout) or the folder.
ALIGNMENT_FOLDERS = ("align", "alignments", "alignment")

#: A unit is unusable when more than this share of its frames is flagged unreliable.
MAX_UNRELIABLE_SHARE = 0.5
#: Recordings (evenly spaced over a build's) whose face size sets the corpus's patch resolution.
PROBE_RECORDINGS = 5


@dataclass(frozen=True)
class RecordingJob:
    """One recording to index: the video and its alignment (``speaker``/``tier``: which tiers
    of a TextGrid to read, as for :func:`unitsel.alignment.read_alignment`)."""

    video: Path
    alignment: Path
    speaker: str | None = None
    tier: str | None = None

    @property
    def name(self) -> str:
        return str(self.video)


@dataclass(frozen=True)
class BuildFailure:
    """A recording that could not be indexed, and why."""

    recording: str
    reason: str

    def __str__(self) -> str:
        reason = self.reason
        if reason.startswith(f"{self.recording}: "):  # the reason already names it
            reason = reason[len(self.recording) + 2:]
        return f"{self.recording}: {reason}"


class BuildError(UnitselError):
    """Recordings that could not be indexed (``failures``); nothing was written."""

    def __init__(self, failures: Sequence[BuildFailure], total: int, output: Path):
        self.failures = list(failures)
        unchanged = f" ({output} is unchanged)" if output.exists() else ""
        if len(self.failures) == 1:
            message = f"{self.failures[0]}; nothing was written{unchanged}"
        else:
            listing = "\n  ".join(str(f) for f in self.failures)
            message = (f"{len(self.failures)} of {total} recordings could not be indexed, so "
                       f"nothing was written{unchanged}; the first: {self.failures[0]}\n"
                       f"  {listing}")
        super().__init__(message)


@dataclass
class BuildResult:
    """What a build did."""

    output: Path
    recordings: int = 0
    frames: int = 0
    units: int = 0
    unusable: int = 0
    short: int = 0
    lost_frames: int = 0
    failures: list[BuildFailure] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: Wall-clock seconds: ``measure`` (waiting for measurements), ``write``, ``stats``,
    #: ``total``; ``measure_cpu``: CPU seconds of the measurements wherever they ran;
    #: ``workers``: how many measured.
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures


# --- units of one recording -----------------------------------------------------------------


def frame_centres(track: RecordingTrack) -> np.ndarray:
    """The instant each frame shows: its time plus half a frame (frame-centre rule)."""
    return np.asarray(track.times, dtype=np.float64) + 0.5 / float(track.fps)


def frame_span(centres: np.ndarray, start: float, end: float) -> tuple[int, int, bool]:
    """``(first_frame, n_frames, short)`` of the unit ``[start, end)`` by the frame-centre rule.

    A unit that contains no frame centre gets the frame nearest to its midpoint
    (``short = True``).
    """
    first = int(np.searchsorted(centres, start, side="left"))
    stop = int(np.searchsorted(centres, end, side="left"))
    if stop > first:
        return first, stop - first, False
    nearest = int(np.argmin(np.abs(centres - 0.5 * (start + end))))
    return nearest, 1, True


def video_end(track: RecordingTrack) -> float:
    """End of the last frame's display interval (s)."""
    if track.n_frames == 0:
        return 0.0
    return float(track.times[-1]) + 1.0 / float(track.fps)


def check_alignment_fits(utterance: Utterance, track: RecordingTrack, alignment: Path
                         ) -> tuple[Utterance, str | None]:
    """The alignment fitted to the video, and a note when it was clipped: one frame past the
    video's end is kept, up to :data:`~unitsel.synthesis.inputs.AUDIO_TOLERANCE` (AAC priming
    and padding) is clipped, more is an ``AlignmentError``."""
    from unitsel.synthesis.inputs import AUDIO_TOLERANCE

    end = video_end(track)
    frame = 1.0 / float(track.fps)
    if utterance.end <= end + frame + 1e-6:
        return utterance, None
    if utterance.end > end + max(frame, AUDIO_TOLERANCE) + 1e-6:
        raise AlignmentError(
            f"the alignment ends at {utterance.end:.3f} s but the video {track.path} ends at "
            f"{end:.3f} s ({track.n_frames} frames at {track.fps:g} fps), more than "
            f"{AUDIO_TOLERANCE:g} s earlier; is this the alignment of another recording?",
            path=str(alignment))
    return clip_alignment(utterance, end), (f"{track.path}: the alignment ends "
                                            f"{utterance.end - end:.3f} s after the video; "
                                            "clipped to the video")


def clip_alignment(utterance: Utterance, end: float) -> Utterance:
    """``utterance`` cut at ``end`` s (units and words that start there or later dropped, but
    the first of each)."""
    units = tuple(replace(u, start=min(u.start, end), end=min(u.end, end))
                  for k, u in enumerate(utterance.units) if k == 0 or u.start < end)
    return replace(utterance, units=units, words=tuple(
        replace(w, start=min(w.start, end), end=min(w.end, end))
        for k, w in enumerate(utterance.words) if k == 0 or w.start < end))


def unit_clips(utterance: Utterance, track: RecordingTrack) -> list[UnitClip]:
    """One :class:`UnitClip` per aligned unit (frame-centre rule, module docstring)."""
    centres = frame_centres(track)
    lips = np.asarray(track.lips, dtype=np.float64)
    lost = np.asarray(track.lost, dtype=bool)
    unreliable = np.asarray(track.unreliable, dtype=bool)
    clips = []
    for i, unit in enumerate(utterance.units):
        first, n, short = frame_span(centres, unit.start, unit.end)
        s = slice(first, first + n)
        usable, reason = True, None
        n_lost = int(lost[s].sum())
        n_unreliable = int(unreliable[s].sum())
        if n_lost:
            usable = False
            lost_at = first + int(np.flatnonzero(lost[s])[0])
            reason = f"face lost in {n_lost} of its {n} frames (first at frame {lost_at})"
        elif n_unreliable > MAX_UNRELIABLE_SHARE * n:
            usable = False
            reason = f"landmarks unreliable in {n_unreliable} of its {n} frames"
        elif not np.isfinite(lips[s]).all():
            usable = False
            reason = "no lip measurement in some of its frames"
        ctx = utterance.contexts(i)
        clips.append(UnitClip(
            position=i, label=unit.label, kind=str(unit.kind), viseme=int(unit.viseme),
            tone=unit.tone, context=(ctx[-2], ctx[-1], ctx[1], ctx[2]),
            start=float(unit.start), end=float(unit.end), first_frame=first, n_frames=n,
            short=short, **lip_summary(lips[s]), usable=usable, reason=reason))
    return clips


def read_recording_alignment(job: RecordingJob, language: str) -> Utterance:
    """The job's alignment as an Utterance, or ``AlignmentError`` naming file and recording."""
    from unitsel.alignment import read_alignment

    if not job.alignment.is_file():
        raise AlignmentError("no such alignment file", path=str(job.alignment))
    utterance = read_alignment(job.alignment, language, speaker=job.speaker, tier=job.tier)
    if not len(utterance):
        raise AlignmentError("the alignment has no units", path=str(job.alignment))
    try:
        utterance.validate()
    except ValueError as error:
        raise AlignmentError(str(error), path=str(job.alignment)) from None
    return utterance


# --- measuring (in this process, a worker pool or on Dask: corpus_tools.pool) --------------


def _overall_progress(total: int, enabled: bool):
    """The build's bar over recordings (position 0, above the per-recording bars)."""
    from unitsel.progress import progress_bar

    return progress_bar("recordings", "rec", total, enabled=enabled, position=0)


def measure(video: Path, show_progress: bool = False, position: int = 0,
            geometry: PatchGeometry | None = None) -> RecordingTrack:
    """Measure one recording (``corpus_tools.measure.measure_recording``) with a progress bar;
    patches of ``geometry`` (default :data:`unitsel.face.canonical.LOWER_FACE`)."""
    from corpus_tools.measure import measure_recording
    from corpus_tools.pool import progress_bar
    from unitsel.face.canonical import LOWER_FACE

    bar = progress_bar(str(video), position, show_progress)
    try:
        return measure_recording(video, progress=bar, geometry=geometry or LOWER_FACE)
    finally:
        if bar is not None:
            bar.close()


# --- the whole build ------------------------------------------------------------------------


def choose_patch_geometry(videos: Sequence[Path], output: Path | None = None,
                          append: bool = False, measurer: LocalMeasurer | None = None
                          ) -> tuple[PatchGeometry, dict]:
    """The patch geometry of a build and its description for the corpus meta.

    Appending keeps the existing corpus's geometry (:data:`~unitsel.face.canonical.LOWER_FACE`
    for a corpus that stored none). Otherwise the face is measured on the first frames of
    :data:`PROBE_RECORDINGS` recordings evenly spaced over ``videos``
    (:func:`corpus_tools.measure.face_size`, by the build's ``measurer``: in parallel on a
    pool) and the patches get :func:`unitsel.face.canonical.pixels_per_unit_for` their median
    inter-ocular distance.
    """
    from unitsel.face.canonical import LOWER_FACE, PatchGeometry, pixels_per_unit_for

    if append and output is not None and is_corpus(Path(output)):
        from unitsel.corpus import Corpus

        with Corpus.open(output) as existing:
            stored = dict(existing.patch_geometry)
        try:
            geometry = PatchGeometry.from_dict(stored) if stored else LOWER_FACE
        except (KeyError, TypeError, ValueError):
            geometry = LOWER_FACE
        return geometry, stored or geometry.to_dict()
    videos = list(videos)
    n = min(PROBE_RECORDINGS, len(videos))
    probed = [videos[(k * len(videos)) // n] for k in range(n)]
    sizes = np.array((measurer or LocalMeasurer()).face_sizes(probed), dtype=np.float64)
    sizes = sizes[np.isfinite(sizes)]
    inter_ocular = float(np.median(sizes)) if sizes.size else math.nan
    geometry = LOWER_FACE.with_pixels_per_unit(pixels_per_unit_for(inter_ocular))
    described = {**geometry.to_dict(),
                 "inter_ocular_pixels": round(inter_ocular, 2) if sizes.size else None,
                 "chosen_from": f"median inter-ocular distance of {sizes.size} recordings "
                                "(corpus_tools.build.choose_patch_geometry)"}
    return geometry, described


def build_corpus(
    jobs: Sequence[RecordingJob],
    language: str,
    output: Path | str,
    workers: int = 1,
    append: bool = False,
    show_progress: bool = True,
    log: Callable[[str], None] | None = None,
    failures: Sequence[BuildFailure] = (),
    normalise: bool = True,
    keep_going: bool = False,
    dask: str | None = None,
    measurer: LocalMeasurer | None = None,
) -> BuildResult:
    """Index ``jobs`` into the corpus directory ``output``.

    Parameters
    ----------
    jobs : sequence of RecordingJob
        Recordings and their alignments, indexed in this order.
    language : {"zh", "en"}
    output : path
        Corpus directory. Written to ``.NAME.tmp-XXXX`` next to it and renamed when complete;
        an existing corpus is replaced (or, with ``append``, extended) only at the very end.
    workers : int
        Processes that measure recordings while this one writes (:class:`corpus_tools.pool.
        MeasurePool`: forked on Linux, else spawned, when a script that calls this with
        ``workers > 1`` must do so under ``if __name__ == "__main__":``, as for any
        multiprocessing code). With ``dask``: the workers of the LocalCluster.
    failures : sequence of BuildFailure
        Failures found before the build (e.g. unpaired files), reported with the others.
    normalise : bool
        Remove each recording's mouth offset (``corpus_tools.normalise``); ``False`` stores
        the measured values as the normalised ones too (zero offsets, for comparisons). With
        ``append`` the existing corpus's reference is kept.
    keep_going : bool
        Index the recordings that can be; the others are listed in the result's ``failures``.
    dask : str, optional
        Measure on Dask distributed instead (:class:`corpus_tools.pool.DaskMeasurer`):
        ``"local"`` for a LocalCluster of ``workers`` processes, or a scheduler address. The
        corpus is still written here, by this process.
    measurer : LocalMeasurer, optional
        Measure with this (a running :class:`corpus_tools.pool.MeasurePool`, say), left open;
        ``workers`` and ``dask`` are then ignored.

    Returns
    -------
    BuildResult
        Counts, and the recordings that failed (empty unless ``keep_going``).

    Raises
    ------
    BuildError
        When any recording could not be indexed (the message names each and why), or with
        ``keep_going`` when none could; nothing is written and an existing corpus at
        ``output`` is left as it was.
    UnitselError
        When the output cannot be written (permissions, a full disk, a file-size limit).
    """
    from unitsel.text import get_language

    output = Path(output)
    clock = time.perf_counter()
    timings = {"measure": 0.0, "write": 0.0, "stats": 0.0}
    try:
        language = get_language(language).code
    except ValueError as error:
        raise UnitselError(str(error)) from None
    if workers < 1:
        raise UnitselError(f"--workers must be at least 1, got {workers}")
    log = log or (lambda message: None)
    result = BuildResult(output, failures=list(failures), timings=timings)
    if not jobs and not result.failures:
        raise UnitselError("no recordings to index")

    # Alignments first: a bad label fails in milliseconds, before any video is decoded.
    ready: list[tuple[RecordingJob, Utterance]] = []
    for job in jobs:
        try:
            ready.append((job, read_recording_alignment(job, language)))
        except UnitselError as error:
            result.failures.append(BuildFailure(job.name, str(error)))
        except (KeyError, ValueError) as error:  # a reader's label check without its own error
            result.failures.append(BuildFailure(job.name, f"{job.alignment}: {error}"))
    total = len(jobs) + len(failures)
    if result.failures and (not keep_going or not ready):  # before any video is decoded
        raise BuildError(_in_order(result.failures, jobs), total, output)
    # the workers start once, before the first recording, and measure every recording
    given = measurer
    if dask is None:  # no more processes than recordings (one: measured here)
        workers = min(workers, len(ready))
    with contextlib.nullcontext(given) if given else open_measurer(workers, show_progress,
                                                                   dask) as measurer:
        # the face-size probe reads videos and loads dlib's models: its errors are not the
        # writer's
        geometry, described = choose_patch_geometry([job.video for job, _ in ready], output,
                                                    append, measurer)
        log(f"patches: {geometry.width} x {geometry.height} pixels "
            f"({geometry.pixels_per_unit:g} per inter-ocular distance)")
        try:
            _write(result, ready, jobs, language, output, measurer, append, show_progress,
                   log, (geometry, described), normalise, keep_going, total)
        except sqlite3.OperationalError as error:  # "database or disk is full"
            raise UnitselError(f"{output}: writing the corpus failed ({error}); nothing was "
                               "written") from None
        except OSError as error:
            raise UnitselError(f"{output}: writing the corpus failed: "
                               f"{describe_os_error(error)}; nothing was written") from None
        timings["measure_cpu"] = measurer.cpu_seconds
        timings["workers"] = measurer.workers
    timings["total"] = time.perf_counter() - clock
    return result


def _in_order(failures: Sequence[BuildFailure], jobs: Sequence[RecordingJob]
              ) -> list[BuildFailure]:
    order = {job.name: k for k, job in enumerate(jobs)}
    return sorted(failures, key=lambda f: order.get(f.recording, -1))


def _write(result: BuildResult, ready: Sequence[tuple[RecordingJob, Utterance]],
           jobs: Sequence[RecordingJob], language: str, output: Path,
           measurer: LocalMeasurer, append: bool, show_progress: bool, log: Callable[[str], None],
           patches: tuple[PatchGeometry, dict], normalise: bool = True,
           keep_going: bool = False, total: int = 0) -> None:
    """Measure and write the ``ready`` jobs with the ``patches`` geometry (and its meta
    description), normalise the mouths (unless ``normalise`` is False), compute the statistics
    and commit; raise :class:`BuildError` (nothing committed) when a recording fails
    (``keep_going``: when none was indexed)."""
    from corpus_tools import stats

    timings = result.timings
    geometry, described = patches
    with CorpusWriter(output, language, geometry.shape, described, append=append) as writer:
        result.notes.extend(writer.notes)
        todo = []
        for job, utterance in ready:
            if writer.has_recording(absolute_path(job.video)):
                result.failures.append(BuildFailure(
                    job.name, f"already in the corpus {output}; rebuild without --append to "
                              "replace it"))
            else:
                todo.append((job, utterance))
        mouths: dict[int, RecordingMouth] = {}
        measured = iter(measurer.measure([job.video for job, _ in todo], geometry))
        overall = _overall_progress(len(todo), show_progress)
        for job, utterance in todo:
            tick = time.perf_counter()
            status, value = next(measured)
            timings["measure"] += time.perf_counter() - tick
            tick = time.perf_counter()
            if overall is not None:
                overall.update(1)
            if status != "ok":
                result.failures.append(BuildFailure(job.name, str(value)))
                continue
            track: RecordingTrack = value  # type: ignore[assignment]
            try:
                _check_track(track, job)
                utterance, note = check_alignment_fits(utterance, track, job.alignment)
                clips = unit_clips(utterance, track)
            except UnitselError as error:
                result.failures.append(BuildFailure(job.name, str(error)))
                continue
            if result.failures and not keep_going:  # checked only to list every failure
                continue
            if note is not None:
                result.notes.append(note)
            _absolute_paths(track)
            rec_id = writer.add_recording(track, clips,
                                          alignment_path=absolute_path(job.alignment))
            mouths[rec_id] = recording_mouth(track.canonical, clips, track.lost,
                                             track.unreliable)
            result.recordings += 1
            result.frames += track.n_frames
            result.lost_frames += int(np.count_nonzero(track.lost))
            result.units += len(clips)
            result.unusable += sum(not c.usable for c in clips)
            result.short += sum(c.short for c in clips)
            log(f"indexed {job.name}: {track.n_frames} frames, {len(clips)} units")
            del track, value
            timings["write"] += time.perf_counter() - tick
        if overall is not None:
            overall.close()
        if result.failures and (not keep_going or not result.recordings):
            raise BuildError(_in_order(result.failures, jobs), max(total, len(jobs)), output)
        result.failures = _in_order(result.failures, jobs)
        tick = time.perf_counter()
        if normalise:
            reference = writer.reference or mouth_reference(list(mouths.values()))
            writer.normalise({rid: mouth_offset(m, reference) for rid, m in mouths.items()},
                             reference)
        partial = writer.open_partial()
        try:
            writer.write_stats(stats.corpus_statistics(partial))
        finally:
            partial.close()
        timings["stats"] = time.perf_counter() - tick
        writer.commit()


def absolute_path(path: str | os.PathLike) -> str:
    """``path`` made absolute and normalised (``a/../b`` → ``b``; symlinks are kept)."""
    return os.path.abspath(path)


def _absolute_paths(track: RecordingTrack) -> None:
    """Store absolute media paths, so the corpus finds its recordings from any folder."""
    track.path = absolute_path(track.path)
    if track.audio is not None:
        track.audio = replace(track.audio, path=absolute_path(track.audio.path))


def _check_track(track: RecordingTrack, job: RecordingJob) -> None:
    if track.n_frames == 0:
        raise UnitselError(f"{job.video}: the video has no frames")
    if bool(np.all(track.lost)):
        raise UnitselError(f"{job.video}: no face found in any of its {track.n_frames} frames; "
                           "the recording must show the speaker's face")


# --- pairing recordings with alignments -----------------------------------------------------


def _find_alignment(video: Path, folders: Sequence[Path]) -> Path | None:
    for folder in folders:
        if not folder.is_dir():
            continue
        by_suffix = {p.suffix.lower(): p for p in folder.iterdir()
                     if p.stem == video.stem and p.is_file()}
        for suffix in ALIGNMENT_SUFFIXES:
            if suffix in by_suffix:
                return by_suffix[suffix]
    return None


def pair_folder(folder: Path) -> tuple[list[RecordingJob], list[BuildFailure]]:
    """Pair the recordings of ``folder`` with same-named alignment files.

    Layouts: GRID's ``FOLDER/video/NAME.mpg`` with ``FOLDER/align/NAME.align``, and files side
    by side (``NAME.mp4`` with ``NAME.TextGrid``). A recording without an alignment is a
    failure; a folder without recordings is an error.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise UnitselError(f"{folder}: no such folder")
    video_dirs = [folder / "video", folder / "videos", folder]
    videos = sorted({p for d in video_dirs if d.is_dir() for p in d.iterdir()
                     if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES})
    if not videos:
        raise UnitselError(
            f"{folder}: no recordings found (looked for {', '.join(VIDEO_SUFFIXES)} files in "
            "the folder and in its video/ sub-folder)")
    jobs, failures = [], []
    for video in videos:
        search = [video.parent, *(video.parent / d for d in ALIGNMENT_FOLDERS),
                  *(video.parent.parent / d for d in ALIGNMENT_FOLDERS),
                  *(folder / d for d in ALIGNMENT_FOLDERS)]
        alignment = _find_alignment(video, list(dict.fromkeys(search)))
        if alignment is None:
            failures.append(BuildFailure(
                str(video), f"no alignment file named {video.stem} "
                            f"({'/'.join(ALIGNMENT_SUFFIXES)}) next to it or in an align/ "
                            "folder"))
        else:
            jobs.append(RecordingJob(video, alignment))
    return jobs, failures


__all__ = [
    "ALIGNMENT_SUFFIXES",
    "VIDEO_SUFFIXES",
    "BuildError",
    "BuildFailure",
    "BuildResult",
    "RecordingJob",
    "build_corpus",
    "check_alignment_fits",
    "choose_patch_geometry",
    "clip_alignment",
    "frame_centres",
    "frame_span",
    "measure",
    "pair_folder",
    "read_recording_alignment",
    "unit_clips",
]
