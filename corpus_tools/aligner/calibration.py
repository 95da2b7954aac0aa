"""Boundary calibration: PocketSphinx's word boundaries moved by a shift fitted per class of
phone pair (DESIGN.md §8).

PocketSphinx's en-us model puts some boundaries systematically early or late against GRID's
alignments: a sibilant before a voiceless stop (*six please*) ends ~30 ms too early, a nasal
before a front vowel (*green at*) ~30 ms too late. Every boundary between two words, and
between a word and a pause, is moved by :data:`BOUNDARY_SHIFTS` of its class
(:func:`boundary_class`: the classes of the phones either side, :data:`PHONE_CLASSES`) after
the pause edges are refined (:func:`shift_word_boundaries`); the boundaries inside words stay
(no reference measures them).

The table is fitted by ``benchmarks/fit_align_shifts.py`` on the 257 GRID clips outside the
benchmark's held-out ones (each aligned alone, and joined into nine recordings of about 29):
for each class, the shift of :data:`SHIFT_STEP` steps within :data:`MAX_SHIFT` that brings
the most of its boundaries within 40 ms of GRID's, kept only when it brings at least
:data:`MIN_GAIN` more than no shift (a class with few examples stays at 0). Three-fold
cross-validation over those clips: 89.9 -> 92.7 % one by one, 88.9 -> 92.5 % joined; on the 29
held-out clips (``benchmarks/bench_align.py``) 88.5 -> 91.7 % one by one, 86.5 -> 88.5 %
joined into one recording. It is one speaker's and one annotation's (GRID's HTK alignments):
the shifts are what PocketSphinx and that convention disagree on, and a class that GRID's small
vocabulary never shows is not shifted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from corpus_tools.aligner.transcript import MIN_UNIT_SECONDS
from unitsel.text.inventory import SIL
from unitsel.text.utterance import TimedUnit

_CLASS_PHONES = {
    "vowel": "AA AH AO ER UH UW",
    "front vowel": "IY IH EH AE EY",
    "diphthong": "AW AY OW OY",
    "voiced stop": "B D G",
    "voiceless stop": "P T K",
    "affricate": "CH JH",
    "sibilant": "S Z SH ZH",
    "fricative": "F V TH DH",
    "h": "HH",
    "nasal": "N NG",
    "m": "M",
    "liquid": "L R",
    "glide": "W Y",
}
#: The class of each English unit (CMU phone) for :data:`BOUNDARY_SHIFTS`; ``sil`` is "pause".
PHONE_CLASSES: dict[str, str] = {SIL: "pause"} | {
    phone: name for name, phones in _CLASS_PHONES.items() for phone in phones.split()}

#: Shifts tried per class (s): multiples of SHIFT_STEP up to MAX_SHIFT either way...
SHIFT_STEP, MAX_SHIFT = 0.0025, 0.03
#: ... one kept when it brings at least this many more tuning boundaries within 40 ms.
MIN_GAIN = 3

#: Seconds added to a word boundary of each class (left phone's, right phone's), fitted by
#: ``benchmarks/fit_align_shifts.py`` (module docstring); classes not listed stay.
BOUNDARY_SHIFTS: dict[tuple[str, str], float] = {
    ("diphthong", "front vowel"): -0.02,
    ("diphthong", "nasal"): 0.03,
    ("diphthong", "pause"): 0.005,
    ("fricative", "front vowel"): 0.0125,
    ("fricative", "vowel"): 0.02,
    ("front vowel", "liquid"): 0.01,
    ("front vowel", "nasal"): -0.02,
    ("front vowel", "vowel"): 0.03,
    ("m", "front vowel"): -0.01,
    ("nasal", "front vowel"): -0.03,
    ("nasal", "glide"): -0.01,
    ("nasal", "liquid"): 0.01,
    ("nasal", "pause"): -0.005,
    ("nasal", "sibilant"): 0.015,
    ("sibilant", "liquid"): 0.03,
    ("sibilant", "pause"): -0.005,
    ("sibilant", "voiceless stop"): 0.03,
    ("voiced stop", "fricative"): 0.03,
    ("voiced stop", "glide"): 0.015,
    ("voiced stop", "sibilant"): 0.01,
    ("voiceless stop", "nasal"): 0.0275,
    ("voiceless stop", "voiced stop"): -0.02,
    ("vowel", "front vowel"): -0.01,
    ("vowel", "sibilant"): -0.02,
}


def boundary_class(left: str, right: str) -> tuple[str, str] | None:
    """The class of the boundary between units ``left`` and ``right`` (labels), None for a
    label outside :data:`PHONE_CLASSES` (not English)."""
    if left not in PHONE_CLASSES or right not in PHONE_CLASSES:
        return None
    return PHONE_CLASSES[left], PHONE_CLASSES[right]


def word_boundaries(units: Sequence[TimedUnit]) -> list[int]:
    """Indices ``k`` of the boundaries (between ``units[k - 1]`` and ``units[k]``) that end
    or start a word: between two words, or between a word and a pause."""
    return [k for k in range(1, len(units))
            if units[k - 1].word != units[k].word
            and not (units[k - 1].label == SIL and units[k].label == SIL)]


def shift_word_boundaries(units: Sequence[TimedUnit], bounds: np.ndarray,
                          shifts: Mapping[tuple[str, str], float] | None = None) -> np.ndarray:
    """``bounds`` with every word boundary (:func:`word_boundaries`) moved by the shift of its
    class (:func:`boundary_class`), every unit keeping at least :data:`MIN_UNIT_SECONDS`.

    Parameters
    ----------
    units : sequence of TimedUnit
        The alignment's units in order.
    bounds : ndarray, shape (len(units) + 1,)
        Their boundaries (s).
    shifts : mapping, optional
        Seconds per class; default :data:`BOUNDARY_SHIFTS` (``{}``: none).
    """
    shifts = BOUNDARY_SHIFTS if shifts is None else shifts
    out = np.asarray(bounds, float).copy()
    for k in word_boundaries(units):
        shift = shifts.get(boundary_class(units[k - 1].label, units[k].label), 0.0)
        if shift:
            lo, hi = out[k - 1] + MIN_UNIT_SECONDS, out[k + 1] - MIN_UNIT_SECONDS
            if lo <= hi:
                out[k] = min(max(out[k] + shift, lo), hi) if lo <= out[k] <= hi else out[k]
    return out


__all__ = ["BOUNDARY_SHIFTS", "MAX_SHIFT", "MIN_GAIN", "PHONE_CLASSES", "SHIFT_STEP",
           "boundary_class", "shift_word_boundaries", "word_boundaries"]
