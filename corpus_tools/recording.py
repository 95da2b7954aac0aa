"""What measuring one recording yields: the contract between face tracking and corpus building.

``corpus_tools.measure.measure_recording(path)`` returns a :class:`RecordingTrack`; the corpus
builder turns it (plus the recording's alignment) into frames, unit clips and patches.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from unitsel.media.video import AudioRef


@dataclass
class RecordingTrack:
    """Per-frame measurements of one recording (F frames).

    Attributes
    ----------
    path : str
        The video file.
    fps : float
        Nominal frame rate.
    width, height : int
        Frame size in pixels.
    times : ndarray, shape (F,)
        Presentation time of each frame in seconds, first frame at 0.
    landmarks : ndarray, shape (F, 68, 2), float32
        Smoothed dlib 68-point landmarks in image pixels (NaN where the face is lost).
    to_canonical : ndarray, shape (F, 2, 3), float32
        Similarity transform image → canonical frame (inter-ocular distance 1).
    canonical : ndarray, shape (F, 68, 2), float32
        All 68 landmarks in canonical coordinates (mouth = rows 48–67).
    lips : ndarray, shape (F, 3), float32
        Outer lip height (51–57), inner lip height (62–66), lip width (48–54), canonical units.
    lost : ndarray, shape (F,), bool
        No face found in this frame.
    unreliable : ndarray, shape (F,), bool
        A face was found but its landmarks are suspect (jump, detector disagreement).
    patches : ndarray, shape (F, H, W, 3), uint8
        Canonical lower-face patch per frame (RGB); H, W fixed for every recording.
    masks : ndarray, shape (F, H, W), uint8
        Blend mask of each patch (255 inside the lower face, bounded by the jaw line, feathered).
    audio : AudioRef or None
        The recording's audio track, if it has one.
    notes : list of str
        Things the user should hear about (several faces in view, frames lost, ...).
    """

    path: str
    fps: float
    width: int
    height: int
    times: np.ndarray
    landmarks: np.ndarray
    to_canonical: np.ndarray
    canonical: np.ndarray
    lips: np.ndarray
    lost: np.ndarray
    unreliable: np.ndarray
    patches: np.ndarray
    masks: np.ndarray
    audio: AudioRef | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])
