"""What a synthesis hands to the exporters: mouth cues and a per-frame mouth track.

The renderer (``unitsel.synthesizer``) fills a :class:`MouthTrack`; every exporter in
``unitsel.export`` reads one. The DVM parametric synthesiser fills one too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MouthCue:
    """One target unit on the timeline: [start, end) seconds, its label and static viseme class."""

    start: float
    end: float
    label: str
    viseme: int


@dataclass
class MouthTrack:
    """Mouth cues and per-frame mouth shape of one synthesised utterance.

    Attributes
    ----------
    language : str
        ``"zh"`` or ``"en"`` (viseme class ids are per language).
    fps : float
        Frame rate of the per-frame arrays.
    cues : list of MouthCue
        The target units in time order, covering [0, duration) without gaps.
    mouth : ndarray, shape (F, 20, 2), float32
        Mouth landmarks 48–67 per output frame in canonical units (inter-ocular distance 1; see
        ``unitsel.face.canonical``).
    lips : ndarray, shape (F, 3), float32
        Outer lip height, inner lip height, lip width per frame (canonical units).
    """

    language: str
    fps: float
    cues: list[MouthCue]
    mouth: np.ndarray
    lips: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.lips.shape[0])

    @property
    def duration(self) -> float:
        """End of the last cue (seconds); without cues, :attr:`media_duration`."""
        return self.cues[-1].end if self.cues else self.media_duration

    @property
    def media_duration(self) -> float:
        """Length of the video the track belongs to: ``n_frames / fps`` (seconds). The
        Rhubarb formats' ``duration`` and timeline span it, as Rhubarb's span its recording."""
        return self.n_frames / self.fps
