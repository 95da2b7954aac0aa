"""Time-warp: which corpus frames make each output frame, and the join morph weights
(DESIGN.md §5.1, §5.2).

The output frames and which clip frame each shows (nearest frame, no blending) are
:mod:`unitsel.corpus.clips`'s: the selection's trajectory guide maps candidates the same way.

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

from unitsel.corpus.clips import ClipTimes, frame_centres, nearest_source_frames, units_of_frames

MAX_LAYERS = 4
"""At most this many runs are blended in one frame (more only with runs shorter than a frame
inside a morph window; the lightest are dropped and the rest renormalised)."""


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
        Output frames (:func:`unitsel.corpus.clips.output_frame_count`).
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


__all__ = ["MAX_LAYERS", "TimeWarp", "join_ramp", "time_warp"]
