"""The trajectory guide: per output frame, the lip height and width the target should show,
predicted from the corpus itself, and the cost TG of a candidate against it (DESIGN.md §4,
"Trajectory guide").

Model: a context regression over the corpus's own clips
    For target unit *i*, every candidate clip *j* of its lattice column (its own label, or the
    labels it backs off to) is weighted by how well its recorded context matches the target's,
    ``w_j = exp(-(VD(i, j) - min_j VD(i, j)) / tau)`` — VD is the seed's hardness-weighted
    visual distance over the ±2 context, so the same knowledge that ranks candidates decides
    which of them the guide listens to. The guide's track of unit *i* is the weighted mean of
    the candidates' tracks on a normalised time axis (:data:`GUIDE_BINS` points across the
    unit); output frame *t* of unit *i* reads it at the frame's phase in the unit. Averaging
    many clips of similar context gives a smooth prediction that no single clip's accidents
    (a recording's mouth offset, a half-blink of the lips) pull away. The guide is never exact:
    it decides between candidates that VD ranks alike, and the chosen clip still carries the
    detail. (The harness compares it with the WB-DVM fitted to the corpus, the other guide
    DESIGN.md names: ``python -m benchmarks``.)

Cost
    ``TG(i, j)`` = mean over the output frames *t* of target *i* of
    ``|H_j(w(t)) - H_g(t)| / (max H - min H) + |W_j(w(t)) - W_g(t)| / (max W - min W)`` with
    ``w`` the time-warp the renderer applies (:func:`unitsel.corpus.clips.nearest_source_frames`)
    and the ranges of SD; H is the inner-lip height and W the lip width, the measures SD joins on.
    A unit that holds no output frame centre has TG = 0 for every candidate; a frame whose
    candidate or guide value is unknown (face lost) is left out of the mean (TG = 0 when none
    is left).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.corpus.clips import ClipTimes, frame_centres, nearest_source_frames, units_of_frames
from unitsel.select.costs import ShapeRanges

GUIDE_BINS = 8
"""Points across a unit at which the candidates' tracks are averaged."""
DEFAULT_TAU = 0.1
"""Temperature of the context weights, in VD units: of 0.05, 0.1 and 0.3, the best planned
lip tracks in the 5-fold cross-validation that chose beta (``benchmarks/tune_guide.py``)."""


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
    """

    height: np.ndarray
    width: np.ndarray
    units: np.ndarray
    times: np.ndarray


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
    bins : int
        Points across a unit.
    """

    def __init__(self, corpus, *, tau: float = DEFAULT_TAU, bins: int = GUIDE_BINS):
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau!r}")
        self.corpus = corpus
        self.tau = float(tau)
        self.bins = int(bins)
        self.tracks = clip_tracks(corpus, self.bins)
        self.ranges = ShapeRanges.from_corpus(corpus)
        self._phases = (np.arange(self.bins) + 0.5) / self.bins

    def predict(self, starts: np.ndarray, ends: np.ndarray, candidates: Sequence[np.ndarray],
                visual: Sequence[np.ndarray], n_frames: int, fps: float) -> GuideTrack:
        """The guide for target units ``[starts, ends)`` whose lattice columns hold the corpus
        clips ``candidates[i]`` with visual distances ``visual[i]``."""
        starts = np.asarray(starts, dtype=np.float64)
        ends = np.asarray(ends, dtype=np.float64)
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
            vd = np.asarray(vd, dtype=np.float64)
            weight = np.exp(-(vd - vd.min()) / self.tau)
            track = self.tracks[np.asarray(ids, dtype=np.int64)]  # (K, bins, 2)
            known = np.isfinite(track)
            total = np.einsum("k,kbc->bc", weight, np.where(known, track, 0.0))
            mass = np.einsum("k,kbc->bc", weight, known.astype(np.float64))
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = total / mass  # NaN where no candidate saw the face
            height[frames] = _interp(phase[frames], self._phases, mean[:, 0])
            width[frames] = _interp(phase[frames], self._phases, mean[:, 1])
        return GuideTrack(height, width, units, times)

    def distances(self, guide: GuideTrack, unit: int, start: float, end: float,
                  ids: np.ndarray) -> np.ndarray:
        """TG of the clips ``ids`` for target unit ``unit`` (``[start, end)``), shape (K,)."""
        ids = np.asarray(ids, dtype=np.int64)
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


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp`` over the known points of ``fp`` (NaN when none is known)."""
    known = np.isfinite(fp)
    if not known.any():
        return np.full(x.shape, np.nan)
    return np.interp(x, xp[known], fp[known])


__all__ = ["DEFAULT_TAU", "GUIDE_BINS", "GuideTrack", "TrajectoryGuide", "clip_tracks"]
