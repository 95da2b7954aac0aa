"""Background track: the face the mouth is composited onto (DESIGN.md §5.3).

Default: a stretch of a corpus recording
    The stretch that needs the least correction: per frame a score

        score = openness / median(openness) + speed / median(speed)

    with ``openness`` the outer plus inner lip height (a closed, neutral mouth has the jaw where
    the pasted lower face expects it) and ``speed`` the frame-to-frame movement of the head pose
    (the template's stable points mapped through consecutive poses) plus the mouth landmarks
    (canonical units; the eyes are left out, so blinks cost nothing and stay in). The stretch
    is the window of :data:`BACKGROUND_SECONDS` (or the whole recording when shorter) with the
    lowest mean score among windows without lost or unreliable frames; the corpus's own patches,
    measured landmarks and poses of those frames are used as they are (openness and speed are
    of the measured mouth too).

``background=FILE``
    A still photo (``.png``, ``.jpg``, ...: one frame held for the whole video) or a video of the
    same speaker. It is tracked with :mod:`unitsel.face.tracker` (68 landmarks, zero-phase
    smoothing)
    in one streamed pass that keeps only the landmarks; frames where the face is lost get the
    pose interpolated from their neighbours. No face in any frame is an error.

Ping-pong
    Output frame ``k`` (centre ``(k + 0.5) / fps``) shows the stretch's frame nearest to the
    same time, played forward, then backward, then forward again (:func:`ping_pong`), so the
    natural head motion and blinks continue for any length without a jump.

Decoding
    The stretch's frames are decoded when first needed by :class:`unitsel.media.video.VideoFrames`
    (in blocks, a few kept; a short corpus stretch stays cached entirely, so it is decoded once).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from unitsel.errors import UnitselError
from unitsel.face.canonical import (
    LOWER_FACE,
    TEMPLATE,
    PatchGeometry,
    apply_transform,
    invert_transform,
    recording_downscale,
    to_canonical_transform,
    warp_patch,
)
from unitsel.media.video import VideoFrames, iter_frames, probe

BACKGROUND_SECONDS = 1.0
"""Length of the default background stretch (s): long enough to carry natural head motion,
short enough to fit in a corpus recording's silences."""

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
"""Background files with these endings are still photos; anything else is opened as video."""


def ping_pong(k: np.ndarray | int, fps: float, source_fps: float, length: int) -> np.ndarray:
    """Frame of a ``length``-frame stretch (at ``source_fps``) shown at output frame ``k``.

    The stretch plays forward, backward, forward, ...: positions ``0, 1, .., L-1, L-2, .., 1,
    0, 1, ..`` (nearest source frame to the output frame's centre time).
    """
    k = np.asarray(k)
    if length <= 1:
        return np.zeros_like(k, dtype=np.int64)
    position = np.round((k + 0.5) / fps * source_fps - 0.5).astype(np.int64)
    position = np.maximum(position, 0)
    period = 2 * (length - 1)
    phase = position % period
    return np.where(phase < length, phase, period - phase)


# --- background frames ---------------------------------------------------------------------


@dataclass(frozen=True)
class BackgroundFrame:
    """One frame of the background track.

    Attributes
    ----------
    image : ndarray, shape (H, W, 3), uint8
        The frame (read-only: copy before drawing on it).
    to_canonical : ndarray, shape (2, 3)
        Its image → canonical similarity (its head pose).
    patch : ndarray, shape (h, w, 3), uint8
        The frame cut into the canonical lower-face patch (for colour matching).
    landmarks : ndarray, shape (68, 2)
        Its canonical landmarks (the composite mask follows its jaw line too).
    source_index : int
        Which frame of the background source this is.
    """

    image: np.ndarray
    to_canonical: np.ndarray
    patch: np.ndarray
    landmarks: np.ndarray
    source_index: int


@dataclass
class BackgroundTrack:
    """Frames of a background for output frames ``0, 1, 2, ...`` (module docstring).

    Attributes
    ----------
    description : str
        Where it comes from (for summaries).
    fps : float
        The output frame rate.
    source_fps : float
    length : int
        Frames of the stretch that is ping-ponged.
    width, height : int
        Frame size (= the output video's size).
    to_canonical : ndarray, shape (length, 2, 3)
        Image → canonical similarity of every stretch frame.
    landmarks : ndarray, shape (length, 68, 2)
        Canonical landmarks of every stretch frame (as measured: what its pixels show).
    notes : list of str
        Things the user should hear about (frames without a face).
    mouth_offset : ndarray, shape (20, 2), optional
        The mouth offset (``unitsel.corpus.schema``) of the corpus recording the stretch comes
        from; with ``normalised_shapes=True`` the synthesised mouth is shown with it added to
        the normalised shapes, so it sits where this face's own mouth sits
        (:class:`unitsel.render.frames.FrameRenderer`).
        None (zero) for a user's photo or video, whose offset is not known.

    The private callables fetch stretch frame ``j``'s image and patch (decoded on demand) and
    close the decoder.
    """

    description: str
    fps: float
    source_fps: float
    length: int
    width: int
    height: int
    to_canonical: np.ndarray  # (length, 2, 3)
    landmarks: np.ndarray  # (length, 68, 2) canonical
    _image: Callable[[int], np.ndarray] = field(repr=False)
    _patch: Callable[[int, np.ndarray], np.ndarray] = field(repr=False)
    notes: list[str] = field(default_factory=list)
    _close: Callable[[], None] = field(default=lambda: None, repr=False)
    mouth_offset: np.ndarray | None = None

    def source_index(self, k: int) -> int:
        """The stretch frame output frame ``k`` shows (:func:`ping_pong`)."""
        return int(ping_pong(k, self.fps, self.source_fps, self.length))

    def frame(self, k: int) -> BackgroundFrame:
        """The background of output frame ``k``."""
        j = self.source_index(k)
        image = self._image(j)
        return BackgroundFrame(image, self.to_canonical[j], self._patch(j, image),
                               self.landmarks[j], j)

    def close(self) -> None:
        self._close()

    def with_fps(self, fps: float) -> BackgroundTrack:
        """The same track for another output frame rate."""
        return BackgroundTrack(self.description, float(fps), self.source_fps, self.length,
                               self.width, self.height, self.to_canonical, self.landmarks,
                               self._image, self._patch, list(self.notes), self._close,
                               self.mouth_offset)


# --- the default: a corpus stretch -----------------------------------------------------------


@dataclass(frozen=True)
class BackgroundStretch:
    """The corpus stretch :func:`choose_background_stretch` picked."""

    recording: int
    first_frame: int
    n_frames: int
    score: float


def frame_scores(corpus, recording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two parts of the background score of each frame of one recording.

    Returns
    -------
    openness, speed : ndarray, shape (F,)
        Outer + inner lip height, and pose + mouth speed (canonical units; module docstring).
    bad : ndarray, shape (F,), bool
        Lost or unreliable frames (never part of a stretch).
    """
    rows = slice(recording.first_row, recording.first_row + recording.n_frames)
    table = corpus.frame_table[rows]
    lips = corpus.raw_lips[rows].astype(np.float64)
    transforms = corpus.transforms[rows].astype(np.float64)
    mouth = corpus.raw_landmarks[rows, 48:68].astype(np.float64)
    openness = np.maximum(lips[:, 0], 0) + np.maximum(lips[:, 1], 0)
    pose_speed = np.zeros(len(openness))
    mouth_speed = np.zeros(len(openness))
    if len(openness) > 1:
        # the template's stable points of frame k-1, seen through frame k's pose
        image_points = apply_transform(invert_transform(transforms[:-1]), TEMPLATE)
        moved = apply_transform(transforms[1:], image_points)
        step = np.linalg.norm(moved - TEMPLATE, axis=-1).mean(axis=-1)
        pose_speed[1:] = step
        pose_speed[0] = step[0]
        mouth_step = np.linalg.norm(np.diff(mouth, axis=0), axis=-1).mean(axis=-1)
        mouth_speed[1:] = mouth_step
        mouth_speed[0] = mouth_step[0]
    bad = table["lost"] | table["unreliable"] | ~np.isfinite(openness)
    bad |= ~np.isfinite(pose_speed) | ~np.isfinite(mouth_speed)
    return openness, pose_speed + mouth_speed, bad


def choose_background_stretch(corpus, seconds: float = BACKGROUND_SECONDS) -> BackgroundStretch:
    """The corpus stretch that needs the least correction (module docstring).

    Raises
    ------
    UnitselError
        When no recording has a window of frames with a tracked face.
    """
    per_recording = []
    for recording in corpus.recordings:
        if recording.n_frames == 0:
            continue
        openness, speed, bad = frame_scores(corpus, recording)
        per_recording.append((recording, openness, speed, bad))
    good_open = np.concatenate([o[~b] for _, o, _, b in per_recording]) if per_recording else []
    good_speed = np.concatenate([s[~b] for _, _, s, b in per_recording]) if per_recording else []
    if not len(good_open):
        raise UnitselError(f"{corpus.path}: no recording frame has a tracked face, so there is "
                           "no default background; give one with background=FILE")
    open_scale = max(float(np.median(good_open)), 1e-6)
    speed_scale = max(float(np.median(good_speed)), 1e-6)
    best: BackgroundStretch | None = None
    for recording, openness, speed, bad in per_recording:
        score = np.where(bad, np.inf, openness / open_scale + speed / speed_scale)
        length = min(recording.n_frames, max(1, round(seconds * recording.fps)))
        finite = np.where(np.isfinite(score), score, 0.0)
        sums = np.convolve(finite, np.ones(length), mode="valid")
        bad_counts = np.convolve(bad.astype(np.float64), np.ones(length), mode="valid")
        means = np.where(bad_counts > 0, np.inf, sums / length)
        first = int(np.argmin(means))
        if np.isfinite(means[first]) and (best is None or means[first] < best.score - 1e-12):
            best = BackgroundStretch(recording.id, first, length, float(means[first]))
    if best is None:
        raise UnitselError(f"{corpus.path}: no recording has {seconds:g} s with the face "
                           "tracked in every frame for a default background; give one with "
                           "background=FILE")
    return best


def corpus_background(corpus, fps: float, stretch: BackgroundStretch | None = None
                      ) -> BackgroundTrack:
    """A background track from a stretch of a corpus recording (module docstring)."""
    stretch = stretch or choose_background_stretch(corpus)
    recording = corpus.recordings_by_id[stretch.recording]
    if not Path(recording.path).is_file():
        raise UnitselError(
            f"{recording.path}: the corpus recording used as the default background is missing; "
            "restore it (the corpus keeps absolute paths) or give background=FILE")
    first_row = recording.first_row + stretch.first_frame
    rows = np.arange(first_row, first_row + stretch.n_frames)
    video = VideoFrames(recording.path, n_frames=recording.n_frames)
    patches = corpus.patches

    def image(j: int) -> np.ndarray:
        return video.frame(stretch.first_frame + j)

    def patch(j: int, _image: np.ndarray) -> np.ndarray:
        return patches[rows[j]]

    start = stretch.first_frame / recording.fps
    description = (f"{Path(recording.path).name} {start:.2f}–"
                   f"{start + stretch.n_frames / recording.fps:.2f} s (ping-pong)")
    return BackgroundTrack(description, float(fps), recording.fps, stretch.n_frames,
                           recording.width, recording.height,
                           corpus.transforms[rows].astype(np.float64),
                           np.asarray(corpus.raw_landmarks[rows], dtype=np.float64), image,
                           patch, _close=video.close,
                           mouth_offset=corpus.mouth_offset(recording.id))


# --- a user's photo or video -----------------------------------------------------------------


def _interpolate_lost(landmarks: np.ndarray, lost: np.ndarray) -> np.ndarray:
    """Landmarks of lost frames interpolated (per coordinate) from the found ones."""
    if not lost.any():
        return landmarks
    found = np.flatnonzero(~lost)
    flat = landmarks.reshape(len(landmarks), -1).copy()
    for c in range(flat.shape[1]):
        flat[lost, c] = np.interp(np.flatnonzero(lost), found, flat[found, c])
    return flat.reshape(landmarks.shape)


def _read_image(path: Path) -> np.ndarray:
    data = np.fromfile(str(path), dtype=np.uint8) if path.is_file() else None
    if data is None:
        raise UnitselError(f"{path}: no such background image")
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None:
        raise UnitselError(f"{path}: not a readable image (PNG, JPEG, BMP, TIFF or WebP)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def file_background(path: str | Path, fps: float,
                    geometry: PatchGeometry = LOWER_FACE) -> BackgroundTrack:
    """A background track from a still photo or a video of the speaker (module docstring).

    Raises
    ------
    UnitselError
        The file is missing or unreadable, or no face is found in it.
    """
    from unitsel.face.tracker import iter_gray, track_face

    path = Path(path)
    if not path.exists():
        raise UnitselError(f"{path}: no such background file")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        still = _read_image(path)
        track = track_face([cv2.cvtColor(still, cv2.COLOR_RGB2GRAY)], 25.0)
        if track.lost[0]:
            raise UnitselError(f"{path}: no face found in the background image; give a frontal "
                               "photo of the corpus speaker with the face clearly visible")
        landmarks = track.raw.astype(np.float64)  # one frame: nothing to smooth
        source_fps, length = float(fps), 1
        width, height = still.shape[1], still.shape[0]

        def image(j: int) -> np.ndarray:
            return still
        close = lambda: None  # noqa: E731
        notes: list[str] = []
    else:
        info = probe(path)
        video_fps = info.fps
        track = track_face(iter_gray(rgb for _time, rgb in iter_frames(path)), video_fps)
        n = len(track.lost)
        if n == 0 or track.lost.all():
            raise UnitselError(f"{path}: no face found in any of its {n} frames; the background "
                               "video must show the corpus speaker's face")
        notes = list(track.notes)
        if track.lost.any():
            notes.append(f"background {path.name}: face lost in {int(track.lost.sum())} of {n} "
                         "frames; their pose is interpolated from the neighbouring frames")
        landmarks = _interpolate_lost(track.landmarks.astype(np.float64), track.lost)
        source_fps, length = float(video_fps), n
        width, height = info.width, info.height
        video = VideoFrames(path, n_frames=n)

        def image(j: int) -> np.ndarray:
            return video.frame(j)
        close = video.close
    transforms = to_canonical_transform(landmarks)
    canonical = apply_transform(transforms, landmarks)

    downscale = recording_downscale(geometry.image_to_patch(transforms))  # one cut throughout

    def patch(j: int, frame: np.ndarray) -> np.ndarray:
        return warp_patch(frame, transforms[j], geometry, downscale)

    kind = "photo" if length == 1 and path.suffix.lower() in IMAGE_SUFFIXES else "video"
    return BackgroundTrack(f"{path.name} ({kind})", float(fps), source_fps, length, width,
                           height, transforms, canonical, image, patch, notes, close)


__all__ = [
    "BACKGROUND_SECONDS",
    "IMAGE_SUFFIXES",
    "BackgroundFrame",
    "BackgroundStretch",
    "BackgroundTrack",
    "choose_background_stretch",
    "corpus_background",
    "file_background",
    "frame_scores",
    "ping_pong",
]
