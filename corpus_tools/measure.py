"""Measure one recording: face track, pose, lips and lower-face patches (DESIGN.md §6).

One pass over the frames: decode → grayscale → track (landmarks) → streaming zero-phase
smoothing; as soon as a frame's smoothed landmarks are final (at most a smoothing window
later) its pose is fitted and its patch cut from the colour frame, which is then dropped. After
the pass, everything that needs only landmarks is computed for all frames at once: canonical
landmarks, lip measurements, masks and the jump flags.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from corpus_tools.recording import RecordingTrack
from unitsel.errors import UnitselError
from unitsel.face.canonical import (
    LOWER_FACE,
    PatchGeometry,
    apply_transform,
    lip_measurements,
    lower_face_masks,
    recording_downscale,
    source_pixels_per_unit,
    to_canonical_transform,
    warp_to_patch,
)
from unitsel.face.tracker import (
    FaceModels,
    FaceTracker,
    LandmarkSmoother,
    jump_flags,
    landmark_speed,
    smoothing_window,
)
from unitsel.media.video import VideoReader

PROGRESS_EVERY = 25
"""Frames between progress updates."""
PATCH_BATCH = 16
"""Frames whose poses are fitted together (colour frames wait at most this long, plus the
smoothing window)."""
PROBE_FRAMES = 10
"""Frames :func:`face_size` measures the face on."""


def _progress_reporter(progress: Any, total: int) -> Callable[[int], None]:
    """``report(n_new_frames)`` for a tqdm-like bar (``update``) or a ``f(done, total)``."""
    if progress is None:
        return lambda n: None
    if hasattr(progress, "update"):
        if getattr(progress, "total", 0) is None:
            progress.total = total
            if hasattr(progress, "refresh"):
                progress.refresh()
        return progress.update
    done = 0

    def report(n: int) -> None:
        nonlocal done
        done += n
        progress(done, total)

    return report


def measure_recording(path: str | Path, progress: Any = None,
                      models: FaceModels | None = None,
                      geometry: PatchGeometry = LOWER_FACE) -> RecordingTrack:
    """Measure every frame of a recording.

    Parameters
    ----------
    path : str or Path
        A video file (any container and codec FFmpeg reads).
    progress : tqdm-like or callable, optional
        A bar with ``update(n)`` (its ``total`` is set if unset) or a function
        ``progress(frames_done, frames_total)``; ``frames_total`` is the probe's estimate.
    models : FaceModels, optional
        dlib models (:func:`unitsel.face.tracker.load_face_models`, loaded once per process).
    geometry : PatchGeometry
        Where and at what resolution the patches and masks are cut (a corpus build passes the
        one it chose for all its recordings, :func:`unitsel.face.canonical.pixels_per_unit_for`).

    Returns
    -------
    RecordingTrack

    Raises
    ------
    UnitselError
        Unreadable, truncated or non-video file; no face in any frame.
    """
    path = Path(path)
    with VideoReader(path) as reader:
        return _measure(reader, progress, models, geometry)


def face_size(path: str | Path, frames: int = PROBE_FRAMES,
              models: FaceModels | None = None) -> float:
    """Median inter-ocular distance (pixels) of the face over the first ``frames`` frames of
    a video in which it is found (NaN when it is found in none of them, or the file cannot be
    read): what a corpus build chooses its patch resolution from."""
    tracker = FaceTracker(models)
    sizes: list[float] = []
    try:
        with VideoReader(Path(path)) as reader:
            for _time, rgb in reader.frames():
                observation = tracker.update(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
                if observation.landmarks is not None:
                    transform = to_canonical_transform(np.asarray(observation.landmarks,
                                                                  dtype=np.float64))
                    sizes.append(float(source_pixels_per_unit(transform)))
                if len(sizes) >= frames:
                    break
    except UnitselError:
        return float("nan")
    return float(np.median(sizes)) if sizes else float("nan")


class _Frames:
    """Per-frame arrays that grow as frames arrive (capacity doubles; lost frames keep the
    fill value: NaN, or 0 for patches)."""

    def __init__(self, capacity: int, shape: tuple[int, int]):
        self.capacity = max(16, capacity)
        self.raw = np.full((self.capacity, 68, 2), np.nan)
        self.landmarks = np.full((self.capacity, 68, 2), np.nan)
        self.to_canonical = np.full((self.capacity, 2, 3), np.nan)
        self.patches = np.zeros((self.capacity, *shape, 3), dtype=np.uint8)

    def reserve(self, index: int) -> None:
        if index < self.capacity:
            return
        grow = self.capacity
        for name in ("raw", "landmarks", "to_canonical", "patches"):
            array = getattr(self, name)
            fill = 0 if array.dtype == np.uint8 else np.nan
            setattr(self, name, np.concatenate([array, np.full_like(array[:grow], fill)]))
        self.capacity += grow

    def trim(self, n: int) -> None:
        for name in ("raw", "landmarks", "to_canonical", "patches"):
            array = getattr(self, name)[:n]
            setattr(self, name, array.copy() if n < 0.9 * self.capacity else array)


def _measure(reader: VideoReader, progress: Any, models: FaceModels | None,
             geometry: PatchGeometry) -> RecordingTrack:
    path, info = reader.path, reader.info
    report = _progress_reporter(progress, info.n_frames)
    tracker = FaceTracker(models)
    smoother = LandmarkSmoother(smoothing_window(info.fps))
    frames = _Frames(info.n_frames + 8, geometry.shape)
    times: list[float] = []
    unreliable: list[bool] = []
    waiting: dict[int, np.ndarray] = {}  # colour frames whose smoothed landmarks are not final
    ready: list[tuple[int, np.ndarray]] = []  # frames with final landmarks, awaiting a batch

    cut: list[bool] = []  # the recording's cut, decided on its first batch

    def cut_patches() -> None:
        """Pose and patch of the ready frames (one vectorised pose fit per batch)."""
        if not ready:
            return
        indices = [index for index, _ in ready]
        batch = np.stack([smoothed for _, smoothed in ready])
        to_canonical = to_canonical_transform(batch)
        frames.landmarks[indices] = batch
        frames.to_canonical[indices] = to_canonical
        to_patches = geometry.image_to_patch(to_canonical)
        if not cut:  # one cut for every frame: no switching as the face's size hovers
            cut.append(recording_downscale(to_patches))
        for index, to_patch in zip(indices, to_patches, strict=True):
            frames.patches[index] = warp_to_patch(waiting.pop(index), to_patch, geometry,
                                                  cut[0])
        ready.clear()

    def finish(done: list) -> None:
        for index, landmarks in done:
            if landmarks is None:
                waiting.pop(index, None)
            else:
                ready.append((index, landmarks))
        if len(ready) >= PATCH_BATCH:
            cut_patches()

    unreported = 0
    for index, (time, rgb) in enumerate(reader.frames()):
        observation = tracker.update(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        frames.reserve(index)
        times.append(time)
        unreliable.append(observation.unreliable)
        if observation.landmarks is not None:
            frames.raw[index] = observation.landmarks
            waiting[index] = rgb
        finish(smoother.push(index, observation.landmarks, observation.new_run))
        unreported += 1
        if unreported == PROGRESS_EVERY:
            report(unreported)
            unreported = 0
    finish(smoother.flush())
    cut_patches()
    if unreported:
        report(unreported)

    n = len(times)
    frames.trim(n)
    lost = np.isnan(frames.raw[:, 0, 0])
    if lost.all():
        raise UnitselError(
            f"{path}: no face found in any of its {n} frames; the recording must show the "
            "speaker's face from the front")
    canonical = apply_transform(frames.to_canonical, frames.landmarks)
    speed = landmark_speed(apply_transform(frames.to_canonical, frames.raw))
    flags = np.array(unreliable, dtype=bool) | jump_flags(speed)

    notes = tracker.notes(info.fps)
    if lost.any():
        first = int(np.flatnonzero(lost)[0])
        notes.append(f"face lost in {int(lost.sum())} of {n} frames (first at frame {first}, "
                     f"{times[first]:.2f} s)")
    return RecordingTrack(
        path=str(path), fps=info.fps, width=info.width, height=info.height,
        times=np.array(times, dtype=np.float64),
        landmarks=frames.landmarks.astype(np.float32),
        to_canonical=frames.to_canonical.astype(np.float32),
        canonical=canonical.astype(np.float32),
        lips=lip_measurements(canonical),
        lost=lost, unreliable=flags & ~lost,
        patches=frames.patches, masks=lower_face_masks(canonical, geometry),
        audio=info.audio, notes=notes)
