"""Aligner phone labels → our units, shared by every alignment reader (DESIGN.md §3).

A reader turns its file into :class:`PhoneInterval` objects (label as written, times, 1-based
interval number), checks them with :func:`check_intervals`, fills gaps with
:func:`fill_gaps`, and maps them with :func:`phones_to_units`. Writers label units with
:func:`unit_label`, which reads back to the same unit.

Silence
    Every label for which :func:`unitsel.alignment.base.is_silence` holds (``""``, ``sil``,
    ``sp``, ``spn``, ``[SIL]``, ``<eps>``, ...) becomes ``sil``; adjacent silences merge into one.

Mandarin, pinyin phones (``phone_set="pinyin"``: charsiu, MFA ``mandarin_pinyin``, our writers)
    - an initial (``zh``, ``b``, ... without a tone digit) is an initial unit;
    - a final with an optional tone digit (``e4``, ``ing1``) is read after the initial before it:
      ``i`` after z/c/s is ``ii`` and after zh/ch/sh/r ``iii``; ``u...`` after j/q/x is ``v...``
      (``ju`` = jü); the spellings ``ui`` = uei, ``iu`` = iou, ``un`` = uen (ün after j/q/x),
      ``ue`` = ``ve`` (üe), ``io`` = iou; ``ü``/``u:``/``v`` all mean ü, ``ê`` is ``eh``;
    - a bare final with no initial before it is a zero-initial syllable (``ui2`` for 为 wei2 is
      the final ``uei``); ``ii``/``iii`` are taken as written;
    - a whole syllable in one interval (``zhong1``, ``wei2``, ``huar1``) is parsed by
      :func:`unitsel.text.pinyin.parse_syllable` and its interval split among its units
      in proportion to their mean durations (``DurationModel("zh").split``);
    - the tone digit (1–5) goes on the final; no digit means the tone is unknown (``None``).

Mandarin, IPA phones (``phone_set="ipa"``: MFA ``mandarin_mfa`` / ``mandarin_china_mfa``)
    Phones are regrouped into syllables, one nucleus (the tone-bearing vowel) each:
    ``[onset] [medial j w ɥ] nucleus [coda n ŋ j w] [ɻ]``, never across a word boundary when a
    words tier is given. A consonant is an onset when a vowel or glide follows it, except that
    ``n`` after a vowel and before a glide is a coda (``a n w o`` is an + wo rather than a +
    nuo, about twice as frequent in running text; inside one word the guess can be wrong:
    一年 ``i n j e n`` reads as yin + yan); ``n`` between vowels starts the next syllable.
    Tone marks on the
    nucleus are Chao tone letters (``˥`` / ``˥˥`` 1, ``˧˥`` 2, ``˨˩˦`` / ``˨˩`` 3, ``˥˩`` 4, a
    single other level such as ``˩`` or ``˧`` the neutral tone 5), Chao digits (``a55``,
    ``a214``) or one pinyin tone digit (``a4``). The onset maps to the initial (table
    :data:`IPA_ONSETS`; ``ʔ`` is the zero initial; a palatalised ``pʲ`` or labialised ``kʷ``
    onset brings the medial j/w with it), the rest to the final (table :data:`IPA_RHYMES`),
    e.g. ``tɕ j a˥ n`` → j + ian, ``w o˨˩˦`` → uo, ``ʂ ʐ̩˥˩`` / ``ʂ ɻ̩`` → sh + iii, ``ts ɹ̩`` /
    ``ts z̩`` → z + ii, ``ʐ̩˥˩`` alone (日 in MFA) → r + iii, ``ʔ o˥˩ ɻ`` → er. A bare ``o``
    is ``o`` after b/p/m/f and ``e`` (ɤ) elsewhere, as MFA writes 个 ``k o˥˩``; ``o ŋ`` is
    ``eng`` and ``u ŋ`` is ``ong``. An r-coloured syllable (coda ``ɻ``) is its final followed
    by an ``er`` unit over the ``ɻ`` phone, in the neutral tone. The initial keeps the onset's
    times; the final spans the rest of the syllable.

    ``phone_set="auto"`` (the default) chooses pinyin when every label of the tier is spelled
    in pinyin letters with at most one tone digit, IPA otherwise.

English
    ARPAbet with stress digits (MFA ``english_us_arpa``, CMUdict): the digit is dropped, case is
    ignored, and the TIMIT-style variants AX AXR IX UX EL EM EN NX ENG DX HV Q map to AH ER IH
    UW L M N N NG T HH HH. MFA ``english_mfa`` / ``english_us_mfa`` IPA phones map to ARPAbet by
    :data:`IPA_TO_ARPABET` (after removing tie bars; if a phone is not listed, its length,
    aspiration, palatalisation, labialisation, dental, syllabic and nasal marks are dropped and
    it is looked up again). Flaps ``ɾ`` are T (as CMUdict writes "butter"), a nasal flap ``ɾ̃``
    is N, the glottal stop ``ʔ`` is HH (no oral articulation of its own).

Anything else raises :class:`~unitsel.errors.AlignmentError` naming the file, tier, interval
(1-based) and the label.
"""

from __future__ import annotations

import bisect
import itertools
import re
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from unitsel.alignment.base import is_silence
from unitsel.errors import AlignmentError, TextError
from unitsel.text.durations import DurationModel
from unitsel.text.inventory import SIL, ZH_FINALS, ZH_INITIALS, Language, UnitKind, get_language
from unitsel.text.pinyin import parse_syllable
from unitsel.text.utterance import TimedUnit, Utterance, Word

#: Intervals closer than this (seconds) are treated as touching; overlaps up to it are snapped.
TIME_TOLERANCE = 1e-6

PHONE_SETS = ("auto", "pinyin", "ipa")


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
        Mandarin label convention (see the module docstring); ignored for English, whose
        ARPAbet and IPA labels are told apart per label.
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
        convert = _pinyin_run if phone_set == "pinyin" else _ipa_run
    else:
        convert = _english_run
    word_of = _word_index(words)
    for (silent, _), run in itertools.groupby(
        phones, key=lambda p: (is_silence(p.label), None if is_silence(p.label) else word_of(p))
    ):
        run = list(run)
        if silent:
            _append_silence(units, inventory, run[0].start, run[-1].end)
        else:
            units.extend(convert(run, inventory, path, tier))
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


def unit_label(unit: TimedUnit) -> str:
    """The label a writer puts in a file for ``unit``: Mandarin finals carry their tone digit
    (``iii4``, ``uei2``), everything else is the unit label (``zh``, ``AH``, ``sil``)."""
    if unit.kind is UnitKind.FINAL and unit.tone is not None:
        return f"{unit.label}{unit.tone}"
    return unit.label


# --- Mandarin, pinyin -------------------------------------------------------------------------

_PINYIN_RE = re.compile(r"^([a-zü:ê]+)([1-5])?$")
_ZCS = frozenset({"z", "c", "s"})
_RETROFLEX = frozenset({"zh", "ch", "sh", "r"})
_JQX = frozenset({"j", "q", "x", "y"})
_RESPELL = {"ue": "ve", "io": "iou"}


def detect_mandarin_phone_set(labels: Iterable[str]) -> str:
    """``"pinyin"`` if every non-silence label is pinyin letters with at most one tone digit,
    else ``"ipa"``."""
    for label in labels:
        if not is_silence(label) and not _PINYIN_RE.match(label.strip().lower()):
            return "ipa"
    return "pinyin"


def _respell(body: str) -> str:
    body = body.replace("u:", "v").replace("ü", "v").replace("ê", "eh")
    return _RESPELL.get(body, body)


def _final_after(initial: str, body: str, tone: int | None) -> tuple[str, bool] | None:
    """The final (and whether it is r-coloured) that ``body`` spells after ``initial``."""
    spelled = _respell(body)
    if initial in _JQX and spelled.startswith("u"):
        spelled = "v" + spelled[1:]
    if spelled == "i" and initial in _ZCS:
        spelled = "ii"
    elif spelled == "i" and initial in _RETROFLEX:
        spelled = "iii"
    if spelled in ZH_FINALS:
        return spelled, False
    try:
        syllable = parse_syllable(f"{initial}{spelled}{tone or ''}")
    except TextError:
        syllable = None
    if syllable is not None and syllable.initial == initial:
        return syllable.final, syllable.erhua
    if body in ZH_FINALS:
        return body, False
    return None


def _pinyin_run(run: Sequence[PhoneInterval], inventory: Language, path, tier) -> list[TimedUnit]:
    units: list[TimedUnit] = []
    model = DurationModel("zh")
    for phone in run:
        match = _PINYIN_RE.match(phone.label.strip().lower())
        if not match:
            raise _error(_unknown_pinyin(phone.label), phone, path, tier)
        body, digit = match.group(1), match.group(2)
        tone = int(digit) if digit else None
        if digit is None and body in ZH_INITIALS:
            units.append(Utterance.make_unit(inventory, body, phone.start, phone.end))
            continue
        after_initial = units and units[-1].kind is UnitKind.INITIAL
        if after_initial:
            found = _final_after(units[-1].label, body, tone)
            if found is None:
                raise _error(f"{phone.label!r} is not a Mandarin final after the initial "
                             f"{units[-1].label!r} before it; expected a final with a tone "
                             "digit such as e4, ong1, ui4", phone, path, tier)
            final, erhua = found
            units.extend(_final_units(inventory, model, final, erhua, tone, phone))
            continue
        spelled = _respell(body)
        if spelled in ZH_FINALS:
            units.append(Utterance.make_unit(inventory, spelled, phone.start, phone.end, tone))
            continue
        try:
            syllable = parse_syllable(f"{spelled}{digit or ''}")
        except TextError:
            raise _error(_unknown_pinyin(phone.label), phone, path, tier) from None
        labels = syllable.units()
        spans = model.split(labels, phone.start, phone.end)
        for k, (label, (a, b)) in enumerate(zip(labels, spans, strict=True)):
            erhua_er = syllable.erhua and k == len(labels) - 1
            unit_tone = _tone_of(inventory, label, tone, erhua_er)
            units.append(Utterance.make_unit(inventory, label, a, b, unit_tone))
    return units


def _tone_of(inventory: Language, label: str, tone: int | None, erhua_er: bool) -> int | None:
    if inventory.info(label).kind is not UnitKind.FINAL:
        return None
    if erhua_er:
        return None if tone is None else 5
    return tone


def _final_units(inventory: Language, model: DurationModel, final: str, erhua: bool,
                 tone: int | None, phone: PhoneInterval) -> list[TimedUnit]:
    if not erhua:
        return [Utterance.make_unit(inventory, final, phone.start, phone.end, tone)]
    (a0, a1), (b0, b1) = model.split([final, "er"], phone.start, phone.end)
    return [Utterance.make_unit(inventory, final, a0, a1, tone),
            Utterance.make_unit(inventory, "er", b0, b1, None if tone is None else 5)]


def _unknown_pinyin(label: str) -> str:
    return (f"unknown Mandarin phone label {label!r}: expected a pinyin initial (b, zh, ...), "
            "a final with a tone digit (e4, ve2, ui4, iii4), a whole syllable (zhong1) or a "
            "silence label (sil, sp, [SIL], empty); MFA IPA phones (tɕ, a˥˩) are read when "
            "the tier uses them")


# --- Mandarin, IPA (MFA) ----------------------------------------------------------------------

#: IPA onset consonant → pinyin initial ("" = zero initial). Tie bars are ignored; a trailing
#: ʲ or ʷ (palatalised / labialised allophones of MFA v3) adds the medial j / w (ɥ after the
#: alveolo-palatals).
IPA_ONSETS: dict[str, str] = {
    "p": "b", "pʰ": "p", "m": "m", "f": "f",
    "t": "d", "tʰ": "t", "n": "n", "l": "l",
    "k": "g", "kʰ": "k", "x": "h", "h": "h",
    "tɕ": "j", "tɕʰ": "q", "ɕ": "x", "ʨ": "j", "ʨʰ": "q",
    "ʈʂ": "zh", "ʈʂʰ": "ch", "tʂ": "zh", "tʂʰ": "ch", "ʂ": "sh", "ʐ": "r", "ɻ": "r",
    "ts": "z", "tsʰ": "c", "ʦ": "z", "ʦʰ": "c", "s": "s",
    "ʔ": "", "ŋ": "",
    "ɲ": "n", "ʎ": "l",  # palatal allophones before i/j
}
_PALATAL_ONSETS = frozenset({"ɲ", "ʎ"})
_ALVEOLO_PALATAL = frozenset({"j", "q", "x"})
_GLIDES = frozenset({"j", "w", "ɥ"})

#: IPA nucleus spellings → the canonical nucleus used in :data:`IPA_RHYMES`.
IPA_NUCLEI: dict[str, str] = {
    "a": "a", "ɑ": "a", "æ": "a", "e": "e", "ɛ": "ɛ", "ə": "ə", "ɤ": "ə", "o": "o", "ɔ": "o",
    "i": "i", "u": "u", "ʊ": "u", "y": "y",
    "ai": "ai", "aj": "ai", "aɪ": "ai", "au": "au", "aw": "au", "aʊ": "au",
    "ei": "ei", "ej": "ei", "eɪ": "ei", "ou": "ou", "ow": "ou", "oʊ": "ou", "əu": "ou",
    "əw": "ou",
    "z̩": "z̩", "ɹ̩": "z̩", "ɿ": "z̩", "ʐ̩": "ʐ̩", "ɻ̩": "ʐ̩", "ʅ": "ʐ̩", "ɨ": "ɨ",
    "m̩": "m̩", "n̩": "n̩", "ŋ̍": "ŋ̍", "ŋ̩": "ŋ̍",
    "ɚ": "er", "ə˞": "er", "ɑ˞": "er",
}
# A coda glide joins the vowel before it into a diphthong nucleus.
_DIPHTHONGS = {("a", "j"): "ai", ("a", "w"): "au", ("e", "j"): "ei", ("ə", "j"): "ei",
               ("o", "w"): "ou", ("ə", "w"): "ou"}
_TONELESS_GLIDE_VOWELS = {"i": "j", "ɪ": "j", "u": "w", "ʊ": "w", "o": "w"}

#: (medial, canonical nucleus, coda) → final. ``"o*"``: ``o`` after b/p/m/f, else ``e``;
#: ``"uo*"``: ``o`` after b/p/m/f, else ``uo``; ``"ɨ*"``: ``ii`` after z/c/s, ``iii`` after
#: zh/ch/sh/r, else ``i``.
IPA_RHYMES: dict[tuple[str, str, str], str] = {
    ("", "a", ""): "a", ("", "a", "n"): "an", ("", "a", "ŋ"): "ang",
    ("", "ai", ""): "ai", ("", "au", ""): "ao",
    ("", "o", ""): "o*", ("", "o", "ŋ"): "eng", ("", "ou", ""): "ou",
    ("", "ə", ""): "e", ("", "ə", "n"): "en", ("", "ə", "ŋ"): "eng",
    ("", "e", ""): "e", ("", "e", "n"): "en", ("", "e", "ŋ"): "eng", ("", "ei", ""): "ei",
    ("", "ɛ", ""): "eh", ("", "er", ""): "er",
    ("", "i", ""): "i", ("", "i", "n"): "in", ("", "i", "ŋ"): "ing",
    ("", "u", ""): "u", ("", "u", "ŋ"): "ong",
    ("", "y", ""): "v", ("", "y", "n"): "vn",
    ("", "z̩", ""): "ii", ("", "ʐ̩", ""): "iii", ("", "ɨ", ""): "ɨ*",
    ("", "m̩", ""): "en", ("", "n̩", ""): "en", ("", "ŋ̍", ""): "eng",
    ("j", "a", ""): "ia", ("j", "a", "n"): "ian", ("j", "e", "n"): "ian",
    ("j", "ɛ", "n"): "ian", ("j", "a", "ŋ"): "iang", ("j", "au", ""): "iao",
    ("j", "e", ""): "ie", ("j", "ɛ", ""): "ie", ("j", "ou", ""): "iou", ("j", "o", ""): "iou",
    ("j", "u", "ŋ"): "iong", ("j", "o", "ŋ"): "iong",
    ("w", "a", ""): "ua", ("w", "ai", ""): "uai", ("w", "a", "n"): "uan",
    ("w", "a", "ŋ"): "uang", ("w", "o", ""): "uo*", ("w", "ə", ""): "uo",
    ("w", "ei", ""): "uei", ("w", "ə", "n"): "uen",
    ("w", "e", "n"): "uen", ("w", "ə", "ŋ"): "ueng", ("w", "o", "ŋ"): "ueng",
    ("ɥ", "e", ""): "ve", ("ɥ", "ɛ", ""): "ve", ("ɥ", "e", "n"): "van",
    ("ɥ", "ɛ", "n"): "van", ("ɥ", "a", "n"): "van", ("ɥ", "ə", "n"): "vn",
    ("ɥ", "u", "ŋ"): "iong",
}
_LABIALS = frozenset({"b", "p", "m", "f"})

_TONE_LETTER_DIGITS = {"˥": "5", "˦": "4", "˧": "3", "˨": "2", "˩": "1"}
_CHAO_TONES = {"55": 1, "5": 1, "44": 1, "35": 2, "24": 2, "25": 2, "34": 2, "214": 3, "213": 3,
               "212": 3, "21": 3, "211": 3, "51": 4, "53": 4, "52": 4, "41": 4, "42": 4}
_IPA_TONE_RE = re.compile(r"^(.*?)([˥˦˧˨˩]+|[0-9]+)$")
_TIE_BARS = ("\u0361", "\u035c")


@dataclass(frozen=True)
class _IpaPhone:
    base: str
    tone: int | None
    phone: PhoneInterval


def _parse_ipa(phone: PhoneInterval) -> _IpaPhone:
    text = unicodedata.normalize("NFC", phone.label.strip())
    for bar in _TIE_BARS:
        text = text.replace(bar, "")
    tone = None
    match = _IPA_TONE_RE.match(text)
    if match and match.group(1):
        marks = match.group(2)
        if marks.isdigit() and len(marks) == 1:
            if "1" <= marks <= "5":
                text, tone = match.group(1), int(marks)
        else:
            contour = "".join(_TONE_LETTER_DIGITS.get(ch, ch) for ch in marks)
            text, tone = match.group(1), _CHAO_TONES.get(contour, 5 if len(contour) == 1 else None)
    return _IpaPhone(text, tone, phone)


def _onset(base: str) -> tuple[str, str] | None:
    """(initial, implied medial) of an onset consonant, or None if ``base`` is not one."""
    medial = "j" if "ʲ" in base else "w" if "ʷ" in base else ""
    core = base.replace("ʲ", "").replace("ʷ", "")  # kʷʰ and kʰʷ both become kʰ
    if core not in IPA_ONSETS:
        return None
    initial = IPA_ONSETS[core]
    if core in _PALATAL_ONSETS:
        medial = "j"
    if medial == "w" and initial in _ALVEOLO_PALATAL:
        medial = "ɥ"
    return initial, medial


def _is_nucleus(p: _IpaPhone) -> bool:
    return p.base in IPA_NUCLEI


def _ipa_run(run: Sequence[PhoneInterval], inventory: Language, path, tier) -> list[TimedUnit]:
    phones = [_parse_ipa(p) for p in run]
    for p in phones:
        if not (_is_nucleus(p) or p.base in _GLIDES or _onset(p.base) is not None):
            raise _error(
                f"unknown Mandarin phone label {p.phone.label!r}: expected an MFA IPA phone "
                "(consonants such as tɕ tɕʰ ɕ ʈʂ ʂ ʐ ts s p pʰ t k x m n l ŋ ʔ, glides j w ɥ, "
                "vowels such as a e ə o i u y z̩ ʐ̩ with tone marks like a˥˩) or pinyin "
                "(zh, e4) throughout the tier", p.phone, path, tier)
    units: list[TimedUnit] = []
    model = DurationModel("zh")
    n = len(phones)
    i = 0

    def vowel_or_glide_at(k: int) -> bool:
        return k < n and (_is_nucleus(phones[k]) or phones[k].base in _GLIDES)

    while i < n:
        first = i
        onset = None
        if not _is_nucleus(phones[i]) and phones[i].base not in _GLIDES:
            if not vowel_or_glide_at(i + 1):
                raise _error(
                    f"the consonant {phones[i].phone.label!r} is not followed by a vowel, so it "
                    "does not start a Mandarin syllable", phones[i].phone, path, tier)
            onset = phones[i]
            i += 1
        medial = None
        if phones[i].base in _GLIDES:
            if not (i + 1 < n and _is_nucleus(phones[i + 1])):
                raise _error(f"the glide {phones[i].phone.label!r} is not followed by a vowel",
                             phones[i].phone, path, tier)
            medial = phones[i]
            i += 1
        nucleus = phones[i]
        i += 1
        coda = ""
        coda_phone = None
        if i < n:
            b = phones[i].base
            if b == "ŋ" and not vowel_or_glide_at(i + 1):
                coda, coda_phone = "ŋ", phones[i]
            elif b == "n" and not (i + 1 < n and _is_nucleus(phones[i + 1])):
                # before a glide n is taken as a coda: "a n w o" is an wo, not a nuo (about
                # twice as frequent in Mandarin text); a words tier settles it between words
                coda, coda_phone = "n", phones[i]
            elif b in ("j", "w") and not (i + 1 < n and _is_nucleus(phones[i + 1])):
                coda, coda_phone = b, phones[i]
            elif (b in _TONELESS_GLIDE_VOWELS and phones[i].tone is None
                  and nucleus.tone is not None):
                coda, coda_phone = _TONELESS_GLIDE_VOWELS[b], phones[i]
            if coda_phone is not None:
                i += 1
        rhotic = None
        if i < n and phones[i].base == "ɻ" and not vowel_or_glide_at(i + 1):
            rhotic = phones[i]
            i += 1
        units.extend(_ipa_syllable(inventory, model, onset, medial, nucleus, coda, rhotic,
                                   phones[first:i], path, tier))
    return units


def _ipa_syllable(inventory: Language, model: DurationModel, onset: _IpaPhone | None,
                  medial: _IpaPhone | None, nucleus: _IpaPhone, coda: str,
                  rhotic: _IpaPhone | None, syllable: Sequence[_IpaPhone], path,
                  tier) -> list[TimedUnit]:
    initial, implied = ("", "") if onset is None else _onset(onset.base) or ("", "")
    vowel = IPA_NUCLEI[nucleus.base]
    glide = medial.base if medial is not None else implied
    if medial is None and (
        (implied in ("j", "ɥ") and vowel in ("i", "y")) or (implied == "w" and vowel == "u")
    ):
        glide = ""
    if (vowel, coda) in _DIPHTHONGS:
        vowel, coda = _DIPHTHONGS[vowel, coda], ""
    spelled = " ".join(p.phone.label for p in syllable)
    first, last = syllable[0].phone, syllable[-1].phone
    if first.line is not None:
        where = (f"lines {first.line}–{last.line}" if first.line != last.line
                 else f"line {first.line}")
    else:
        where = (f"intervals {first.number}–{last.number}" if first.number != last.number
                 else f"interval {first.number}")
    final = IPA_RHYMES.get((glide, vowel, coda))
    if final is None:
        raise _error(f"the phones {spelled!r} ({where}) do not form a Mandarin syllable that "
                     "this reader knows (see IPA_RHYMES in unitsel.alignment.labels)",
                     first, path, tier)
    if final == "o*":
        final = "o" if initial in _LABIALS else "e"
    elif final == "uo*":
        final = "o" if initial in _LABIALS else "uo"
    elif final == "ɨ*":
        final = "ii" if initial in _ZCS else "iii" if initial in _RETROFLEX else "i"
    elif final == "i" and initial in _ZCS:
        final = "ii"
    elif final == "i" and initial in _RETROFLEX:
        final = "iii"
    tone = nucleus.tone
    start, end = first.start, last.end
    final_start = onset.phone.end if onset is not None and initial else start
    final_end = end
    labels_er: list[TimedUnit] = []
    if rhotic is not None:
        if not initial and glide == "" and final in ("e", "o", "er"):
            final = "er"
        else:
            final_end = rhotic.phone.start
            labels_er = [Utterance.make_unit(inventory, "er", rhotic.phone.start, end,
                                             None if tone is None else 5)]
    units: list[TimedUnit] = []
    implied_initial = ""
    if not initial:
        if vowel == "ʐ̩":
            implied_initial = "r"  # 日 as MFA writes it: the syllabic ʐ̩ alone
        elif vowel == "m̩":
            implied_initial = "m"  # 呣: lips closed, as parse_syllable reads "m"
    if implied_initial:
        (a0, a1), (b0, b1) = model.split([implied_initial, final], final_start, final_end)
        units.append(Utterance.make_unit(inventory, implied_initial, a0, a1))
        units.append(Utterance.make_unit(inventory, final, b0, b1, tone))
    else:
        if initial:
            units.append(Utterance.make_unit(inventory, initial, onset.phone.start,
                                             onset.phone.end))
        units.append(Utterance.make_unit(inventory, final, final_start, final_end, tone))
    return units + labels_er


# --- English ----------------------------------------------------------------------------------

_ARPABET_RE = re.compile(r"^([A-Za-z]+)[0-2]?$")

#: TIMIT-style ARPAbet variants → the 39 CMUdict phonemes.
ARPABET_ALIASES = {"AX": "AH", "AXR": "ER", "IX": "IH", "UX": "UW", "EL": "L", "EM": "M",
                   "EN": "N", "NX": "N", "ENG": "NG", "DX": "T", "HV": "HH", "Q": "HH"}

#: MFA ``english_mfa`` / ``english_us_mfa`` IPA phones → ARPAbet.
IPA_TO_ARPABET: dict[str, str] = {
    # consonants
    "b": "B", "c": "K", "ç": "HH", "d": "D", "ɖ": "D", "dʒ": "JH", "ʤ": "JH", "f": "F",
    "ɡ": "G", "g": "G", "ɟ": "G", "h": "HH", "ɦ": "HH", "j": "Y", "k": "K", "kp": "P",
    "l": "L", "ɫ": "L", "ʎ": "L", "m": "M", "ɱ": "M", "n": "N", "ɲ": "N", "ŋ": "NG",
    "p": "P", "ɹ": "R", "r": "R", "ɻ": "R", "s": "S", "ʃ": "SH", "t": "T", "ʈ": "T",
    "tʃ": "CH", "ʧ": "CH", "θ": "TH", "ð": "DH", "v": "V", "ʋ": "V", "w": "W", "ʍ": "W",
    "z": "Z", "ʒ": "ZH", "ɾ": "T", "ɾ̃": "N", "ʔ": "HH",
    # vowels
    "i": "IY", "iː": "IY", "ɪ": "IH", "e": "EY", "eː": "EY", "ej": "EY", "eɪ": "EY",
    "ɛ": "EH", "ɛː": "EH", "æ": "AE", "a": "AA", "aː": "AA", "ɑ": "AA", "ɑː": "AA",
    "ɒ": "AA", "ɒː": "AA", "ɔ": "AO", "ɔː": "AO", "ɔj": "OY", "ɔɪ": "OY", "o": "OW",
    "oː": "OW", "ow": "OW", "oʊ": "OW", "əw": "OW", "əʊ": "OW", "ʊ": "UH", "u": "UW",
    "uː": "UW", "ʉ": "UW", "ʉː": "UW", "ə": "AH", "ɐ": "AH", "ʌ": "AH", "ɚ": "ER", "ɝ": "ER",
    "ɜ": "ER", "ɜː": "ER", "ɜ˞": "ER", "aj": "AY", "aɪ": "AY", "aw": "AW", "aʊ": "AW",
}
# Marks dropped when a phone is not in the table as written.
_ENGLISH_MODIFIERS = ("ː", "ˑ", "ʰ", "ʲ", "ʷ", "\u032a", "\u0329", "\u030d", "\u0303", "\u0325",
                      "\u02de")


def english_phone(label: str, inventory: Language | None = None) -> str | None:
    """The ARPAbet unit for an English ARPAbet or IPA phone label, or None if unknown."""
    inventory = inventory or get_language("en")
    text = unicodedata.normalize("NFC", label.strip())
    for bar in _TIE_BARS:
        text = text.replace(bar, "")
    match = _ARPABET_RE.match(text)
    if match:
        arpa = match.group(1).upper()
        arpa = ARPABET_ALIASES.get(arpa, arpa)
        if arpa in inventory:
            return arpa
    if text in IPA_TO_ARPABET:
        return IPA_TO_ARPABET[text]
    bare = text
    for mark in _ENGLISH_MODIFIERS:
        bare = bare.replace(mark, "")
    return IPA_TO_ARPABET.get(bare)


def _english_run(run: Sequence[PhoneInterval], inventory: Language, path,
                 tier) -> list[TimedUnit]:
    units = []
    for phone in run:
        arpa = english_phone(phone.label, inventory)
        if arpa is None:
            raise _error(
                f"unknown English phone label {phone.label!r}: expected ARPAbet (AH0, T, "
                "CMUdict style), an MFA IPA phone (ə, tʰ, ɹ) or a silence label (sil, sp, "
                "spn, empty)", phone, path, tier)
        units.append(Utterance.make_unit(inventory, arpa, phone.start, phone.end))
    return units


__all__ = [
    "ARPABET_ALIASES",
    "IPA_NUCLEI",
    "IPA_ONSETS",
    "IPA_RHYMES",
    "IPA_TO_ARPABET",
    "PHONE_SETS",
    "TIME_TOLERANCE",
    "PhoneInterval",
    "assign_words",
    "check_intervals",
    "detect_mandarin_phone_set",
    "english_phone",
    "fill_gaps",
    "phones_to_units",
    "unit_label",
]
