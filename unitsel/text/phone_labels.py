"""Phone labels as aligners write them: silence, label clean-up, errors (DESIGN.md §3).

Shared by the Mandarin (:mod:`unitsel.text.phones_zh`) and English
(:mod:`unitsel.text.phones_en`) phone-set mappings, which turn runs of labelled phones into our
units. A phone is anything with a label, times and a place in its file (:class:`PhoneLabel`;
the alignment readers pass :class:`~unitsel.alignment.intervals.PhoneInterval`); a label the
mappings cannot read raises :class:`PhoneLabelError` naming the phone, which the readers turn
into an :class:`~unitsel.errors.AlignmentError` naming the file, tier and interval.

Silence
    Every label for which :func:`is_silence` holds (``""``, ``sil``, ``sp``, ``spn``,
    ``[SIL]``, ``<eps>``, ...) is silence, the unit ``sil``.

Writing
    :func:`unit_label` is the label a writer puts in a file for a unit; it reads back to the
    same unit.
"""

from __future__ import annotations

import unicodedata
from typing import Protocol

from unitsel.errors import TextError
from unitsel.text.inventory import UnitKind
from unitsel.text.utterance import TimedUnit

#: Interval labels that mean silence in the alignments we read.
SILENCE_LABELS = frozenset({"", "sil", "sp", "spn", "[sil]", "<eps>", "sil0", "silence", "pau",
                            "<sil>", "#", "[sp]", "[spn]"})

_TIE_BARS = ("\u0361", "\u035c")


def is_silence(label: str) -> bool:
    """True for the labels that aligners write for silence (case-insensitive)."""
    return label.strip().lower() in SILENCE_LABELS


class PhoneLabel(Protocol):
    """A labelled phone with its times and where it was written.

    Attributes
    ----------
    label : str
        The label as written.
    start, end : float
        Seconds.
    number : int
        1-based number of the interval in its tier (0 for gaps a reader filled in).
    line : int or None
        Line of the file it came from, for line-based formats.
    """

    @property
    def label(self) -> str: ...

    @property
    def start(self) -> float: ...

    @property
    def end(self) -> float: ...

    @property
    def number(self) -> int: ...

    @property
    def line(self) -> int | None: ...


class PhoneLabelError(TextError):
    """A phone label that is not a phone of the language, or phones that form no syllable.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    phone : PhoneLabel
        The phone at fault (the first of a syllable).
    """

    def __init__(self, message: str, phone: PhoneLabel):
        super().__init__(message)
        self.message = message
        self.phone = phone


def clean_label(label: str) -> str:
    """``label`` stripped, in Unicode NFC, with tie bars (``t͡ʃ``) removed."""
    text = unicodedata.normalize("NFC", label.strip())
    for bar in _TIE_BARS:
        text = text.replace(bar, "")
    return text


def unit_label(unit: TimedUnit) -> str:
    """The label a writer puts in a file for ``unit``: Mandarin finals carry their tone digit
    (``iii4``, ``uei2``), everything else is the unit label (``zh``, ``AH``, ``sil``)."""
    if unit.kind is UnitKind.FINAL and unit.tone is not None:
        return f"{unit.label}{unit.tone}"
    return unit.label


__all__ = [
    "SILENCE_LABELS",
    "PhoneLabel",
    "PhoneLabelError",
    "clean_label",
    "is_silence",
    "unit_label",
]
