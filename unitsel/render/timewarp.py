"""Time-warp: which corpus frames make each output frame (DESIGN.md §5.1, §5.2).

Output frames
    An utterance ending at ``T`` seconds becomes ``n = max(1, round(T * fps))`` frames; frame
    ``k`` shows the instant ``(k + 0.5) / fps``, the centre of its display interval (the
    corpus builder's frame-centre rule, so at the corpus frame rate a clip plays back exactly
    the frames it was cut from when its target lasts as long as it did).

Time-warp (nearest frame)
    Frame ``k`` falls in the target unit ``i`` whose interval ``[start, end)`` holds its centre
    ``t`` (before the first unit: the first; in a gap between units, or after the last: the one
    before). The target interval is mapped linearly onto the clip's own aligned interval
    ``[start', end')`` in its recording, ``s = start' + (t - start) / (end - start) (end' -
    start')``, and the clip frame whose centre is nearest to ``s`` is shown (clamped to the
    clip). With the clip's own times as targets this plays the recording frame by frame.
    Nearest, not a linear blend of two frames: a blend of two different mouth images is a
    double exposure (two sets of lips, teeth half there), whereas repeating or skipping a frame
    is invisible at the corpus frame rate, which is the default output rate.

Runs and the join morph weights
    A *run* is a maximal stretch of target units whose clips follow each other in one
    recording (:class:`unitsel.select.selection.Run`): within a run the frames play as recorded and
    nothing is morphed. At a join — the start ``b`` (in frames, ``start * fps``) of every run
    but the first — the renderer cross-fades from the previous run to the next over
    ``2 * morph_frames`` frames, ``morph_frames`` on each side: frame ``k`` gives the new run
    the weight ``ramp(k + 0.5 - b)`` with ``ramp(x) = clip((x + m) / (2 m), 0, 1)`` (a step at
    ``x = 0`` when ``m = 0``). Run ``R`` thus weighs ``ramp(k + 0.5 - b_R) - ramp(k + 0.5 -
    b_{R+1})``: the weights of a frame sum to one, and a run shorter than the window simply
    never reaches full weight. Outside its own frames a run holds its first or last frame (the
    morph moves the mouth from one clip's shape to the other's, DESIGN.md §5.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_LAYERS = 4
"""At most this many runs are blended in one frame (more only with runs shorter than a frame
inside a morph window; the lightest are dropped and the rest renormalised)."""


def output_frame_count(duration: float, fps: float) -> int:
    """Frames of a video ``duration`` seconds long at ``fps`` (at least one)."""
    if not (fps > 0 and np.isfinite(fps)):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    return max(1, int(np.floor(float(duration) * float(fps) + 0.5)))


def frame_centres(n_frames: int, fps: float) -> np.ndarray:
    """The instant output frame ``k`` shows: ``(k + 0.5) / fps`` seconds."""
    return (np.arange(n_frames, dtype=np.float64) + 0.5) / float(fps)


def units_of_frames(times: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Index of the target unit each time falls in (module docstring), shape like ``times``."""
    index = np.searchsorted(np.asarray(starts, dtype=np.float64), times, side="right") - 1
    return np.clip(index, 0, len(starts) - 1)


def nearest_source_frames(times: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                          clips: ClipTimes, units: np.ndarray) -> np.ndarray:
    """Frame of unit ``units[j]``'s clip that time ``times[j]`` maps to (module docstring).

    Parameters
    ----------
    times : ndarray, shape (F,)
        Output frame centres (s).
    starts, ends : ndarray, shape (N,)
        Target unit intervals (s).
    clips : ClipTimes
        The chosen clips' frames and aligned times.
    units : ndarray, shape (F,)
        The unit each time is mapped into (times outside it hold its first or last frame).

    Returns
    -------
    ndarray, shape (F,), int64 — frame index within the clip, ``0 .. lengths[unit] - 1``.
    """
    start = np.asarray(starts, dtype=np.float64)[units]
    span = np.asarray(ends, dtype=np.float64)[units] - start
    with np.errstate(invalid="ignore", divide="ignore"):
        relative = np.where(span > 0, (times - start) / span, 0.0)
    relative = np.clip(relative, 0.0, 1.0)
    clip_start = clips.starts[units]
    source = clip_start + relative * (clips.ends[units] - clip_start)
    position = (source - clips.first_centres[units]) * clips.fps[units]
    n = clips.lengths[units]
    return np.clip(np.floor(position + 0.5).astype(np.int64), 0, n - 1)


@dataclass(frozen=True)
class ClipTimes:
    """The chosen clip of every target unit: where its frames are and when it was spoken.

    Attributes
    ----------
    rows : ndarray, shape (N,), int64
        Corpus frame row of each clip's first frame.
    lengths : ndarray, shape (N,), int64
        Frames of each clip (>= 1).
    starts, ends : ndarray, shape (N,)
        The clip's aligned interval in its recording (s).
    first_centres : ndarray, shape (N,)
        Centre time of the clip's first frame in its recording (frame time + half a frame).
    fps : ndarray, shape (N,)
        Its recording's frame rate.
    """

    rows: np.ndarray
    lengths: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    first_centres: np.ndarray
    fps: np.ndarray

    @classmethod
    def of(cls, rows, lengths, starts, ends, first_centres, fps) -> ClipTimes:
        n = len(np.atleast_1d(rows))
        return cls(np.asarray(rows, dtype=np.int64).reshape(n),
                   np.maximum(np.asarray(lengths, dtype=np.int64).reshape(n), 1),
                   np.asarray(starts, dtype=np.float64).reshape(n),
                   np.asarray(ends, dtype=np.float64).reshape(n),
                   np.asarray(first_centres, dtype=np.float64).reshape(n),
                   np.broadcast_to(np.asarray(fps, dtype=np.float64), (n,)).copy())

    @classmethod
    def from_corpus(cls, corpus, clip_ids: np.ndarray) -> ClipTimes:
        """The clips ``clip_ids`` of a :class:`unitsel.corpus.Corpus`."""
        clip_ids = np.asarray(clip_ids, dtype=np.int64)
        units = corpus.units[clip_ids]
        fps = np.array([corpus.recordings_by_id[int(r)].fps for r in units["recording"]])
        first_times = corpus.frame_table["time"][units["row"]]
        return cls.of(units["row"], units["n_frames"], units["start"], units["end"],
                      first_times + 0.5 / fps, fps)


def join_ramp(x: np.ndarray, morph_frames: float) -> np.ndarray:
    """Weight of the run that starts at ``x = 0`` (frames; module docstring)."""
    x = np.asarray(x, dtype=np.float64)
    if morph_frames <= 0:
        return (x >= 0).astype(np.float64)
    return np.clip((x + morph_frames) / (2.0 * morph_frames), 0.0, 1.0)


@dataclass(frozen=True)
class TimeWarp:
    """Which corpus frames make each output frame, and with what weight.

    Attributes
    ----------
    fps : float
    rows : ndarray, shape (F, K), int64
        Corpus frame rows blended into each output frame, heaviest first; -1 pads.
    weights : ndarray, shape (F, K), float64
        Their weights (sum 1 per frame, 0 where ``rows`` is -1).
    runs : ndarray, shape (F, K), int64
        The run each row comes from (-1 pads).
    units : ndarray, shape (F,), int64
        The target unit each frame falls in.
    join_frames : ndarray, int64
        First output frame of every run but the first (where the joins are).
    """

    fps: float
    rows: np.ndarray
    weights: np.ndarray
    runs: np.ndarray
    units: np.ndarray
    join_frames: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.rows.shape[0])

    @property
    def morphed(self) -> np.ndarray:
        """(F,) bool: frames that blend more than one run."""
        return (self.rows[:, 1:] >= 0).any(axis=1) if self.rows.shape[1] > 1 else np.zeros(
            self.n_frames, dtype=bool)


def time_warp(
    starts: np.ndarray,
    ends: np.ndarray,
    clips: ClipTimes,
    run_of_unit: np.ndarray,
    n_frames: int,
    fps: float,
    morph_frames: float = 2,
) -> TimeWarp:
    """Map every output frame to corpus frames (module docstring).

    Parameters
    ----------
    starts, ends : ndarray, shape (N,)
        Target unit times (s), sorted.
    clips : ClipTimes
        Each unit's chosen clip (:meth:`ClipTimes.from_corpus`).
    run_of_unit : ndarray, shape (N,)
        Run id of each unit (0, 0, 1, 1, 1, 2, ...: non-decreasing, consecutive units of one run
        share it).
    n_frames : int
        Output frames (:func:`output_frame_count`).
    fps : float
        Output frame rate.
    morph_frames : float
        Frames on each side of a join over which the runs cross-fade (0: hard cuts).

    Returns
    -------
    TimeWarp
    """
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    run_of_unit = np.asarray(run_of_unit, dtype=np.int64)
    if not len(starts):
        raise ValueError("time_warp needs at least one target unit")
    if morph_frames < 0:
        raise ValueError(f"morph_frames must be >= 0, got {morph_frames}")
    times = frame_centres(n_frames, fps)
    centres = times * fps  # frame centres in frames: k + 0.5
    run_starts = np.flatnonzero(np.r_[True, run_of_unit[1:] != run_of_unit[:-1]])
    run_stops = np.r_[run_starts[1:], len(starts)]
    boundaries = starts[run_starts] * fps  # b_R in frames
    own_unit = units_of_frames(times, starts)

    rows = np.full((n_frames, MAX_LAYERS), -1, dtype=np.int64)
    weights = np.zeros((n_frames, MAX_LAYERS))
    runs = np.full((n_frames, MAX_LAYERS), -1, dtype=np.int64)
    filled = np.zeros(n_frames, dtype=np.int64)
    margin = morph_frames if morph_frames > 0 else 0.0
    n_runs = len(run_starts)
    for r in range(n_runs):
        lo = -np.inf if r == 0 else boundaries[r] - margin
        hi = np.inf if r == n_runs - 1 else boundaries[r + 1] + margin
        # frames whose centre lies in (lo, hi): the only ones where run r can weigh anything
        first = 0 if r == 0 else max(0, int(np.floor(lo - 0.5)))
        last = n_frames if r == n_runs - 1 else min(n_frames, int(np.ceil(hi - 0.5)) + 1)
        if first >= last:
            continue
        k = np.arange(first, last)
        rise = np.ones(len(k)) if r == 0 else join_ramp(centres[k] - boundaries[r], margin)
        fall = (np.zeros(len(k)) if r == n_runs - 1
                else join_ramp(centres[k] - boundaries[r + 1], margin))
        w = rise - fall
        keep = w > 1e-9
        if not keep.any():
            continue
        k, w = k[keep], w[keep]
        unit = np.clip(own_unit[k], run_starts[r], run_stops[r] - 1)
        frame = nearest_source_frames(times[k], starts, ends, clips, unit)
        source = clips.rows[unit] + frame
        for kk, ww, ss in zip(k, w, source, strict=True):
            slot = filled[kk]
            if slot < MAX_LAYERS:
                rows[kk, slot], weights[kk, slot], runs[kk, slot] = ss, ww, r
                filled[kk] += 1
            else:  # replace the lightest layer if this one is heavier
                lightest = int(np.argmin(weights[kk]))
                if ww > weights[kk, lightest]:
                    rows[kk, lightest], weights[kk, lightest], runs[kk, lightest] = ss, ww, r
    # heaviest first, weights renormalised (they sum to one unless layers were dropped)
    order = np.argsort(-weights, axis=1, kind="stable")
    rows = np.take_along_axis(rows, order, axis=1)
    weights = np.take_along_axis(weights, order, axis=1)
    runs = np.take_along_axis(runs, order, axis=1)
    total = weights.sum(axis=1, keepdims=True)
    weights = np.where(total > 0, weights / np.where(total > 0, total, 1.0), 0.0)
    used = max(1, int((rows >= 0).sum(axis=1).max()))
    joins = np.searchsorted(centres, boundaries[1:], side="left")
    return TimeWarp(fps=float(fps), rows=rows[:, :used], weights=weights[:, :used],
                    runs=runs[:, :used], units=own_unit.astype(np.int64),
                    join_frames=joins.astype(np.int64))


__all__ = [
    "MAX_LAYERS",
    "ClipTimes",
    "TimeWarp",
    "frame_centres",
    "join_ramp",
    "nearest_source_frames",
    "output_frame_count",
    "time_warp",
    "units_of_frames",
]
