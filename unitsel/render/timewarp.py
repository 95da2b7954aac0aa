"""Time-warp: which corpus frames make each output frame, and the join morph weights
(DESIGN.md §5.1, §5.2).

The output frames and which clip frame each shows (nearest frame, no blending) are
:mod:`unitsel.corpus.clips`'s: the selection's trajectory guide maps candidates the same way.

Runs and the join morph weights
    A *run* is a maximal stretch of target units whose clips follow each other in one
    recording (:class:`unitsel.select.selection.Run`): within a run the frames play as recorded and
    nothing is morphed. At a join — the start ``b`` (in frames, ``start * fps``) of every run
    but the first — the renderer cross-fades from the previous run to the next over a window of
    ``before`` frames ahead of ``b`` and ``after`` frames behind it: frame ``k`` gives the new
    run the weight ``ramp(k + 0.5 - b)`` with ``ramp(x) = clip((x + before) / (before +
    after), 0, 1)`` (a step at ``x = 0`` when the window is empty). Run ``R`` thus weighs
    ``ramp_R(k + 0.5 - b_R) - ramp_{R+1}(k + 0.5 - b_{R+1})``: the weights of a frame sum to
    one. Outside its own frames a run holds its first or last frame (the morph moves the mouth
    from one clip's shape to the other's, DESIGN.md §5.2).

The join windows (:func:`join_windows`) keep what was selected (issue #12: "a short hard unit is
not cross-dissolved away"):

- a window of ``2 * morph_frames`` frames is shared between the two sides in proportion to their
  *softness* ``1 - H`` (hardness of the target unit on each side, DESIGN.md §4), so the morph
  happens in the unit that dictates the mouth least and a bilabial closure or a rounded vowel
  keeps its own frames (equal hardness: ``morph_frames`` on each side, the seed's symmetric
  cross-fade);
- the parts of the two windows inside one run leave one frame of it that no window reaches
  when the run holds a hard unit (:data:`~unitsel.select.hardness.HARD_UNIT`; every run when
  no hardness is given), so a short closure keeps a frame at full weight while a short soft run
  may be blended through;
  what a short run cannot take moves to the other side of the join where that has room (a
  hard unit there still keeps one of its frames unblended), so the join stays as slow as the
  window allows.

A hard unit shorter than a frame may hold no output frame centre at all (espeak-ng gives the
/b/ of *red ball* 29 ms, between two 25 fps frame centres), and would then not be shown: the
lips would not close. So the picture's unit times
(:func:`unitsel.corpus.clips.visible_times`, which the selection's guide uses too) let every
hard unit that holds no frame centre take the nearer of the centres either side from its
neighbour (the other one when that neighbour is hard and the centre its only one, or too
short to give it); the sound keeps the utterance's times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unitsel.corpus.clips import (
    ClipTimes,
    frame_centres,
    nearest_source_frames,
    units_of_frames,
    visible_times,
)
from unitsel.select.hardness import HARD_UNIT

MAX_LAYERS = 4
"""At most this many runs are blended in one frame (more only with runs shorter than a frame
inside a morph window; the lightest are dropped and the rest renormalised)."""


def join_ramp(x: np.ndarray, before: float, after: float | None = None) -> np.ndarray:
    """Weight of the run that starts at ``x = 0`` (frames) for a join window of ``before``
    frames ahead of it and ``after`` behind it (``after`` defaults to ``before``; module
    docstring)."""
    x = np.asarray(x, dtype=np.float64)
    after = before if after is None else after
    if before + after <= 0:
        return (x >= 0).astype(np.float64)
    return np.clip((x + before) / (before + after), 0.0, 1.0)


def join_windows(boundaries: np.ndarray, n_frames: int, morph_frames: float,
                 softness_before: np.ndarray | None = None,
                 softness_after: np.ndarray | None = None,
                 keep: np.ndarray | None = None, edge_before: np.ndarray | None = None,
                 edge_after: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frames ``before`` and ``after`` each join over which it is morphed (module docstring).

    Parameters
    ----------
    boundaries : ndarray, shape (J + 1,)
        Start of every run in frames (the first run's start is not a join).
    n_frames : int
        Output frames (the last run ends there).
    morph_frames : float
        Half the window of a join between two equally hard units.
    softness_before, softness_after : ndarray, shape (J,), optional
        ``1 - H`` of the target unit just before and just after each join (default: equal).
    keep : ndarray, shape (J + 1,), optional
        Frames of each run no window may reach into (default 1: every run shows a frame at
        full weight).
    edge_before, edge_after : ndarray, shape (J,), optional
        Frames of the target unit just before and just after each join (a hard one keeps one of
        them unblended when a short neighbour's share of the window moves to its side).

    Returns
    -------
    before, after : ndarray, shape (J,)
    """
    boundaries = np.asarray(boundaries, dtype=np.float64)
    n_joins = len(boundaries) - 1
    if n_joins <= 0 or morph_frames <= 0:
        return np.zeros(max(n_joins, 0)), np.zeros(max(n_joins, 0))
    ahead = np.ones(n_joins) if softness_before is None else np.clip(softness_before, 0, 1)
    behind = np.ones(n_joins) if softness_after is None else np.clip(softness_after, 0, 1)
    total = ahead + behind
    share = np.where(total > 1e-9, ahead / np.where(total > 1e-9, total, 1.0), 0.5)
    before = 2.0 * morph_frames * share
    after = 2.0 * morph_frames - before
    # the window parts inside run r (after its own join, before the next one) fit in its
    # length less the frames it keeps
    edges = np.r_[boundaries, float(n_frames)]
    lengths = np.diff(edges)  # run r spans boundaries[r] .. boundaries[r+1]
    kept = np.ones(n_joins + 1) if keep is None else np.asarray(keep, dtype=np.float64)
    for r, length in enumerate(lengths):
        space = max(0.0, length - kept[r])
        inside_after = after[r - 1] if r > 0 else 0.0
        inside_before = before[r] if r < n_joins else 0.0
        used = inside_after + inside_before
        if used > space:
            scale = space / used
            if r > 0:
                after[r - 1] *= scale
            if r < n_joins:
                before[r] *= scale

    def room(r: int) -> float:
        inside = (after[r - 1] if r > 0 else 0.0) + (before[r] if r < n_joins else 0.0)
        return max(0.0, lengths[r] - kept[r] - inside)

    # what a short run could not take moves to the other side of the join where there is room;
    # a hard unit at the join keeps one of its own frames unblended
    soft = 1.0 - HARD_UNIT
    edge_ahead = np.full(n_joins, np.inf) if edge_before is None else np.asarray(edge_before)
    edge_behind = np.full(n_joins, np.inf) if edge_after is None else np.asarray(edge_after)
    for j in range(n_joins):
        deficit = 2.0 * morph_frames - before[j] - after[j]
        if deficit > 1e-9:
            limit = room(j) if ahead[j] > soft else min(
                room(j), max(0.0, edge_ahead[j] - 1.0 - before[j]))
            extra = min(deficit, limit)
            before[j] += extra
            limit = room(j + 1) if behind[j] > soft else min(
                room(j + 1), max(0.0, edge_behind[j] - 1.0 - after[j]))
            after[j] += min(deficit - extra, limit)
    return before, after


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
    hardness: np.ndarray | None = None,
    lean_joins: bool = True,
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
        Frames on each side of a join over which the runs cross-fade (0: hard cuts); shared
        unequally by :func:`join_windows` when ``hardness`` is given.
    hardness : ndarray, shape (N,), optional
        Hardness of each target unit (DESIGN.md §4): the morph window of a join leans into the
        softer side (with ``lean_joins``), and a hard unit shorter than a frame is shown
        (:func:`~unitsel.corpus.clips.visible_times`). Default: every join symmetric, the
        utterance's times as they are.
    lean_joins : bool
        Lean the join windows by ``hardness`` (False: symmetric windows, the seed's
        cross-fade, with short hard units still shown).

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
    if hardness is not None:
        starts, ends = visible_times(starts, ends, fps, np.asarray(hardness) >= HARD_UNIT)
    times = frame_centres(n_frames, fps)
    centres = times * fps  # frame centres in frames: k + 0.5
    run_starts = np.flatnonzero(np.r_[True, run_of_unit[1:] != run_of_unit[:-1]])
    run_stops = np.r_[run_starts[1:], len(starts)]
    boundaries = starts[run_starts] * fps  # b_R in frames
    own_unit = units_of_frames(times, starts)
    if hardness is None or not lean_joins:
        soft_before = soft_after = keep = None
    else:
        hardness = np.asarray(hardness, dtype=np.float64)
        softness = 1.0 - hardness
        soft_before, soft_after = softness[run_starts[1:] - 1], softness[run_starts[1:]]
        # a run with a hard unit keeps a frame unblended; a soft run may be blended through
        keep = (np.maximum.reduceat(hardness, run_starts) >= HARD_UNIT).astype(np.float64)
    frames = (ends - starts) * fps
    before, after = join_windows(boundaries, n_frames, morph_frames, soft_before, soft_after,
                                 keep, frames[run_starts[1:] - 1], frames[run_starts[1:]])

    rows = np.full((n_frames, MAX_LAYERS), -1, dtype=np.int64)
    weights = np.zeros((n_frames, MAX_LAYERS))
    runs = np.full((n_frames, MAX_LAYERS), -1, dtype=np.int64)
    filled = np.zeros(n_frames, dtype=np.int64)
    n_runs = len(run_starts)
    for r in range(n_runs):
        lo = -np.inf if r == 0 else boundaries[r] - before[r - 1]
        hi = np.inf if r == n_runs - 1 else boundaries[r + 1] + after[r]
        # frames whose centre lies in (lo, hi): the only ones where run r can weigh anything
        first = 0 if r == 0 else max(0, int(np.floor(lo - 0.5)))
        last = n_frames if r == n_runs - 1 else min(n_frames, int(np.ceil(hi - 0.5)) + 1)
        if first >= last:
            continue
        k = np.arange(first, last)
        rise = (np.ones(len(k)) if r == 0 else
                join_ramp(centres[k] - boundaries[r], before[r - 1], after[r - 1]))
        fall = (np.zeros(len(k)) if r == n_runs - 1 else
                join_ramp(centres[k] - boundaries[r + 1], before[r], after[r]))
        w = rise - fall
        weighs = w > 1e-9
        if not weighs.any():
            continue
        k, w = k[weighs], w[weighs]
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


__all__ = ["MAX_LAYERS", "TimeWarp", "join_ramp", "join_windows", "time_warp"]
