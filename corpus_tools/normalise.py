"""Per-recording mouth normalisation: the estimator (DESIGN.md §4 "Per-recording normalisation").

Recordings of one speaker differ in where the mouth sits in the canonical frame and in its rest
shape (camera, posture, day): across the GRID recordings the rest mouth's inner height spreads by
about 0.01 and its width by about 0.02 canonical units, against ~0.03 of movement, and a long
run of clips from one recording carries its offset into the cost of every join. The builder
removes it:

Rest frames
    A recording's frames inside its ``sil`` units (GRID alignments start and end with one),
    leaving out lost and unreliable frames. With fewer than :data:`MIN_REST_FRAMES` of them the
    recording falls back to all its good frames.

Rest mouth
    The per-coordinate median of the canonical mouth landmarks 48–67 over the rest frames (and,
    for the fallback, over all good frames: the *overall* mouth, computed for every recording).

Reference and offset
    The reference rest mouth is the median over recordings of their rest mouths (the reference
    overall mouth likewise of their overall mouths). A recording's offset is its rest mouth
    minus the reference rest mouth, or, for a recording on the fallback, its overall mouth minus
    the reference overall mouth (so an open-mouthed all-frame median is compared with the same
    kind of median, not with silent lips). The corpus stores landmarks with the offset
    subtracted from rows 48–67, the lips recomputed from them (``unitsel.corpus.writer``), and
    keeps the measured values too.

What is removed (:data:`VERTICAL_SHAPE`)
    The offset's x components are kept point by point (the mouth's horizontal position, its
    width and the corners' placement) and its y components are replaced by their mean (the
    mouth moves up or down as a whole; its lip openings stay as measured). Measured on the 286
    shared GRID recordings: a recording's rest width predicts its speech width (the 95th
    percentile follows it with slope 0.89, r 0.68), so removing it narrows the spread of the
    speech frames too (0.022 → 0.015), and the mouth centre's spread shrinks likewise (x 0.011
    → 0.005, y 0.022 → 0.014); its rest inner-lip gap barely predicts its closures (slope 0.34,
    r 0.31: lips parted or pressed in a silence is behaviour, not camera), so removing it
    spreads the speech frames' heights further (0.016 → 0.018). In 5-fold cross-validation of
    the planned lip tracks (``benchmarks/tune_guide.py``'s measure, 145 held-out sentences, at
    the default β = 2) removing the full offset changed r(height) by −0.007 ± 0.003 and
    r(width) by +0.012 ± 0.008, this offset by +0.000 ± 0.003 and +0.016 ± 0.008.

``--append``
    The existing corpus's stored reference is kept (so its recordings and their statistics
    stay as they were) and the new recordings are normalised against it; an existing corpus
    without one (no recording normalised) gets the reference of the new recordings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from unitsel.corpus import MOUTH_POINTS, MouthOffset, MouthReference, UnitClip

MIN_REST_FRAMES = 5
"""Fewest silent frames a recording's rest mouth is estimated on (0.2 s at 25 fps); with
fewer, all its good frames are used (module docstring)."""

REST_LABEL = "sil"

VERTICAL_SHAPE = False
"""Whether the offset includes the rest mouth's vertical shape (its lip openings) or only moves
the mouth vertically as a whole (module docstring: the latter, measured)."""


@dataclass(frozen=True, eq=False)
class RecordingMouth:
    """The mouths one recording's offset is estimated from.

    Attributes
    ----------
    rest : ndarray (20, 2) or None
        Median canonical mouth of its rest frames (None with fewer than
        :data:`MIN_REST_FRAMES`).
    rest_frames : int
        How many rest frames it had.
    overall : ndarray (20, 2) or None
        Median canonical mouth of all its good frames (None when it has none).
    overall_frames : int
    """

    rest: np.ndarray | None
    rest_frames: int
    overall: np.ndarray | None
    overall_frames: int


def rest_frame_mask(clips: Sequence[UnitClip], n_frames: int, good: np.ndarray) -> np.ndarray:
    """(F,) bool: the good frames inside the recording's ``sil`` units."""
    mask = np.zeros(n_frames, dtype=bool)
    for clip in clips:
        if clip.label == REST_LABEL:
            mask[clip.first_frame:clip.first_frame + clip.n_frames] = True
    return mask & np.asarray(good, dtype=bool)


def recording_mouth(canonical: np.ndarray, clips: Sequence[UnitClip], lost: np.ndarray,
                    unreliable: np.ndarray) -> RecordingMouth:
    """The rest and overall mouths of one recording (module docstring).

    Parameters
    ----------
    canonical : ndarray, shape (F, 68, 2)
        Its measured canonical landmarks.
    clips : sequence of UnitClip
        Its units (``sil`` ones mark the rest frames).
    lost, unreliable : ndarray, shape (F,), bool
    """
    mouth = np.asarray(canonical, dtype=np.float64)[:, MOUTH_POINTS]
    good = ~np.asarray(lost, dtype=bool) & ~np.asarray(unreliable, dtype=bool)
    good &= np.isfinite(mouth).all(axis=(1, 2))
    rest = rest_frame_mask(clips, len(mouth), good)
    n_rest, n_good = int(rest.sum()), int(good.sum())
    return RecordingMouth(
        rest=np.median(mouth[rest], axis=0) if n_rest >= MIN_REST_FRAMES else None,
        rest_frames=n_rest,
        overall=np.median(mouth[good], axis=0) if n_good else None,
        overall_frames=n_good)


def mouth_reference(mouths: Sequence[RecordingMouth]) -> MouthReference:
    """The reference mouths: medians over the recordings that have each kind."""
    rests = [m.rest for m in mouths if m.rest is not None]
    overalls = [m.overall for m in mouths if m.overall is not None]
    return MouthReference(rest=np.median(rests, axis=0) if rests else None,
                          overall=np.median(overalls, axis=0) if overalls else None,
                          recordings=len(mouths))


def mouth_offset(mouth: RecordingMouth, reference: MouthReference,
                 vertical_shape: bool = VERTICAL_SHAPE) -> MouthOffset:
    """One recording's offset against ``reference`` (zero when nothing can be estimated).

    With ``vertical_shape`` false the offset's y components are replaced by their mean (the
    mouth is moved up or down as a whole, its openings are left as measured; module
    docstring).
    """
    if mouth.rest is not None and reference.rest is not None:
        offset, source, n = mouth.rest - reference.rest, "silence", mouth.rest_frames
    elif mouth.overall is not None and reference.overall is not None:
        offset, source, n = mouth.overall - reference.overall, "all frames", mouth.overall_frames
    else:
        return MouthOffset.zero()
    if not vertical_shape:
        offset = offset.copy()
        offset[:, 1] = offset[:, 1].mean()
    return MouthOffset(offset, source, n)


def rest_spread(mouths: Sequence[np.ndarray]) -> dict[str, float]:
    """Between-recording spread (standard deviation over recordings) of rest-mouth summaries:
    centre x and y (mean of the 20 points), inner height (66 − 62), width (|54 − 48|), for
    reports and tests; ``mouths`` are (20, 2) rest mouths."""
    m = np.asarray(mouths, dtype=np.float64)
    centre = m.mean(axis=1)
    inner = m[:, 18, 1] - m[:, 14, 1]
    width = np.linalg.norm(m[:, 6] - m[:, 0], axis=-1)
    return {"centre_x": float(centre[:, 0].std()), "centre_y": float(centre[:, 1].std()),
            "inner_height": float(inner.std()), "width": float(width.std())}


__all__ = [
    "MIN_REST_FRAMES",
    "RecordingMouth",
    "mouth_offset",
    "mouth_reference",
    "recording_mouth",
    "rest_frame_mask",
    "rest_spread",
]
