"""Helpers between utterances, cues and frames, shared by the exporters (DESIGN.md §1).

:func:`cues_from_utterance` turns the target units of a synthesis into the
:class:`~unitsel.export.track.MouthCue` list a :class:`~unitsel.export.track.MouthTrack`
carries; :func:`frame_cues` tells which cue each output frame belongs to.
"""

from __future__ import annotations

import numpy as np

from unitsel.export.base import TIME_TOLERANCE
from unitsel.export.track import MouthCue, MouthTrack
from unitsel.text.inventory import SIL
from unitsel.text.utterance import Utterance


def cues_from_utterance(utterance: Utterance) -> list[MouthCue]:
    """One cue per unit of ``utterance``, covering [0, its end) without gaps.

    A gap before the first unit or between two units (an alignment that starts late or skips
    a pause) becomes a ``sil`` cue of viseme class 0, so the cues meet the
    :class:`~unitsel.export.track.MouthTrack` contract.
    """
    cues: list[MouthCue] = []
    t = 0.0
    for unit in utterance:
        if unit.start > t + TIME_TOLERANCE:
            cues.append(MouthCue(t, unit.start, SIL, 0))
        cues.append(MouthCue(unit.start, unit.end, unit.label, unit.viseme))
        t = max(t, unit.end)
    return cues


def frame_cues(track: MouthTrack) -> np.ndarray:
    """Index into ``track.cues`` of the cue in effect at each frame's time ``i / fps``.

    Returns
    -------
    ndarray, shape (F,), int
        −1 for frames outside every cue (in a gap or past the last cue).
    """
    times = np.arange(track.n_frames) / track.fps
    index = np.full(track.n_frames, -1, dtype=np.int64)
    if not track.cues:
        return index
    starts = np.array([c.start for c in track.cues])
    ends = np.array([c.end for c in track.cues])
    # The last cue starting at or before t (small slack so that t = 0.04 meets a cue at 0.04).
    k = np.searchsorted(starts, times + TIME_TOLERANCE, side="right") - 1
    inside = (k >= 0) & (times < ends[np.clip(k, 0, None)] - TIME_TOLERANCE)
    index[inside] = k[inside]
    return index
