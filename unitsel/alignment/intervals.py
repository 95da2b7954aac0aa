"""Aligner phone intervals → timed units, shared by every alignment reader (DESIGN.md §3).

A reader turns its file into :class:`PhoneInterval` objects (label as written, times, 1-based
interval number), checks them with :func:`check_intervals`, fills gaps with
:func:`fill_gaps`, and maps them with :func:`phones_to_units`. Writers label units with
:func:`unitsel.text.phone_labels.unit_label`, which reads back to the same unit.

Silence
    Every label for which :func:`unitsel.text.phone_labels.is_silence` holds (``""``, ``sil``,
    ``sp``, ``spn``, ``[SIL]``, ``<eps>``, ...) becomes ``sil``; adjacent silences merge into one.

Phones
    Each run of non-silent phones (within one word, when words are given) is mapped by the
    phone-set mappings of the text front end: Mandarin pinyin or MFA IPA phones by
    :mod:`unitsel.text.phones_zh` (``phone_set``: ``"pinyin"``, ``"ipa"``, or ``"auto"``, the
    default, which chooses per tier), English ARPAbet or MFA IPA phones by
    :mod:`unitsel.text.phones_en`.

Anything else raises :class:`~unitsel.errors.AlignmentError` naming the file, tier, interval
(1-based) and the label.
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from unitsel.errors import AlignmentError
from unitsel.text.inventory import SIL, Language, get_language
from unitsel.text.phone_labels import PhoneLabelError, is_silence
from unitsel.text.phones_en import english_phones_to_units
from unitsel.text.phones_zh import (
    PHONE_SETS,
    detect_mandarin_phone_set,
    ipa_phones_to_units,
    pinyin_phones_to_units,
)
from unitsel.text.utterance import MAX_UTTERANCE_SECONDS, TimedUnit, Utterance, Word

#: Intervals closer than this (seconds) are treated as touching; overlaps up to it are snapped.
TIME_TOLERANCE = 1e-6


@dataclass(frozen=True)
class PhoneInterval:
    """One labelled interval as an aligner wrote it.

    Attributes
    ----------
    label : str
        The label as written in the file.
    start, end : float
        Seconds.
    number : int
        1-based number of the interval in its tier (0 for gaps the reader filled in).
    line : int or None
        Line of the file it came from, for line-based formats.
    """

    label: str
    start: float
    end: float
    number: int
    line: int | None = None


def _error(message: str, phone: PhoneInterval | None, path: str | Path | None,
           tier: str | None) -> AlignmentError:
    number = None
    if phone is not None and phone.line is not None:
        message = f"line {phone.line}: {message}"
    elif phone is not None and phone.number > 0:
        number = phone.number
    return AlignmentError(message, None if path is None else str(path), tier, number)


# --- checking and gap filling -----------------------------------------------------------------

def check_intervals(
    intervals: Sequence[PhoneInterval],
    path: str | Path | None = None,
    tier: str | None = None,
) -> list[PhoneInterval]:
    """Check that intervals are in order, do not overlap and have positive duration.

    Touching within :data:`TIME_TOLERANCE` counts as touching (the later start is snapped to
    the earlier end); zero-length silences are dropped.

    Raises
    ------
    AlignmentError
        For a time that is not a finite number, a negative time, an interval that ends before
        it starts, a zero-length phone, or an interval that starts before the previous one
        starts (out of order) or ends (overlap). The message names file, tier and interval.
    """
    checked: list[PhoneInterval] = []
    for phone in intervals:
        start, end = phone.start, phone.end
        if not (_finite(start) and _finite(end)):
            raise _error(f"the times of {phone.label!r} ({start}, {end}) are not numbers",
                         phone, path, tier)
        if start < 0 or end < 0:
            raise _error(f"{phone.label!r} has a negative time ({start:g} to {end:g} s); "
                         "times are seconds from the start of the recording", phone, path, tier)
        if end < start:
            raise _error(f"{phone.label!r} ends ({end:g} s) before it starts ({start:g} s)",
                         phone, path, tier)
        if end > MAX_UTTERANCE_SECONDS:
            raise _error(too_long(f"{phone.label!r} ends at {end:g} s"), phone, path, tier)
        if checked:
            previous = checked[-1]
            if start < previous.start - TIME_TOLERANCE:
                raise _error(
                    f"{phone.label!r} starts at {start:g} s, before the previous interval "
                    f"{_name(previous)} starts ({previous.start:g} s): the intervals are not "
                    "in time order; sort them by start time", phone, path, tier)
            if start < previous.end - TIME_TOLERANCE:
                raise _error(
                    f"{phone.label!r} ({start:g}–{end:g} s) overlaps the previous interval "
                    f"{_name(previous)} ({previous.start:g}–{previous.end:g} s); intervals of "
                    "one tier must not overlap", phone, path, tier)
            if abs(start - previous.end) <= TIME_TOLERANCE:
                start = previous.end  # touching, up to rounding
        if end - start <= 0:
            if is_silence(phone.label):
                continue
            raise _error(f"{phone.label!r} has no duration ({phone.start:g} to {phone.end:g} s)",
                         phone, path, tier)
        checked.append(replace(phone, start=start, end=end) if start != phone.start else phone)
    return checked


def too_long(what: str) -> str:
    """The message for a time past :data:`~unitsel.text.utterance.MAX_UTTERANCE_SECONDS`."""
    return (f"{what}, beyond the limit of {MAX_UTTERANCE_SECONDS / 3600:g} hours for one "
            "alignment; are the times in another unit than seconds (or is this value a typo)?")


def _finite(x: float) -> bool:
    return x == x and x not in (float("inf"), float("-inf"))


def _name(phone: PhoneInterval) -> str:
    where = f"line {phone.line}" if phone.line is not None else f"interval {phone.number}"
    return f"{phone.label!r} ({where})"


def fill_gaps(
    intervals: Sequence[PhoneInterval],
    start: float | None = None,
    end: float | None = None,
) -> list[PhoneInterval]:
    """Checked intervals with every gap between them (and from ``start`` / to ``end``, if
    given) filled by a silence interval (``number`` 0)."""
    filled: list[PhoneInterval] = []
    cursor = start
    for phone in intervals:
        if cursor is not None and phone.start - cursor > TIME_TOLERANCE:
            filled.append(PhoneInterval("", cursor, phone.start, 0))
        filled.append(phone)
        cursor = phone.end
    if end is not None and cursor is not None and end - cursor > TIME_TOLERANCE:
        filled.append(PhoneInterval("", cursor, end, 0))
    return filled


# --- entry points -----------------------------------------------------------------------------

def phones_to_units(
    phones: Sequence[PhoneInterval],
    language: str,
    path: str | Path | None = None,
    tier: str | None = None,
    phone_set: str = "auto",
    words: Sequence[Word] = (),
) -> list[TimedUnit]:
    """Map checked, gap-filled phone intervals to timed units.

    Parameters
    ----------
    phones : sequence of PhoneInterval
        In time order (see :func:`check_intervals`).
    language : {"zh", "en"}
    path, tier : optional
        Named in error messages.
    phone_set : {"auto", "pinyin", "ipa"}
        Mandarin label convention (see :mod:`unitsel.text.phones_zh`); ignored for English,
        whose ARPAbet and IPA labels are told apart per label.
    words : sequence of Word, optional
        Word intervals in time order; a Mandarin syllable never spans two words (a phone
        belongs to the word holding its midpoint), which settles ``n`` + glide between words.

    Returns
    -------
    list of TimedUnit
        With ``word`` set from ``words`` (see :func:`assign_words`); adjacent silences merged.

    Raises
    ------
    AlignmentError
        For a label that is not a phone of the language, naming file, tier and interval.
    """
    inventory = get_language(language)
    if phone_set not in PHONE_SETS:
        raise ValueError(f"unknown phone set {phone_set!r}: use one of {', '.join(PHONE_SETS)}")
    units: list[TimedUnit] = []
    if inventory.code == "zh":
        if phone_set == "auto":
            phone_set = detect_mandarin_phone_set(p.label for p in phones)
        convert = pinyin_phones_to_units if phone_set == "pinyin" else ipa_phones_to_units
    else:
        convert = english_phones_to_units
    word_of = _word_index(words)
    for (silent, _), run in itertools.groupby(
        phones, key=lambda p: (is_silence(p.label), None if is_silence(p.label) else word_of(p))
    ):
        run = list(run)
        if silent:
            _append_silence(units, inventory, run[0].start, run[-1].end)
        else:
            try:
                units.extend(convert(run, inventory))
            except PhoneLabelError as error:
                raise _error(error.message, error.phone, path, tier) from None
    return assign_words(units, words) if words else units


def _word_index(words: Sequence[Word]):
    starts = [w.start for w in words]

    def word_of(phone: PhoneInterval) -> int | None:
        middle = 0.5 * (phone.start + phone.end)
        k = bisect.bisect_right(starts, middle) - 1
        return k if k >= 0 and middle < words[k].end else None

    return word_of


def _append_silence(units: list[TimedUnit], inventory: Language, start: float,
                    end: float) -> None:
    if units and units[-1].label == SIL:
        start = units.pop().start
    units.append(Utterance.make_unit(inventory, SIL, start, end))


def assign_words(units: Sequence[TimedUnit], words: Sequence[Word]) -> list[TimedUnit]:
    """Units with ``word`` set to the index of the word whose interval holds the unit's
    midpoint (silences and units outside every word get None)."""
    result: list[TimedUnit] = []
    w = 0
    for unit in units:
        if unit.label == SIL:
            result.append(replace(unit, word=None))
            continue
        middle = 0.5 * (unit.start + unit.end)
        while w < len(words) and words[w].end <= middle:
            w += 1
        inside = w < len(words) and words[w].start <= middle < words[w].end
        result.append(replace(unit, word=w if inside else None))
    return result


__all__ = [
    "TIME_TOLERANCE",
    "PhoneInterval",
    "assign_words",
    "check_intervals",
    "fill_gaps",
    "phones_to_units",
]
