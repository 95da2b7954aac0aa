"""The quality suite's measurements: a recording and a rendered synthesis measured by the corpus
builder's tracker and compared (DESIGN.md §8).

The real recording is measured by the corpus builder's own tracker
(:func:`corpus_tools.measure.measure_recording`: dlib landmarks, zero-phase smoothing, pose
normalisation). A synthesis is measured twice:

- **planned**: the mouth track the selection and time-warp put on screen
  (``SynthesisResult.cues``: the corpus's measured landmarks of the chosen frames, blended
  at joins) — what the selection controls (:func:`compare_tracks`);
- **rendered**: the frames are rendered, encoded as the user gets them (H.264,
  :func:`unitsel.media.encode.encode_video`), and the *same tracker* is run on the mp4 — mouth
  landmarks re-detected on the output, which checks the rendering too
  (:func:`render_and_measure`).

Metrics (:mod:`benchmarks.metrics`), per sentence
    inner-lip height and lip width RMSE and Pearson r per frame; DTW cost of the (height,
    width) track; mouth LMD (landmarks 48–67, canonical units, and in pixels of the recording's
    inter-ocular distance), and *centred* LMD (each track's mean mouth position removed: the
    movement without where the mouth sits, which varies between GRID recordings); at every
    join the mouth speed over the recording's 95th percentile speed (mean ratio, and the share
    of joins above 1); PSNR of the output against its
    background outside the composite mask (mean over frames, after encoding), the share of
    outside pixels that differ before encoding (must be 0), the share of output frames in
    which the tracker finds the face, and the *mouth sharpness*: the Laplacian variance in the
    mouth box over that in the eyes box of the same frames (median over frames,
    :func:`benchmarks.metrics.relative_sharpness`, the definition of the independent meter
    ``shared/meters/sharpness.py``), of the decoded mp4 over that of the recording (1 = the
    mouth is as sharp, relative to its own eyes, as in the recording); *r vs planned*: the
    rendered height and width tracks against the planned ones (what rendering keeps of what
    was selected; the tracker floor bounds it).

The **tracker floor** (:func:`tracker_floor`): the recording itself encoded by the renderer's
encoder and measured again, compared with its first measurement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks import metrics

MOUTH = slice(48, 68)


@dataclass
class Reference:
    """A recording measured by the corpus builder's tracker.

    Attributes
    ----------
    lips : ndarray, shape (F, 3)
        Outer height, inner height, width (canonical units; NaN where the face is lost).
    mouth : ndarray, shape (F, 20, 2)
        Canonical mouth landmarks 48–67.
    speeds : ndarray, shape (F,)
        Frame-to-frame mouth speed (:func:`benchmarks.metrics.mouth_speeds`).
    pixels_per_unit : float
        Median inter-ocular distance in pixels (converts canonical units to pixels).
    image_landmarks : ndarray, shape (F, 68, 2)
        Landmarks in image pixels (to crop contact sheets).
    lost : ndarray, shape (F,), bool
    sharpness : float or None
        Mouth over eyes Laplacian variance of the recording (:func:`reference_sharpness`
        fills it on first use).
    """

    path: Path
    fps: float
    lips: np.ndarray
    mouth: np.ndarray
    speeds: np.ndarray
    pixels_per_unit: float
    image_landmarks: np.ndarray
    lost: np.ndarray
    sharpness: float | None = None

    @property
    def n_frames(self) -> int:
        return len(self.lips)


def measure_reference(path: Path) -> Reference:
    """Measure a video with :func:`corpus_tools.measure.measure_recording`."""
    from corpus_tools.measure import measure_recording

    track = measure_recording(path)
    mouth = np.asarray(track.canonical, dtype=np.float64)[:, MOUTH]
    ppu = metrics.pixels_per_unit(track.to_canonical)
    ppu = ppu[np.isfinite(ppu)]
    return Reference(path=Path(path), fps=float(track.fps),
                     lips=np.asarray(track.lips, dtype=np.float64), mouth=mouth,
                     speeds=metrics.mouth_speeds(mouth),
                     pixels_per_unit=float(np.median(ppu)) if ppu.size else math.nan,
                     image_landmarks=np.asarray(track.landmarks, dtype=np.float64),
                     lost=np.asarray(track.lost, dtype=bool))


def compare_tracks(lips: np.ndarray, mouth: np.ndarray | None, reference: Reference,
                   join_frames: Sequence[int] = ()) -> dict[str, float]:
    """The per-frame lip and landmark metrics of a track against the recording's.

    Parameters
    ----------
    lips : ndarray, shape (F, 3)
        Outer height, inner height, width per output frame.
    mouth : ndarray, shape (F, 20, 2), optional
        Canonical mouth landmarks (None for a parametric track).
    join_frames : sequence of int
        First frame after every join (for the join-speed metrics).
    """
    lips, ref_lips = metrics.common_length(np.asarray(lips, dtype=np.float64), reference.lips)
    height, width = lips[:, 1], lips[:, 2]
    out = {
        "height_rmse": metrics.rmse(height, ref_lips[:, 1]),
        "width_rmse": metrics.rmse(width, ref_lips[:, 2]),
        "height_r": metrics.pearson(height, ref_lips[:, 1]),
        "width_r": metrics.pearson(width, ref_lips[:, 2]),
        "dtw": metrics.dtw_cost(lips[:, 1:3], ref_lips[:, 1:3]),
    }
    if mouth is not None:
        mouth, ref_mouth = metrics.common_length(np.asarray(mouth, dtype=np.float64),
                                                 reference.mouth)
        out["lmd"] = metrics.lmd(mouth, ref_mouth)
        out["lmd_px"] = out["lmd"] * reference.pixels_per_unit
        out["lmd_centred"] = metrics.lmd(mouth, ref_mouth, centred=True)
        ratios = metrics.join_speed_ratio(metrics.mouth_speeds(mouth), join_frames,
                                          reference.speeds)
        ratios = ratios[np.isfinite(ratios)]
        out["join_speed"] = float(ratios.mean()) if ratios.size else math.nan
        out["joins_fast"] = float((ratios > 1.0).mean()) if ratios.size else math.nan
    return out


def reference_sharpness(reference: Reference) -> float:
    """The recording's mouth-over-eyes sharpness (module docstring), computed once."""
    if reference.sharpness is None:
        reference.sharpness = metrics.relative_sharpness(decode(reference.path),
                                                         reference.image_landmarks)
    return reference.sharpness


def mouth_sharpness(frames: Sequence[np.ndarray], landmarks: np.ndarray,
                    reference: Reference) -> float:
    """Mouth sharpness of ``frames`` (with their image ``landmarks``) relative to the
    recording's (module docstring)."""
    return metrics.relative_sharpness(frames, landmarks) / reference_sharpness(reference)


def source_sharpness(result, frames: Sequence[np.ndarray], landmarks: np.ndarray,
                     step: int = metrics.SHARPNESS_STEP) -> float:
    """Mouth sharpness of a unit-selection output against the corpus frames it shows: for
    every ``step``-th output frame, :func:`benchmarks.metrics.region_sharpness` of the output
    (its re-detected ``landmarks``) over that of the source frame with the heaviest weight
    (decoded from its recording, with the builder's landmarks); the median of the ratios.

    The same mouth content on both sides of each ratio, so an open mouth (teeth, dark inner
    mouth: a large Laplacian variance) against a closed one does not count as sharpness:
    this is what rendering keeps of the recordings' detail (1 = all of it). NaN for a result
    without a corpus time-warp (the DVM).
    """
    from unitsel.media.video import VideoFrames

    warp = getattr(result, "warp", None)
    renderer = getattr(result, "renderer", None)
    corpus = getattr(renderer, "corpus", None)
    if warp is None or corpus is None:
        return math.nan
    table = corpus.frame_table
    image_landmarks = corpus.image_landmarks
    videos: dict[int, VideoFrames] = {}
    ratios = []
    try:
        for k in range(0, min(len(frames), len(warp.rows)), step):
            rows, weights = warp.rows[k], warp.weights[k]
            if not (rows >= 0).any():
                continue
            row = int(rows[np.argmax(np.where(rows >= 0, weights, -np.inf))])
            recording = corpus.recordings_by_id[int(table["recording"][row])]
            if recording.id not in videos:
                videos[recording.id] = VideoFrames(recording.path, n_frames=recording.n_frames)
            source = videos[recording.id].frame(int(table["frame_index"][row]))
            ratio = (metrics.region_sharpness(frames[k], landmarks[k])
                     / metrics.region_sharpness(source, image_landmarks[row]))
            if math.isfinite(ratio):
                ratios.append(ratio)
    finally:
        for video in videos.values():
            video.close()
    return float(np.median(ratios)) if ratios else math.nan


def decode(path: Path) -> list[np.ndarray]:
    """Every RGB frame of a video (:func:`unitsel.media.video.iter_frames`)."""
    from unitsel.media.video import iter_frames

    return [rgb for _, rgb in iter_frames(path)]


def tracker_floor(reference: Reference, work: Path) -> dict[str, float]:
    """The recording encoded by :func:`unitsel.media.encode.encode_video` and measured again,
    against its first measurement (module docstring); PSNR over the whole frame."""
    from unitsel.media.encode import encode_video

    frames = decode(reference.path)
    out = work / "floor.mp4"
    encode_video(iter(frames), out, reference.fps)
    again = measure_reference(out)
    result = compare_tracks(again.lips, again.mouth, reference)
    decoded = decode(out)
    values = [metrics.psnr(a, b) for a, b in zip(decoded, frames, strict=False)]
    result["psnr_outside"] = float(np.mean(values)) if values else math.nan
    result["face_found"] = float(1.0 - again.lost.mean())
    result["mouth_sharpness"] = mouth_sharpness(decoded, again.image_landmarks, reference)
    out.unlink(missing_ok=True)
    del result["join_speed"], result["joins_fast"]  # the recording has no joins
    return result


# --- rendering a given selection -------------------------------------------------------------


@dataclass
class Rendered:
    """A synthesis rendered, encoded, decoded and measured again."""

    metrics: dict[str, float]
    frames: list[np.ndarray] | None = None
    lips: np.ndarray | None = None
    image_landmarks: np.ndarray | None = None


def render_and_measure(result, reference: Reference, work: Path, keep: bool = False
                       ) -> Rendered:
    """Render ``result``, encode it, re-detect the face on the mp4 and compare (module
    docstring: the rendered metrics)."""
    from unitsel.media.encode import encode_video

    layers = list(result.layers())
    backgrounds = list(result.background_frames())
    changed = outside = 0
    masks = []
    for layer, background in zip(layers, backgrounds, strict=True):
        mask = layer.alpha_full() > 0
        masks.append(mask)
        differs = (layer.image != background).any(axis=2)
        changed += int(np.count_nonzero(differs & ~mask))
        outside += int(np.count_nonzero(~mask))
    path = work / "rendered.mp4"
    encode_video((layer.image for layer in layers), path, result.fps)
    del layers
    decoded = decode(path)
    psnrs = [metrics.psnr_outside_mask(frame, background, mask)
             for frame, background, mask in zip(decoded, backgrounds, masks, strict=False)]
    measured = measure_reference(path)
    path.unlink(missing_ok=True)
    out = compare_tracks(measured.lips, measured.mouth, reference, result.join_frames)
    out["psnr_outside"] = float(np.mean(psnrs)) if psnrs else math.nan
    out["outside_changed"] = changed / outside if outside else math.nan
    out["face_found"] = float(1.0 - measured.lost.mean())
    rendered, planned = metrics.common_length(np.asarray(measured.lips, dtype=np.float64),
                                              np.asarray(result.cues.lips, dtype=np.float64))
    out["planned_height_r"] = metrics.pearson(rendered[:, 1], planned[:, 1])
    out["planned_width_r"] = metrics.pearson(rendered[:, 2], planned[:, 2])
    out["mouth_sharpness"] = mouth_sharpness(decoded, measured.image_landmarks, reference)
    out["source_sharpness"] = source_sharpness(result, decoded, measured.image_landmarks)
    if not keep:
        return Rendered(out)
    return Rendered(out, decoded, measured.lips, measured.image_landmarks)


def truth_reference(lips: np.ndarray, like: Reference) -> Reference:
    """The exact lip track ``lips`` (F, 3) as a :class:`Reference` like ``like`` (no landmarks:
    lip metrics only)."""
    n = len(lips)
    return Reference(path=like.path, fps=like.fps, lips=lips, mouth=np.full((n, 20, 2), np.nan),
                     speeds=np.full(n, np.nan), pixels_per_unit=like.pixels_per_unit,
                     image_landmarks=np.full((n, 68, 2), np.nan), lost=np.zeros(n, bool))


__all__ = [
    "MOUTH",
    "Reference",
    "Rendered",
    "compare_tracks",
    "decode",
    "measure_reference",
    "mouth_sharpness",
    "reference_sharpness",
    "render_and_measure",
    "source_sharpness",
    "tracker_floor",
    "truth_reference",
]
