"""Objective quality metrics of a synthesis against its real recording (DESIGN.md §8).

Plain functions over numpy arrays. Tracks are per output frame, frame ``k`` of both sides
showing the instant ``(k + 0.5) / fps`` (the frame-centre rule of the corpus builder and the
renderer), so they are compared frame by frame; the caller cuts both to a common length
(:func:`common_length`). Frames where either side has no measurement (NaN: the tracker lost the
face) are left out of every per-frame metric, and a metric with no frame left is NaN.

Units: lip measures and landmarks in canonical units (inter-ocular distance 1,
:mod:`unitsel.face.canonical`), PSNR in dB.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numba
import numpy as np

from unitsel.face.tracker import landmark_speed


def common_length(*tracks: np.ndarray) -> list[np.ndarray]:
    """The tracks cut to the shortest one's frame count (along axis 0)."""
    n = min(len(t) for t in tracks)
    return [np.asarray(t)[:n] for t in tracks]


def _paired_frames(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a`` and ``b`` as (F, d) float arrays without the frames that are NaN in either."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"tracks of shapes {a.shape} and {b.shape} cannot be compared frame by "
                         "frame; cut them to a common length first (common_length)")
    a = a.reshape(len(a), -1)
    b = b.reshape(len(b), -1)
    known = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    return a[known], b[known]


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root-mean-square difference of two tracks, over frames known in both.

    Parameters
    ----------
    a, b : ndarray, shape (F,) or (F, ...)
        Per-frame values (one lip measure, or several per frame).

    Returns
    -------
    float
        ``sqrt(mean((a - b)^2))`` over all values of the known frames; NaN without any.
    """
    a, b = _paired_frames(a, b)
    if not a.size:
        return math.nan
    return float(np.sqrt(np.mean((a - b) ** 2)))


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two 1-D tracks over frames known in both.

    NaN when fewer than two frames are known or either track is constant there (a correlation
    is undefined, not zero).
    """
    a, b = _paired_frames(np.asarray(a).reshape(-1), np.asarray(b).reshape(-1))
    a, b = a[:, 0], b[:, 0]
    if len(a) < 2:
        return math.nan
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return math.nan
    da, db = a - a.mean(), b - b.mean()
    return float(np.clip(np.dot(da, db) / math.sqrt(np.dot(da, da) * np.dot(db, db)), -1, 1))


@numba.njit(cache=True)
def _dtw(a, b):  # pragma: no cover - compiled
    n, m = a.shape[0], b.shape[0]
    cost = np.full((n + 1, m + 1), np.inf)
    steps = np.zeros((n + 1, m + 1), dtype=np.int64)
    cost[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            local = 0.0
            for d in range(a.shape[1]):
                diff = a[i - 1, d] - b[j - 1, d]
                local += diff * diff
            local = math.sqrt(local)
            # predecessors in a fixed order (diagonal first): ties break the same way always
            best, best_steps = cost[i - 1, j - 1], steps[i - 1, j - 1]
            if cost[i - 1, j] < best:
                best, best_steps = cost[i - 1, j], steps[i - 1, j]
            if cost[i, j - 1] < best:
                best, best_steps = cost[i, j - 1], steps[i, j - 1]
            cost[i, j] = best + local
            steps[i, j] = best_steps + 1
    return cost[n, m], steps[n, m]


def dtw_cost(a: np.ndarray, b: np.ndarray) -> float:
    """Dynamic-time-warping cost between two tracks, per step of the warping path.

    Local cost: Euclidean distance between frames; steps (1, 0), (0, 1), (1, 1); the result is
    the minimum accumulated cost divided by the number of steps of that path, so it is in the
    tracks' own units (canonical units for lip tracks) and does not grow with the length.
    Theobald & Matthews (2012) found the DTW cost between synthesised and real lip tracks to
    follow perceived quality better than plain RMSE (DESIGN.md §8). Frames with NaN are dropped
    from each track first.

    Parameters
    ----------
    a : ndarray, shape (N,) or (N, d)
    b : ndarray, shape (M,) or (M, d)

    Returns
    -------
    float
        NaN when either track has no known frame.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a = a.reshape(len(a), -1)
    b = b.reshape(len(b), -1)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"tracks with {a.shape[1]} and {b.shape[1]} values per frame")
    a = np.ascontiguousarray(a[np.isfinite(a).all(axis=1)])
    b = np.ascontiguousarray(b[np.isfinite(b).all(axis=1)])
    if not len(a) or not len(b):
        return math.nan
    total, steps = _dtw(a, b)
    return float(total / steps)


def lmd(a: np.ndarray, b: np.ndarray, centred: bool = False) -> float:
    """Landmark distance: mean Euclidean distance between corresponding points.

    Parameters
    ----------
    a, b : ndarray, shape (F, P, 2)
        Per frame, P points (the mouth: landmarks 48–67 in canonical units).
    centred : bool
        Subtract from each track its own mean position of every point (over the known
        frames) first: what is left compares the movement, not where the mouth sits.

    Returns
    -------
    float
        Mean over the known frames and all points of ``|a - b|``; NaN without any frame.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 3 or a.shape[2] != 2:
        raise ValueError(f"landmark tracks must both be (F, P, 2), got {a.shape} and {b.shape}")
    known = np.isfinite(a).all(axis=(1, 2)) & np.isfinite(b).all(axis=(1, 2))
    if not known.any():
        return math.nan
    a, b = a[known], b[known]
    if centred:
        a = a - a.mean(axis=0)
        b = b - b.mean(axis=0)
    return float(np.linalg.norm(a - b, axis=2).mean())


def mouth_speeds(points: np.ndarray) -> np.ndarray:
    """Frame-to-frame speed of a landmark track: mean displacement of its points since the
    previous frame (``unitsel.face.tracker.landmark_speed``); shape (F,), NaN for frame 0 and next
    to
    lost frames."""
    return landmark_speed(np.asarray(points, dtype=np.float64))


def join_speed_ratio(speeds: np.ndarray, join_frames: Iterable[int],
                     reference_speeds: np.ndarray, percentile: float = 95.0) -> np.ndarray:
    """Mouth speed at each join over a high percentile of the recording's own speeds.

    Parameters
    ----------
    speeds : ndarray, shape (F,)
        The synthesis's mouth speeds (:func:`mouth_speeds`): ``speeds[k]`` is the movement from
        frame ``k - 1`` to frame ``k``.
    join_frames : iterable of int
        First frame after every join (``SynthesisResult.join_frames``); frames outside
        ``1 .. F - 1`` are skipped.
    reference_speeds : ndarray
        Speeds of the real recording (NaN ignored).
    percentile : float
        Of the reference speeds (DESIGN.md §8: the 95th).

    Returns
    -------
    ndarray, shape (J,)
        ``speeds[join] / percentile(reference)`` per usable join: 1 is as fast as the
        recording's fastest 5 % of frames; a visible jump is well above 1. Empty without
        joins; NaN where the speed is unknown.
    """
    speeds = np.asarray(speeds, dtype=np.float64)
    reference = np.asarray(reference_speeds, dtype=np.float64)
    reference = reference[np.isfinite(reference)]
    frames = np.array([int(j) for j in join_frames if 1 <= int(j) < len(speeds)], dtype=np.int64)
    if not frames.size:
        return np.zeros(0)
    if not reference.size:
        return np.full(len(frames), np.nan)
    scale = float(np.percentile(reference, percentile))
    if not scale > 0:
        return np.full(len(frames), np.nan)
    return speeds[frames] / scale


def psnr(a: np.ndarray, b: np.ndarray, peak: float = 255.0) -> float:
    """Peak signal-to-noise ratio of two images (or stacks) in dB; ``inf`` when identical."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"images of shapes {a.shape} and {b.shape}")
    mse = float(np.mean((a - b) ** 2)) if a.size else math.nan
    if not mse > 0:
        return math.inf if mse == 0 else math.nan
    return 10.0 * math.log10(peak * peak / mse)


def psnr_outside_mask(output: np.ndarray, background: np.ndarray, mask: np.ndarray,
                      peak: float = 255.0) -> float:
    """PSNR of ``output`` against ``background`` over the pixels outside ``mask`` (dB).

    DESIGN.md §8, seams: outside the mouth mask the output must equal the background.

    Parameters
    ----------
    output, background : ndarray, shape (..., H, W, C) or (..., H, W), uint8 or float
        One frame or a stack of frames.
    mask : ndarray, shape (..., H, W), bool
        True inside the mouth mask (where the patch has any weight).

    Returns
    -------
    float
        ``inf`` when every outside pixel is equal; NaN when no pixel is outside.
    """
    output = np.asarray(output, dtype=np.float64)
    background = np.asarray(background, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if output.shape != background.shape:
        raise ValueError(f"images of shapes {output.shape} and {background.shape}")
    if output.shape[:mask.ndim] != mask.shape:
        raise ValueError(f"mask of shape {mask.shape} does not cover images of {output.shape}")
    outside = ~mask
    if not outside.any():
        return math.nan
    return psnr(output[outside], background[outside], peak)


def pixels_per_unit(to_canonical: np.ndarray) -> np.ndarray:
    """Image pixels per canonical unit (the inter-ocular distance in pixels) of similarity
    transforms image → canonical, shape (..., 2, 3) → (...)."""
    m = np.asarray(to_canonical, dtype=np.float64)
    scale = np.sqrt(np.abs(m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / scale


SHARPNESS_PAD = 0.15
"""Each box of :func:`region_sharpness` is padded by this share of its width and height."""
SHARPNESS_STEP = 3
"""Every 3rd frame is measured (as the independent meter ``shared/meters/sharpness.py``)."""


def _box(points: np.ndarray, pad: float, shape: tuple[int, ...]) -> tuple[slice, slice]:
    x0, y0 = points.min(axis=0)
    x1, y1 = points.max(axis=0)
    w, h = x1 - x0, y1 - y0
    x0, x1 = int(max(0, x0 - pad * w)), int(min(shape[1], x1 + pad * w))
    y0, y1 = int(max(0, y0 - pad * h)), int(min(shape[0], y1 + pad * h))
    return slice(y0, y1), slice(x0, x1)


def region_sharpness(image: np.ndarray, landmarks: np.ndarray) -> float:
    """Laplacian variance inside the mouth box over that inside the eyes box of one frame.

    The boxes are the bounding boxes of landmarks 48–67 and 36–47 (image pixels), padded by
    :data:`SHARPNESS_PAD`; the Laplacian is OpenCV's 3x3 one of the grey image (float64). This
    is the definition of the independent meter ``shared/meters/sharpness.py``. NaN when the
    landmarks are unknown or a box is empty or flat.
    """
    import cv2

    points = np.asarray(landmarks, dtype=np.float64)
    if not np.isfinite(points[36:68]).all():
        return math.nan
    grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY).astype(np.float64)
    laplacian = cv2.Laplacian(grey, cv2.CV_64F)
    mouth = laplacian[_box(points[48:68], SHARPNESS_PAD, grey.shape)]
    eyes = laplacian[_box(points[36:48], SHARPNESS_PAD, grey.shape)]
    if not mouth.size or not eyes.size:
        return math.nan
    eyes_variance = float(eyes.var())
    return float(mouth.var()) / eyes_variance if eyes_variance > 0 else math.nan


def relative_sharpness(frames: Sequence[np.ndarray], landmarks: np.ndarray,
                       step: int = SHARPNESS_STEP) -> float:
    """Median over every ``step``-th frame of :func:`region_sharpness` (frames where the face
    is known): how sharp the mouth is relative to the eyes of the same frames. The ratio of
    an output's value to its recording's is the mouth sharpness the harness reports."""
    values = [region_sharpness(frame, points)
              for frame, points in list(zip(frames, landmarks, strict=False))[::step]]
    values = [v for v in values if np.isfinite(v)]
    return float(np.median(values)) if values else math.nan


def summary(values: Iterable[float]) -> dict[str, float]:
    """Mean, standard deviation (n - 1), median, min, max and count of the finite values."""
    x = np.array([v for v in values if v is not None], dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if not n:
        return {"mean": math.nan, "std": math.nan, "median": math.nan, "min": math.nan,
                "max": math.nan, "n": 0}
    return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if n > 1 else 0.0,
            "median": float(np.median(x)), "min": float(x.min()), "max": float(x.max()),
            "n": n}


__all__ = [
    "common_length",
    "dtw_cost",
    "join_speed_ratio",
    "lmd",
    "mouth_speeds",
    "pearson",
    "pixels_per_unit",
    "psnr",
    "psnr_outside_mask",
    "region_sharpness",
    "relative_sharpness",
    "rmse",
    "summary",
]
