"""Face track: dlib HOG detection where needed, 68 landmarks on every frame (DESIGN.md §6).

Tracking
    The HOG frontal detector runs on the first frame and whenever the track fails a check — it
    is ~10x slower than the landmarks. It looks for the face on the frame scaled down to a
    200-pixel short side first (:data:`DETECTION_SHORT_SIDE`), then at full size without
    upsampling, then upsampled once; a level that cannot find a face of the size last seen is
    skipped, and until a first face is found the upsampled level runs on every 5th frame.
    Otherwise the box for frame t comes from the landmarks of frame t-1: their bounding box,
    enlarged and shifted the way the detector's boxes relate to the landmarks they yield
    (:data:`BOX_SCALE`, :data:`BOX_SHIFT`, measured on GRID). Each frame's landmarks must pass
    four checks, else the detector runs on the frame:

    - *degenerate*: inter-ocular distance under :data:`MIN_EYE_DISTANCE` pixels, or changed by
      more than :data:`MAX_SCALE_CHANGE` since the previous frame;
    - *outside*: more than :data:`MAX_OUTSIDE` of the points outside the frame;
    - *implausible shape*: after the pose fit, brows, eyes and nose (17–47) are further than
      :data:`MAX_SHAPE_RESIDUAL` (RMS, canonical units) from the frontal mean shape;
    - *appearance*: the upper face (brows, eyes, nose; pose-normalised, 35x24 pixels) correlates
      less than :data:`MIN_APPEARANCE` with its look at the last detection. The predictor turns
      any image into a face-like shape, so this is what notices a blank frame, a cut, or a face
      that has left the box.

    No detection → the frame is *lost* and the next frame detects again (blank frames, of
    grey-level standard deviation under :data:`MIN_CONTRAST`, are lost without a search). A
    detection that disagrees with the track it replaces (IoU under :data:`DISAGREEMENT_IOU`)
    marks the frame *unreliable* and starts a new smoothing run. With several faces in view
    the tracker takes the one overlapping the previous track, else the largest, and says so in
    its notes.

Smoothing
    Zero-phase Savitzky–Golay filtering along time, per coordinate, within each run of
    consecutive found frames (:func:`smooth_landmarks`; :class:`LandmarkSmoother` gives the same
    result one frame at a time, so that patches can be cut while frames are still in memory).
    The window is ~0.2 s (5 frames at 25 fps) with a quadratic fit: it cuts the predictor's
    frame-to-frame jitter (integer pixels) by ~30 % and is gentle enough for bilabial closures:
    on GRID the smoothed inner-lip minimum at a b/p onset is within 0.02 canonical units
    (~1 pixel) of the raw one, median difference 0. (The raw minimum itself is ~0.02-0.07, not
    0: dlib keeps its inner-lip points 62 and 66 a pixel or two apart on pressed lips.)
"""

from __future__ import annotations

import functools
import importlib.util
import operator
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path

import cv2
import dlib
import numba
import numpy as np

from unitsel.errors import UnitselError
from unitsel.face.canonical import (
    MEAN_SHAPE,
    STABLE_POINTS,
    apply_transform,
    to_canonical_transform,
)
from unitsel.face.savgol import savgol_coeffs, savgol_filter

PREDICTOR_FILE = "models/shape_predictor_68_face_landmarks.dat"

BOX_SCALE = (1.14, 1.05)
"""Detector box size over the landmarks' bounding box (x, y); mean over GRID detections."""
BOX_SHIFT = (0.036, -0.080)
"""Detector box centre minus landmark-box centre, in landmark-box sizes (x, y)."""

DETECTION_SHORT_SIDE = 200
"""The detector first runs on the frame scaled to this short side (faces over ~1/3 of the
frame height); only if that finds nothing, at full size, then upsampled once."""
MIN_CONTRAST = 4.0
"""Frames whose grey levels vary less than this (standard deviation) are blank: no search."""
DETECTOR_WINDOW = 80
"""dlib's HOG frontal detector finds faces of about this many pixels and more."""
UPSAMPLED_SEARCH_EVERY = 5
"""Before any face is found, the upsampled (4x slower) search runs on every 5th frame."""
LARGE_FRAME_LINES = 540
"""Frames of this short side and more (720p: a faceless frame's full-size search ~0.09 s, the
upsampled one ~0.4 s) skip the upsampled level (faces under 80 px) and, before the first face,
try the full size on every 5th search only (the coarse level on every frame); GRID, demo: not."""

MIN_EYE_DISTANCE = 8.0
MAX_SCALE_CHANGE = 0.25
MAX_OUTSIDE = 0.10
MAX_SHAPE_RESIDUAL = 0.15
MIN_APPEARANCE = 0.5
DISAGREEMENT_IOU = 0.3

SMOOTHING_SECONDS = 0.2
SMOOTHING_POLYORDER = 2

JUMP_FACTOR = 8.0
"""A frame whose landmarks moved more than this many times the track's median speed ..."""
JUMP_FLOOR = 0.04
"""... and more than this (mean displacement of the 68 points, canonical units) is unreliable."""

_XY = operator.attrgetter("x", "y")
_APPEARANCE_PPU = 16.0
_APPEARANCE_RECT = (-1.1, -0.55, 1.1, 0.95)  # canonical left, top, right, bottom


# --- models ---------------------------------------------------------------------------------


def shape_predictor_path() -> Path:
    """The 68-point model file of the ``face-recognition-models`` package.

    Found without importing the package (its ``__init__`` needs ``pkg_resources``, which recent
    setuptools no longer ships).
    """
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        raise UnitselError("the face landmark model is missing: install the "
                           "face-recognition-models package (pip install face-recognition-models)")
    path = Path(next(iter(spec.submodule_search_locations))) / PREDICTOR_FILE
    if not path.is_file():
        raise UnitselError(f"the face landmark model {path} is missing; reinstall the "
                           "face-recognition-models package")
    return path


@dataclass(frozen=True)
class FaceModels:
    """The dlib models the tracker runs."""

    detector: dlib.fhog_object_detector
    predictor: dlib.shape_predictor


@functools.cache
def load_face_models() -> FaceModels:
    """dlib's HOG frontal detector and 68-point shape predictor, loaded once per process."""
    return FaceModels(dlib.get_frontal_face_detector(),
                      dlib.shape_predictor(str(shape_predictor_path())))


# --- per-frame checks (numba: the predictor leaves the caches cold, so every small numpy call
# costs ~3x its usual time; one compiled call per frame does the checks in a few microseconds)


CHECK_PASSED, DEGENERATE, OUTSIDE, IMPLAUSIBLE_SHAPE, APPEARANCE = range(5)
CHECK_NAMES = {DEGENERATE: "degenerate", OUTSIDE: "outside", IMPLAUSIBLE_SHAPE: "shape",
               APPEARANCE: "appearance"}

_STABLE = np.array(STABLE_POINTS)
_TEMPLATE = MEAN_SHAPE[_STABLE].copy()
_UPPER_MEAN = MEAN_SHAPE[17:48].copy()
_APPEARANCE_SIZE = (round((_APPEARANCE_RECT[2] - _APPEARANCE_RECT[0]) * _APPEARANCE_PPU),
                    round((_APPEARANCE_RECT[3] - _APPEARANCE_RECT[1]) * _APPEARANCE_PPU))
_LIMITS = np.array([MIN_EYE_DISTANCE, MAX_SCALE_CHANGE, MAX_OUTSIDE,
                    MAX_SHAPE_RESIDUAL**2 * 31, MIN_APPEARANCE, *BOX_SCALE, *BOX_SHIFT])


@numba.njit(cache=True, error_model="numpy")
def _similarity(landmarks):  # pragma: no cover - compiled
    """``(a, b, tx, ty)`` of the image → canonical similarity (as canonical.py's)."""
    n = _STABLE.shape[0]
    zx = zy = wx = wy = 0.0
    for i in range(n):
        zx += landmarks[_STABLE[i], 0]
        zy += landmarks[_STABLE[i], 1]
        wx += _TEMPLATE[i, 0]
        wy += _TEMPLATE[i, 1]
    zx /= n
    zy /= n
    wx /= n
    wy /= n
    re = im = norm = 0.0
    for i in range(n):
        ux = landmarks[_STABLE[i], 0] - zx
        uy = landmarks[_STABLE[i], 1] - zy
        vx = _TEMPLATE[i, 0] - wx
        vy = _TEMPLATE[i, 1] - wy
        re += ux * vx + uy * vy
        im += ux * vy - uy * vx
        norm += ux * ux + uy * uy
    a = re / norm
    b = im / norm
    return a, b, wx - (a * zx - b * zy), wy - (b * zx + a * zy)


@numba.njit(cache=True, error_model="numpy")
def _appearance_into(gray, a, b, tx, ty, out):  # pragma: no cover - compiled
    """Pose-normalised upper face into ``out`` (zero mean, unit norm; all zero if featureless).

    Bilinear samples of the canonical rectangle ``_APPEARANCE_RECT`` at ``_APPEARANCE_PPU``,
    pixel centres at +0.5, image border repeated.
    """
    height, width = gray.shape
    columns, rows = _APPEARANCE_SIZE
    left, top = _APPEARANCE_RECT[0], _APPEARANCE_RECT[1]
    scale = a * a + b * b
    total = 0.0
    for row in range(rows):
        qy = top + (row + 0.5) / _APPEARANCE_PPU - ty
        for column in range(columns):
            qx = left + (column + 0.5) / _APPEARANCE_PPU - tx
            x = min(max((a * qx + b * qy) / scale, 0.0), width - 1.0)
            y = min(max((-b * qx + a * qy) / scale, 0.0), height - 1.0)
            x0 = int(x)
            y0 = int(y)
            x1 = min(x0 + 1, width - 1)
            y1 = min(y0 + 1, height - 1)
            fx = x - x0
            fy = y - y0
            value = ((gray[y0, x0] * (1 - fx) + gray[y0, x1] * fx) * (1 - fy)
                     + (gray[y1, x0] * (1 - fx) + gray[y1, x1] * fx) * fy)
            out[row * columns + column] = value
            total += value
    mean = total / out.size
    energy = 0.0
    for i in range(out.size):
        out[i] -= mean
        energy += out[i] * out[i]
    if energy < 4.0 * out.size:  # contrast under ~2 grey levels RMS: nothing there
        out[:] = 0.0
        return
    out /= np.sqrt(energy)


@numba.njit(cache=True, error_model="numpy")
def _check_landmarks(landmarks, gray, previous_eyes, reference, limits, look, box
                     ):  # pragma: no cover - compiled
    """Run the module docstring's checks on one frame's landmarks.

    Returns ``(code, eye_distance)``; fills ``box`` with the detector-like box of the
    landmarks (for the next frame) and ``look`` with their appearance.
    """
    height, width = gray.shape
    ex = 0.5 * (landmarks[42, 0] + landmarks[45, 0] - landmarks[36, 0] - landmarks[39, 0])
    ey = 0.5 * (landmarks[42, 1] + landmarks[45, 1] - landmarks[36, 1] - landmarks[39, 1])
    eyes = np.sqrt(ex * ex + ey * ey)
    if not eyes >= limits[0] or abs(eyes / previous_eyes - 1.0) > limits[1]:
        return DEGENERATE, eyes
    low_x = low_y = np.inf
    high_x = high_y = -np.inf
    outside = 0
    for i in range(landmarks.shape[0]):
        x = landmarks[i, 0]
        y = landmarks[i, 1]
        low_x = min(low_x, x)
        low_y = min(low_y, y)
        high_x = max(high_x, x)
        high_y = max(high_y, y)
        if x < -1 or y < -1 or x > width or y > height:
            outside += 1
    size_x = high_x - low_x
    size_y = high_y - low_y
    centre_x = 0.5 * (low_x + high_x) + limits[7] * size_x
    centre_y = 0.5 * (low_y + high_y) + limits[8] * size_y
    box[0] = centre_x - 0.5 * limits[5] * size_x
    box[1] = centre_y - 0.5 * limits[6] * size_y
    box[2] = centre_x + 0.5 * limits[5] * size_x
    box[3] = centre_y + 0.5 * limits[6] * size_y
    if outside > limits[2] * landmarks.shape[0]:
        return OUTSIDE, eyes
    a, b, tx, ty = _similarity(landmarks)
    residual = 0.0
    for i in range(_UPPER_MEAN.shape[0]):
        x = a * landmarks[17 + i, 0] - b * landmarks[17 + i, 1] + tx - _UPPER_MEAN[i, 0]
        y = b * landmarks[17 + i, 0] + a * landmarks[17 + i, 1] + ty - _UPPER_MEAN[i, 1]
        residual += x * x + y * y
    if not residual <= limits[3]:
        return IMPLAUSIBLE_SHAPE, eyes
    _appearance_into(gray, a, b, tx, ty, look)
    if reference.size:
        correlation = 0.0
        for i in range(look.size):
            correlation += look[i] * reference[i]
        if correlation < limits[4]:
            return APPEARANCE, eyes
    return CHECK_PASSED, eyes


_NO_REFERENCE = np.zeros(0)


def _appearance(gray: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """The pose-normalised upper face of ``landmarks`` (see :func:`_appearance_into`)."""
    look = np.empty(_APPEARANCE_SIZE[0] * _APPEARANCE_SIZE[1], dtype=np.float64)
    _appearance_into(gray, *_similarity(landmarks), look)
    return look


def _box_from_landmarks(landmarks: np.ndarray) -> np.ndarray:
    """Detector-like ``(left, top, right, bottom)`` box for a set of landmarks."""
    low = landmarks.min(axis=0)
    high = landmarks.max(axis=0)
    size = high - low
    centre = 0.5 * (low + high) + np.asarray(BOX_SHIFT) * size
    half = 0.5 * np.asarray(BOX_SCALE) * size
    return np.concatenate([centre - half, centre + half])


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    width = min(a[2], b[2]) - max(a[0], b[0])
    height = min(a[3], b[3]) - max(a[1], b[1])
    if width <= 0 or height <= 0:
        return 0.0
    inter = width * height
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union)


def _rect(box: np.ndarray) -> dlib.rectangle:
    left, top, right, bottom = (round(v) for v in box.tolist())
    return dlib.rectangle(left, top, right, bottom)


def _eye_distance(landmarks: np.ndarray) -> float:
    (x36, y36), (x39, y39), (x42, y42), (x45, y45) = landmarks[[36, 39, 42, 45]].tolist()
    return 0.5 * float(np.hypot(x42 + x45 - x36 - x39, y42 + y45 - y36 - y39))


# --- the tracker ----------------------------------------------------------------------------


@dataclass
class FaceObservation:
    """What the tracker found in one frame.

    Attributes
    ----------
    landmarks : ndarray, shape (68, 2), float64, or None
        Raw (unsmoothed) landmarks in image pixels (dlib gives whole pixels); None when lost.
    detected : bool
        The tracker searched this frame for a face (first frame, failed check, lost track).
    unreliable : bool
        The detection disagreed with the track it replaced.
    new_run : bool
        Smoothing must not reach across from the previous frame to this one.
    failed_check : str or None
        Why the tracked landmarks were rejected (``"appearance"``, ``"outside"``, ...).
    """

    landmarks: np.ndarray | None
    detected: bool = False
    unreliable: bool = False
    new_run: bool = False
    failed_check: str | None = None


@dataclass
class _SeveralFaces:
    frames: int = 0
    first: int = -1
    most: int = 0


class FaceTracker:
    """Follow one face through a sequence of grayscale frames (module docstring).

    Parameters
    ----------
    models : FaceModels, optional
        Defaults to :func:`load_face_models`.

    Attributes
    ----------
    detector_runs : int
        Frames on which the detector ran.
    check_failures : dict
        How often each check rejected the tracked landmarks.
    """

    def __init__(self, models: FaceModels | None = None):
        self.models = models or load_face_models()
        self.detector_runs = 0
        self.check_failures: dict[str, int] = {}
        self._landmarks: np.ndarray | None = None  # the previous frame's, None when lost
        self._eyes = 0.0  # their inter-ocular distance in pixels
        self._reference = _NO_REFERENCE  # appearance at the last detection
        self._look = np.empty(_APPEARANCE_SIZE[0] * _APPEARANCE_SIZE[1])  # scratch
        self._last_box: np.ndarray | None = None  # the box the last landmarks came from
        self._next_box = np.zeros(4)  # the box for the next frame
        self._frame = -1
        self._several = _SeveralFaces()
        self._searches = 0  # detector runs before the first face

    # -- public --

    def update(self, gray: np.ndarray) -> FaceObservation:
        """Landmarks of the next frame (``gray``: (H, W) uint8)."""
        self._frame += 1
        if self._landmarks is None:
            return self._start(gray, previous_box=self._last_box, after_loss=True)
        box = self._next_box.copy()
        landmarks = self._predict(gray, box)
        code, eyes = _check_landmarks(landmarks, gray, self._eyes, self._reference, _LIMITS,
                                      self._look, self._next_box)
        if code == CHECK_PASSED:
            self._landmarks = landmarks
            self._eyes = eyes
            self._last_box = box
            return FaceObservation(landmarks)
        failed = CHECK_NAMES[code]
        self.check_failures[failed] = self.check_failures.get(failed, 0) + 1
        observation = self._start(gray, previous_box=box, after_loss=False)
        observation.failed_check = failed
        return observation

    def notes(self, fps: float | None = None) -> list[str]:
        """Things the user should hear about (several faces in view)."""
        notes = []
        if self._several.frames:
            first = self._several.first
            when = f"frame {first}" + (f", {first / fps:.2f} s" if fps else "")
            notes.append(
                f"several faces in view ({self._several.most} at most) in {self._several.frames} "
                f"detection(s), first at {when}: followed the one overlapping the track, "
                "else the largest")
        return notes

    # -- steps --

    def _predict(self, gray: np.ndarray, box: np.ndarray) -> np.ndarray:
        shape = self.models.predictor(gray, _rect(box))
        # the fastest way out of dlib's point objects (~30 % faster than a list of tuples)
        return np.fromiter(chain.from_iterable(map(_XY, shape.parts())), np.float64,
                           count=136).reshape(68, 2)

    def _detect(self, gray: np.ndarray, previous_box: np.ndarray | None) -> np.ndarray | None:
        if cv2.meanStdDev(gray)[1][0, 0] < MIN_CONTRAST:  # a blank frame (fade, black intro)
            return None
        self.detector_runs += 1
        boxes = np.zeros((0, 4))
        for scale, upsample in self._detection_levels(gray.shape):
            image = gray if scale == 1.0 else cv2.resize(
                gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            rects, _scores, _kinds = self.models.detector.run(image, upsample, 0.0)
            if len(rects):
                boxes = np.array([(r.left(), r.top(), r.right(), r.bottom()) for r in rects],
                                 dtype=np.float64) / scale
                break
        if not len(boxes):
            return None
        if len(boxes) > 1:
            if not self._several.frames:
                self._several.first = self._frame
            self._several.frames += 1
            self._several.most = max(self._several.most, len(boxes))
            if previous_box is not None:
                overlaps = np.array([_iou(b, previous_box) for b in boxes])
                if overlaps.max() > 0:
                    return boxes[int(np.argmax(overlaps))]
        areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        return boxes[int(np.argmax(areas))]

    def _detection_levels(self, shape: tuple[int, int]) -> list[tuple[float, int]]:
        """``(scale, upsample)`` to try in turn (module docstring): coarse first (cheap, and
        enough for a talking head's face), full size, upsampled once — each only where the face
        can be (its last size rules levels out; before the first face the slow level runs on
        every :data:`UPSAMPLED_SEARCH_EVERY`-th search; large frames: :data:`LARGE_FRAME_LINES`)."""
        coarse, large = DETECTION_SHORT_SIDE / min(shape), min(shape) >= LARGE_FRAME_LINES
        size = None if self._last_box is None else float(self._last_box[2] - self._last_box[0])
        sparse_turn, levels = self._searches % UPSAMPLED_SEARCH_EVERY == 0, []
        if coarse < 0.9 and (size is None or size * coarse >= 1.2 * DETECTOR_WINDOW):
            levels.append((coarse, 0))
        if not (large and size is None and not sparse_turn):
            levels.append((1.0, 0))
        if size is None:
            self._searches += 1
        if not large and (sparse_turn if size is None else size < 1.5 * DETECTOR_WINDOW):
            levels.append((1.0, 1))
        return levels

    def _start(self, gray: np.ndarray, previous_box: np.ndarray | None,
               after_loss: bool) -> FaceObservation:
        box = self._detect(gray, previous_box)
        if box is None:
            self._landmarks = None
            self._reference = _NO_REFERENCE
            return FaceObservation(None, detected=True, new_run=True)
        landmarks = self._predict(gray, box)
        disagrees = previous_box is not None and not after_loss and (
            _iou(box, previous_box) < DISAGREEMENT_IOU)
        self._landmarks = landmarks
        self._eyes = _eye_distance(landmarks)
        self._last_box = box
        self._next_box = _box_from_landmarks(landmarks)
        self._reference = _appearance(gray, landmarks)
        return FaceObservation(landmarks, detected=True, unreliable=disagrees,
                               new_run=after_loss or disagrees)

# --- smoothing ------------------------------------------------------------------------------


def smoothing_window(fps: float) -> int:
    """Odd Savitzky–Golay window of ~:data:`SMOOTHING_SECONDS` at ``fps`` (at least 5)."""
    frames = round(SMOOTHING_SECONDS * fps)
    return max(5, frames + 1 - frames % 2)


def _short_run_filter(run: np.ndarray, polyorder: int) -> np.ndarray:
    """A run shorter than the window: the largest odd window that fits, or no smoothing."""
    length = len(run)
    short = length if length % 2 else length - 1
    order = min(polyorder, short - 1)
    if short < 3 or order >= short - 1:
        return run.astype(np.float64)
    return savgol_filter(run, short, order)


def run_starts(found: np.ndarray, new_run: np.ndarray | None = None) -> np.ndarray:
    """Frames where a run of found frames begins (``found[i]`` after a gap, or ``new_run``)."""
    found = np.asarray(found, dtype=bool)
    starts = found & ~np.concatenate([[False], found[:-1]])
    if new_run is not None:
        starts |= found & np.asarray(new_run, dtype=bool)
    return starts


def smooth_landmarks(landmarks: np.ndarray, window: int, polyorder: int = SMOOTHING_POLYORDER,
                     new_run: np.ndarray | None = None) -> np.ndarray:
    """Zero-phase Savitzky–Golay smoothing per run of found frames (module docstring).

    Parameters
    ----------
    landmarks : ndarray, shape (F, 68, 2)
        Raw landmarks, NaN in lost frames.
    window : int
        Odd window length in frames (:func:`smoothing_window`).
    new_run : ndarray of bool, shape (F,), optional
        Frames where a run must start even though the previous frame was found.

    Returns
    -------
    ndarray, shape (F, 68, 2), float64 (NaN stays NaN)
    """
    landmarks = np.asarray(landmarks, dtype=np.float64)
    found = np.isfinite(landmarks).all(axis=(1, 2))
    out = np.full_like(landmarks, np.nan)
    starts = run_starts(found, new_run)
    # A run ends before the next start or the next lost frame.
    boundaries = np.flatnonzero(starts | ~found)
    for start in np.flatnonzero(starts):
        later = boundaries[boundaries > start]
        stop = int(later[0]) if len(later) else len(found)
        run = landmarks[start:stop]
        if len(run) >= window:
            out[start:stop] = savgol_filter(run, window, polyorder)
        else:
            out[start:stop] = _short_run_filter(run, polyorder)
    return out


class LandmarkSmoother:
    """:func:`smooth_landmarks`, one frame at a time.

    ``push`` a frame's raw landmarks (None when lost); it returns the frames whose smoothed
    landmarks are now final, in order, each ``(key, landmarks or None)``. A frame waits at most
    ``window`` frames. ``flush`` at the end returns the rest.
    """

    def __init__(self, window: int, polyorder: int = SMOOTHING_POLYORDER):
        if window < 3 or window % 2 == 0:
            raise ValueError(f"the smoothing window must be odd and >= 3, not {window}")
        self.window = window
        self.polyorder = polyorder
        self.half = window // 2
        # Row k: weights giving the fitted polynomial at position k of a window (scipy's
        # "interp" edges use the same least-squares fit).
        self._weights = np.stack([savgol_coeffs(window, polyorder, pos=k)
                                  for k in range(window)])
        # The run's last `window` frames, each stored twice (at i and i + window) so that the
        # window in time order is always the contiguous slice [next : next + window].
        self._ring = np.empty((2 * window, 136))
        self._next = 0
        self._keys: deque = deque()  # keys of this run's frames not yet returned
        self._length = 0

    def push(self, key, landmarks: np.ndarray | None, new_run: bool = False) -> list:
        """Add one frame; return the frames that are now final."""
        out = []
        if landmarks is None or new_run:
            out.extend(self._end_run())
        if landmarks is None:
            out.append((key, None))
            return out
        flat = np.reshape(landmarks, 136)
        self._ring[self._next] = flat
        self._ring[self._next + self.window] = flat
        self._next = (self._next + 1) % self.window
        self._keys.append(key)
        self._length += 1
        if self._length == self.window:
            window = self._window()
            for k in range(self.half + 1):
                out.append((self._keys.popleft(), self._value(k, window)))
        elif self._length > self.window:
            out.append((self._keys.popleft(), self._value(self.half, self._window())))
        return out

    def flush(self) -> list:
        """End the track: the frames still waiting."""
        return self._end_run()

    def _window(self) -> np.ndarray:
        return self._ring[self._next:self._next + self.window]

    def _value(self, position: int, window: np.ndarray) -> np.ndarray:
        return (self._weights[position] @ window).reshape(68, 2)

    def _end_run(self) -> list:
        out = []
        if self._length >= self.window:
            window = self._window()
            first = self.window - len(self._keys)
            for k, key in enumerate(self._keys, start=first):
                out.append((key, self._value(k, window)))
        elif self._length:
            # fewer frames than the window: they sit in time order at [next - length, next)
            run = self._ring[self._next - self._length + self.window:self._next + self.window]
            smoothed = _short_run_filter(run.reshape(-1, 68, 2), self.polyorder)
            out.extend(zip(self._keys, smoothed, strict=True))
        self._keys.clear()
        self._length = 0
        self._next = 0
        return out


# --- jumps ----------------------------------------------------------------------------------


def landmark_speed(canonical: np.ndarray) -> np.ndarray:
    """Mean displacement of the 68 points since the previous frame (canonical units).

    Parameters
    ----------
    canonical : ndarray, shape (F, 68, 2)
        Landmarks in a pose-normalised frame (NaN where lost).

    Returns
    -------
    ndarray, shape (F,) — NaN for the first frame and next to lost frames.
    """
    canonical = np.asarray(canonical, dtype=np.float64)
    speed = np.full(len(canonical), np.nan)
    if len(canonical) > 1:
        speed[1:] = np.linalg.norm(np.diff(canonical, axis=0), axis=2).mean(axis=1)
    return speed


def jump_flags(speed: np.ndarray, factor: float = JUMP_FACTOR,
               floor: float = JUMP_FLOOR) -> np.ndarray:
    """Frames whose landmark speed is far above the track's median speed (module docstring)."""
    speed = np.asarray(speed, dtype=np.float64)
    known = np.isfinite(speed)
    if not known.any():
        return np.zeros(len(speed), dtype=bool)
    typical = float(np.median(speed[known]))
    limit = max(factor * typical, floor)
    return known & (speed > limit)


# --- a whole track (for tests, benchmarks and scripts) --------------------------------------


@dataclass
class FaceTrack:
    """A face track of F frames: raw and smoothed landmarks and flags."""

    raw: np.ndarray  # (F, 68, 2) float32, NaN where lost
    landmarks: np.ndarray  # (F, 68, 2) float32, smoothed
    detected: np.ndarray  # (F,) bool
    lost: np.ndarray  # (F,) bool
    unreliable: np.ndarray  # (F,) bool
    new_run: np.ndarray  # (F,) bool
    notes: list[str] = field(default_factory=list)


def track_face(frames: Iterable[np.ndarray], fps: float, models: FaceModels | None = None
               ) -> FaceTrack:
    """Track the face through grayscale frames and smooth it (no pose, no patches)."""
    tracker = FaceTracker(models)
    observations = [tracker.update(gray) for gray in frames]
    nan = np.full((68, 2), np.nan, dtype=np.float32)
    raw = np.array([o.landmarks if o.landmarks is not None else nan for o in observations],
                   dtype=np.float32).reshape(-1, 68, 2)
    new_run = np.array([o.new_run for o in observations], dtype=bool)
    smoothed = smooth_landmarks(raw, smoothing_window(fps), new_run=new_run)
    unreliable = np.array([o.unreliable for o in observations], dtype=bool)
    unreliable |= jump_flags(landmark_speed(apply_transform(to_canonical_transform(smoothed),
                                                            raw)))
    return FaceTrack(raw=raw, landmarks=smoothed.astype(np.float32),
                     detected=np.array([o.detected for o in observations], dtype=bool),
                     lost=np.array([o.landmarks is None for o in observations], dtype=bool),
                     unreliable=unreliable, new_run=new_run, notes=tracker.notes(fps))


def iter_gray(rgb_frames: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    """Grayscale (as dlib wants it) of RGB frames."""
    for rgb in rgb_frames:
        yield cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
