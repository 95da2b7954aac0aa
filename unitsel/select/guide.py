"""The trajectory guide: per output frame, the lip height and width the target should show,
predicted from the corpus itself, and the cost TG of a candidate against it (DESIGN.md §4,
"Trajectory guide").

Model: a context regression over the corpus's own clips
    For target unit *i*, every candidate clip *j* of its lattice column (its own label, or the
    labels it backs off to) is weighted by how well its recorded context matches the target's,
    ``w_j = exp(-(VD(i, j) - min_j VD(i, j)) / tau)`` — VD is the seed's hardness-weighted
    visual distance over the ±2 context, so the same knowledge that ranks candidates decides
    which of them the guide listens to — times ``exp(-|log(d_j / d_i)| / sigma_d)`` with
    ``d_j`` the clip's and ``d_i`` the target's duration (:data:`DEFAULT_DURATION_SCALE`): a
    unit spoken as long as the target is articulated like it (a short vowel is not opened as
    far). The guide's track of unit *i* is the weighted mean of the candidates' tracks on a
    normalised time axis (:data:`GUIDE_BINS` points across the unit); output frame *t* of
    unit *i* reads it at the frame's phase in the unit. Averaging many clips of similar
    context gives a smooth prediction that no single clip's accidents (a recording's mouth
    offset, a half-blink of the lips) pull away — and that undershoots every peak, since the
    clips' extremes do not line up: the track's deviation from its own mean over the
    utterance is therefore scaled by :data:`DEFAULT_CONTRAST` (``H_g = mean + c (H_avg -
    mean)``, the same for W), so TG prefers the clip that opens, closes and rounds as far as
    a real one does over the clip that happens to be average. The guide is never exact: it
    decides between candidates that VD ranks alike, and the chosen clip still carries the
    detail. (The harness compares it with the WB-DVM fitted to the corpus, the other guide
    DESIGN.md names: ``python -m benchmarks``.)

Cost
    ``TG(i, j)`` = mean over the output frames *t* of target *i* of
    ``|H_j(w(t)) - H_g(t)| / (max H - min H) + |W_j(w(t)) - W_g(t)| / (max W - min W)`` with
    ``w`` the time-warp the renderer applies (:func:`unitsel.corpus.clips.nearest_source_frames`)
    and the ranges of SD; H is the inner-lip height and W the lip width, the measures SD joins on.
    A unit that holds no output frame centre has TG = 0 for every candidate (a soft unit
    shorter than a frame; a hard one only where its neighbours have no frame to give: units are
    mapped with the renderer's :func:`~unitsel.corpus.clips.visible_times`, at the output
    video's frame rate, the corpus's by default); a frame whose
    candidate or guide value is unknown (face lost) is left out of the mean (TG = 0 when none
    is left).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.corpus.clips import (
    ClipTimes,
    frame_centres,
    nearest_source_frames,
    units_of_frames,
    visible_times,
)
from unitsel.select.costs import ShapeRanges

GUIDE_BINS = 8
"""Points across a unit at which the candidates' tracks are averaged."""
DEFAULT_TAU = 0.1
"""Temperature of the context weights, in VD units: of 0.05, 0.1 and 0.3, the best planned
lip tracks in the 5-fold cross-validation that chose beta (``benchmarks/tune_guide.py``)."""
DEFAULT_CONTRAST = 1.25
"""Scale of the guide's deviation from its utterance mean (module docstring); 1 is the plain
weighted mean. 5-fold cross-validation on planned lip tracks (``benchmarks/tune_guide.py
--tuning-only``, README "Trajectory guide, 5-fold") puts 1.25 to 2 within noise of each other
(1.5 best in height); on a 10-recording corpus 1.5 let a rendered bilabial stop 0.03 short of
closing and a join come out faster than the recordings' 95th percentile (the guide averages
fewer clips there and undershoots less), so the default is the smallest contrast of that
range, which keeps both."""
DEFAULT_DURATION_SCALE = 0.25
"""sigma_d of the duration weight (module docstring), in natural-log units of the duration
ratio; ``None`` leaves durations out (the guide before issue #12's second round)."""


@dataclass(frozen=True)
class GuideTrack:
    """The guide's prediction for one utterance.

    Attributes
    ----------
    height, width : ndarray, shape (F,)
        Predicted inner-lip height and lip width per output frame (canonical units).
    units : ndarray, shape (F,), int64
        The target unit each output frame belongs to.
    times : ndarray, shape (F,)
        The instant each output frame shows (s).
    starts, ends : ndarray, shape (N,)
        The target units' times the frames were mapped with: the picture's
        (:func:`~unitsel.corpus.clips.visible_times`), as the renderer maps them.
    """

    height: np.ndarray
    width: np.ndarray
    units: np.ndarray
    times: np.ndarray
    starts: np.ndarray
    ends: np.ndarray


def clip_tracks(corpus, bins: int = GUIDE_BINS) -> np.ndarray:
    """(n_units, bins, 2): every clip's inner-lip height and width at ``bins`` evenly spaced
    phases of the clip (NaN where the face was lost)."""
    units = corpus.units
    lips = corpus.lips
    phase = (np.arange(bins) + 0.5) / bins
    n = np.maximum(units["n_frames"].astype(np.int64), 1)
    rows = units["row"].astype(np.int64)[:, None] + np.minimum(
        np.floor(phase[None, :] * n[:, None]).astype(np.int64), n[:, None] - 1)
    return np.stack([lips[rows, 1], lips[rows, 2]], axis=-1).astype(np.float64)


class TrajectoryGuide:
    """Predicts an utterance's lip track from the corpus and scores candidates against it
    (module docstring).

    Parameters
    ----------
    corpus : unitsel.corpus.Corpus
    tau : float
        Temperature of the context weights (> 0).
    contrast : float
        Scale of the track's deviation from its utterance mean (> 0; 1 is the plain mean).
    duration_scale : float or None
        sigma_d of the duration weight (> 0), or None for no duration weight.
    bins : int
        Points across a unit.
    """

    def __init__(self, corpus, *, tau: float = DEFAULT_TAU, contrast: float = DEFAULT_CONTRAST,
                 duration_scale: float | None = DEFAULT_DURATION_SCALE, bins: int = GUIDE_BINS):
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau!r}")
        if not contrast > 0:
            raise ValueError(f"contrast must be positive, got {contrast!r}")
        if duration_scale is not None and not duration_scale > 0:
            raise ValueError(f"duration_scale must be positive or None, got {duration_scale!r}")
        self.corpus = corpus
        self.tau = float(tau)
        self.contrast = float(contrast)
        self.duration_scale = None if duration_scale is None else float(duration_scale)
        self.durations = np.asarray(corpus.units["duration"], dtype=np.float64)
        self.bins = int(bins)
        self.tracks = clip_tracks(corpus, self.bins)
        self.ranges = ShapeRanges.from_corpus(corpus)
        self._phases = (np.arange(self.bins) + 0.5) / self.bins

    def predict(self, starts: np.ndarray, ends: np.ndarray, candidates: Sequence[np.ndarray],
                visual: Sequence[np.ndarray], n_frames: int, fps: float,
                hard: np.ndarray | None = None) -> GuideTrack:
        """The guide for target units ``[starts, ends)`` whose lattice columns hold the corpus
        clips ``candidates[i]`` with visual distances ``visual[i]``; ``hard`` units (hardness
        at least :data:`~unitsel.select.hardness.HARD_UNIT`) shorter than a frame get one as
        the renderer gives it (:func:`~unitsel.corpus.clips.visible_times`)."""
        starts = np.asarray(starts, dtype=np.float64)
        ends = np.asarray(ends, dtype=np.float64)
        if hard is not None:
            starts, ends = visible_times(starts, ends, fps, hard)
        times = frame_centres(n_frames, fps)
        units = units_of_frames(times, starts)
        span = np.maximum(ends - starts, 1e-9)
        phase = np.clip((times - starts[units]) / span[units], 0.0, 1.0)
        height = np.full(n_frames, np.nan)
        width = np.full(n_frames, np.nan)
        for i, (ids, vd) in enumerate(zip(candidates, visual, strict=True)):
            frames = np.flatnonzero(units == i)
            if not frames.size:
                continue
            ids = np.asarray(ids, dtype=np.int64)
            vd = np.asarray(vd, dtype=np.float64)
            log_weight = -(vd - vd.min()) / self.tau
            if self.duration_scale is not None:
                ratio = np.maximum(self.durations[ids], 1e-3) / max(span[i], 1e-3)
                log_weight = log_weight - np.abs(np.log(ratio)) / self.duration_scale
            weight = np.exp(log_weight - log_weight.max())
            track = self.tracks[ids]  # (K, bins, 2)
            known = np.isfinite(track)
            total = np.einsum("k,kbc->bc", weight, np.where(known, track, 0.0))
            mass = np.einsum("k,kbc->bc", weight, known.astype(np.float64))
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = total / mass  # NaN where no candidate saw the face
            height[frames] = _interp(phase[frames], self._phases, mean[:, 0])
            width[frames] = _interp(phase[frames], self._phases, mean[:, 1])
        if self.contrast != 1.0:
            height = _stretched(height, self.contrast)
            width = _stretched(width, self.contrast)
        return GuideTrack(height, width, units, times, starts, ends)

    def distances(self, guide: GuideTrack, unit: int, ids: np.ndarray) -> np.ndarray:
        """TG of the clips ``ids`` for target unit ``unit``, shape (K,)."""
        ids = np.asarray(ids, dtype=np.int64)
        start, end = float(guide.starts[unit]), float(guide.ends[unit])
        frames = np.flatnonzero(guide.units == unit)
        if not frames.size or not ids.size:
            return np.zeros(ids.size)
        clips = ClipTimes.from_corpus(self.corpus, ids)
        k, f = ids.size, frames.size
        which = np.repeat(np.arange(k), f)
        times = np.tile(guide.times[frames], k)
        within = nearest_source_frames(times, np.full(k, start), np.full(k, end), clips, which)
        rows = clips.rows[which] + within
        lips = self.corpus.lips
        height = np.abs(lips[rows, 1] - np.tile(guide.height[frames], k))
        width = np.abs(lips[rows, 2] - np.tile(guide.width[frames], k))
        cost = (height * self.ranges.inverse_height_span
                + width * self.ranges.inverse_width_span)
        cost = cost.reshape(k, f)
        known = np.isfinite(cost)
        count = known.sum(axis=1)
        total = np.where(known, cost, 0.0).sum(axis=1)
        return np.where(count > 0, total / np.maximum(count, 1), 0.0)


def _stretched(track: np.ndarray, contrast: float) -> np.ndarray:
    """``mean + contrast * (track - mean)`` over the known frames (NaN stays NaN)."""
    known = np.isfinite(track)
    if not known.any():
        return track
    mean = float(track[known].mean())
    return mean + contrast * (track - mean)


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp`` over the known points of ``fp`` (NaN when none is known)."""
    known = np.isfinite(fp)
    if not known.any():
        return np.full(x.shape, np.nan)
    return np.interp(x, xp[known], fp[known])


__all__ = ["DEFAULT_CONTRAST", "DEFAULT_DURATION_SCALE", "DEFAULT_TAU", "GUIDE_BINS", "GuideTrack",
           "TrajectoryGuide", "clip_tracks"]
