"""Output frames and the clip frames they show (DESIGN.md §5.1): the time arithmetic that the
renderer's time-warp (:mod:`unitsel.render.timewarp`) and the selection's trajectory guide
(:mod:`unitsel.select.guide`) share.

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

Units shorter than a frame
    A unit may hold no frame centre (espeak-ng's 29 ms /b/ of *red ball* lies between the
    25 fps centres 0.98 and 1.02 s) and is then not shown. For the picture and its guide, a
    *hard* unit (one that dictates the mouth: a closure, a rounding; the caller says which)
    takes the nearer frame centre either side of it from its neighbour (:func:`visible_times`);
    the sound keeps the utterance's times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def visible_times(starts: np.ndarray, ends: np.ndarray, fps: float,
                  hard: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit times for the picture (module docstring): every ``hard`` unit that holds no frame
    centre ``(k + 0.5) / fps`` (as :func:`units_of_frames` assigns them) is widened to hold the
    nearer of the centres either side of it, with a quarter of a frame to spare, taking the time
    from the neighbour on that side; the other side when that would leave the neighbour no
    time or, for a hard neighbour, no frame centre of its own. Units are contiguous (each
    starts where the one before ends)."""
    starts = np.array(starts, dtype=np.float64)
    ends = np.array(ends, dtype=np.float64)
    hard = np.asarray(hard, dtype=bool)
    if not len(starts):
        return starts, ends
    spare = 0.25 / fps
    centres = frame_centres(int(np.ceil(max(ends.max(), 0.0) * fps)) + 2, fps)

    def centres_in(a: float, b: float) -> int:  # frame centres c with a <= c < b
        return int(np.searchsorted(centres, b, "left") - np.searchsorted(centres, a, "left"))

    for i in np.flatnonzero(hard):
        if ends[i] <= starts[i] or centres_in(starts[i], ends[i]):
            continue
        after = int(np.searchsorted(centres, ends[i], "left"))  # the first centre >= end
        sides = [(centres[after] - ends[i], +1)] if after < len(centres) else []
        if after > 0:  # the last centre before the start
            sides.append((starts[i] - centres[after - 1], -1))
        for _, side in sorted(sides):
            if side > 0 and i + 1 < len(starts):
                j, edge = i + 1, centres[after] + spare
                if edge < ends[j] and not (hard[j] and not centres_in(edge, ends[j])):
                    ends[i] = starts[j] = edge
                    break
            elif side < 0 and i > 0:
                j, edge = i - 1, centres[after - 1] - spare
                if edge > starts[j] and not (hard[j] and not centres_in(starts[j], edge)):
                    starts[i] = ends[j] = edge
                    break
    return starts, ends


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


__all__ = ["ClipTimes", "frame_centres", "nearest_source_frames", "output_frame_count",
           "units_of_frames", "visible_times"]
