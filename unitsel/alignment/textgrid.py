"""Praat TextGrid alignments (MFA, charsiu, hand labels) (DESIGN.md §3).

Reading
    Long and short text formats, UTF-8 or UTF-16 (with or without a byte-order mark), parsed
    by praatio's TextGrid parser in file order so that the order of intervals can be checked.
    The phone tier is the interval tier named ``phones`` (case-insensitive; MFA's
    multi-speaker ``NAME - phones`` too), else the only interval tier; with several speakers
    (MFA's ``KY25A - phones``, ``IVR - phones``, ...) the ``speaker`` chooses (``--speaker``;
    the error lists them), and ``phone_tier`` names any tier (``--tier``). A tier named
    ``words`` (or the speaker's ``NAME - words``), if any, gives :attr:`Utterance.words`
    (its silence intervals are not words) and each unit's ``word`` is the word holding the
    unit's midpoint. Labels are
    mapped by :mod:`unitsel.alignment.intervals` (pinyin or MFA IPA for Mandarin, ARPAbet or
    MFA IPA for English). Gaps between intervals, and from the tier's start to the first interval
    and from the last interval to the tier's end, are silence. Intervals out of order or
    overlapping, negative times, zero-length phones, unknown labels and a missing tier raise
    :class:`~unitsel.errors.AlignmentError` naming the file, tier and interval (1-based).

Writing
    A long-format UTF-8 TextGrid from the first to the last unit, with a ``words`` tier (the
    utterance's words that have a duration; the gaps are empty intervals) and a ``phones`` tier
    of unit labels, Mandarin finals with their tone digit (``iii4``, ``uei2``) and silence as
    ``sil``. Reading it back gives the same units, tones and times (round trip). Gaps between
    units come back as ``sil`` units; word pronunciations are not stored.
"""

from __future__ import annotations

import codecs
import re
from decimal import Decimal
from pathlib import Path
from typing import Literal

from praatio.data_classes.interval_tier import IntervalTier
from praatio.data_classes.textgrid import Textgrid
from praatio.utilities import textgrid_io

from unitsel.alignment.base import AlignmentFormat
from unitsel.alignment.intervals import PhoneInterval, check_intervals, fill_gaps, phones_to_units
from unitsel.errors import AlignmentError
from unitsel.text.inventory import get_language
from unitsel.text.phone_labels import is_silence, unit_label
from unitsel.text.phones_zh import PHONE_SETS
from unitsel.text.utterance import Utterance, Word

PHONE_TIER = "phones"
WORD_TIER = "words"
_INTERVAL_TIER = "IntervalTier"


class TextGridFormat(AlignmentFormat):
    """Praat TextGrid (``.TextGrid``).

    Parameters
    ----------
    phone_tier, word_tier : str, optional
        Tier names to use instead of the automatic choice (case-insensitive).
    speaker : str, optional
        In an MFA multi-speaker TextGrid, the speaker whose ``SPEAKER - phones`` and
        ``SPEAKER - words`` tiers to read (case-insensitive).
    phone_set : {"auto", "pinyin", "ipa"}
        Mandarin label convention (see :mod:`unitsel.text.phones_zh`).
    text_format : {"long", "short"}
        Praat text format that :meth:`write` produces.
    """

    name = "textgrid"
    suffixes = (".textgrid",)

    def __init__(self, phone_tier: str | None = None, word_tier: str | None = None,
                 phone_set: str = "auto", text_format: Literal["long", "short"] = "long",
                 speaker: str | None = None):
        if phone_set not in PHONE_SETS:
            raise ValueError(f"unknown phone set {phone_set!r}: use one of {', '.join(PHONE_SETS)}")
        if text_format not in ("long", "short"):
            raise ValueError(f"text_format must be 'long' or 'short', not {text_format!r}")
        self.phone_tier = phone_tier
        self.word_tier = word_tier
        self.speaker = speaker
        self.phone_set = phone_set
        self.text_format = text_format

    def sniff(self, path: Path, head: bytes) -> bool:
        if path.suffix.lower() in self.suffixes:
            return True
        text = _decode(head, path, strict=False)
        return ("ooTextFile" in text and "TextGrid" in text) or text.startswith("ooBinaryFile")

    def read(self, path: Path, language: str) -> Utterance:
        """Read a TextGrid into an :class:`Utterance` (see the module docstring).

        Raises
        ------
        AlignmentError
            Naming the file, and where it applies the tier and the interval at fault.
        """
        path = Path(path)
        source = str(path)
        inventory = get_language(language)
        tiers = _parse_tiers(path)
        interval_tiers = [t for t in tiers if t["class"] == _INTERVAL_TIER]
        phone_tier = _choose_phone_tier(interval_tiers, tiers, self.phone_tier, source,
                                        self.speaker)
        word_tier = _choose_word_tier(interval_tiers, phone_tier, self.word_tier, source)

        words: list[Word] = []
        if word_tier is not None:
            checked = check_intervals(_intervals(word_tier, source), source, word_tier["name"])
            words = [Word(w.label.strip(), w.start, w.end) for w in checked
                     if not is_silence(w.label)]

        name = phone_tier["name"]
        phones = check_intervals(_intervals(phone_tier, source), source, name)
        if not phones:
            raise AlignmentError("the tier has no intervals", source, name)
        phones = fill_gaps(phones, min(phone_tier["xmin"], phones[0].start),
                           max(phone_tier["xmax"], phones[-1].end))
        units = phones_to_units(phones, inventory.code, source, name, self.phone_set, words)
        return Utterance(inventory.code, tuple(units), tuple(words), source)

    def write(self, utterance: Utterance, path: Path) -> None:
        """Write ``utterance`` as a TextGrid with ``words`` and ``phones`` tiers.

        Raises
        ------
        AlignmentError
            For an utterance without units, a unit of zero duration (a TextGrid interval must
            have one), overlapping units or overlapping words.
        """
        write_textgrid(utterance, path, self.text_format)


def write_textgrid(utterance: Utterance, path: str | Path,
                   text_format: Literal["long", "short"] = "long") -> None:
    """Write ``utterance`` to ``path`` as a Praat TextGrid (see :class:`TextGridFormat`)."""
    path = Path(path)
    source = str(path)
    if not utterance.units:
        raise AlignmentError("the utterance has no units to write", source)
    entries = []
    previous_end = None
    for n, unit in enumerate(utterance.units, start=1):
        if not unit.end > unit.start:
            raise AlignmentError(
                f"unit {n} ({unit.label}) has no duration ({unit.start:g}–{unit.end:g} s); a "
                "TextGrid interval needs one: write JSON instead", source, PHONE_TIER)
        if previous_end is not None and unit.start < previous_end:
            raise AlignmentError(
                f"unit {n} ({unit.label}) starts at {unit.start:g} s, before unit {n - 1} ends "
                f"({previous_end:g} s)", source, PHONE_TIER)
        entries.append((unit.start, unit.end, unit_label(unit)))
        previous_end = unit.end
    xmin, xmax = utterance.units[0].start, previous_end

    word_entries = []
    previous_end = xmin
    for n, word in enumerate(utterance.words, start=1):
        if not word.end > word.start:
            continue  # a word without a duration has no interval
        if word.start < previous_end or word.end > xmax or not word.text.strip():
            raise AlignmentError(
                f"word {n} ({word.text!r}, {word.start:g}–{word.end:g} s) is empty, overlaps "
                "the word before it or lies outside the units", source, WORD_TIER)
        word_entries.append((word.start, word.end, word.text))
        previous_end = word.end

    grid = Textgrid(xmin, xmax)
    if utterance.words:
        grid.addTier(IntervalTier(WORD_TIER, word_entries, xmin, xmax))
    grid.addTier(IntervalTier(PHONE_TIER, entries, xmin, xmax))
    try:
        grid.save(source, format=f"{text_format}_textgrid", includeBlankSpaces=True,
                  minimumIntervalLength=None, reportingMode="error")
        text = path.read_text(encoding="utf-8")
        fixed = _fixed_point(text)
        if fixed != text:
            path.write_text(fixed, encoding="utf-8")
    except OSError as error:
        raise AlignmentError(f"cannot write the file: {error.strerror or error}", source) from None


_EXPONENT_RE = re.compile(
    r"^(\s*(?:(?:xmin|xmax|number)\s*=\s*)?)([-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+)(\s*)$",
    re.MULTILINE)


def _fixed_point(text: str) -> str:
    """Times written as ``2.5e-05`` rewritten as ``0.000025`` (exactly the same number):
    praatio's long-format parser, and some other tools, read only fixed-point times."""
    return _EXPONENT_RE.sub(
        lambda m: f"{m.group(1)}{format(Decimal(m.group(2)), 'f')}{m.group(3)}", text)


# --- reading helpers --------------------------------------------------------------------------

def _decode(raw: bytes, path: Path, strict: bool = True) -> str:
    """Text of a TextGrid file: UTF-16 (byte-order mark, or NUL bytes) or UTF-8."""
    errors = "strict" if strict else "ignore"
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        encoding = "utf-16"
    elif raw.startswith(codecs.BOM_UTF8):
        encoding = "utf-8-sig"
    elif b"\x00" in raw[:64]:
        head = raw[:64]
        encoding = "utf-16-le" if head[1::2].count(0) > head[0::2].count(0) else "utf-16-be"
    else:
        encoding = "utf-8"
    try:
        return raw.decode(encoding, errors=errors)
    except UnicodeDecodeError as error:
        raise AlignmentError(
            f"the file is not UTF-8 or UTF-16 text (byte {error.start}); save it from Praat as a "
            "text file, or re-encode it as UTF-8", str(path)) from None


def _parse_tiers(path: Path) -> list[dict]:
    source = str(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise AlignmentError(f"cannot read the file: {error.strerror or error}", source) from None
    text = _fixed_point(_decode(raw, path))
    if text.startswith("ooBinaryFile"):
        raise AlignmentError("this is a binary TextGrid; save it from Praat as a text file "
                             "(Save as text file...)", source)
    if "ooTextFile" not in text[:200] or "TextGrid" not in text[:200]:
        raise AlignmentError("not a Praat TextGrid (the header 'File type = \"ooTextFile\"' / "
                             "'Object class = \"TextGrid\"' is missing)", source)
    truncated = _truncation(text)
    if truncated is not None:
        message, tier, interval = truncated
        raise AlignmentError(f"{message}: the file is truncated; write or copy it again, whole",
                             source, tier, interval)
    try:
        parsed = textgrid_io.parseTextgridStr(text, includeEmptyIntervals=True)
    except Exception as error:  # praatio raises several types for malformed files
        raise AlignmentError(f"cannot parse the TextGrid ({type(error).__name__}: {error}); "
                             "check that it is a complete Praat text file", source) from None
    negative = _negative_time_in_long_format(text)
    if negative is not None:
        tier_index, interval = negative
        names = [t["name"] for t in parsed["tiers"]]
        tier = names[tier_index - 1] if 0 < tier_index <= len(names) else None
        raise AlignmentError("negative time; times are seconds from the start of the recording",
                             source, tier, interval)
    return parsed["tiers"]


_TOKEN_RE = re.compile(r'"(?:[^"]|"")*"|\S+')
_HEADER_RE = re.compile(r'Object\s+class\s*=\s*"TextGrid"')
_LONG_TIERS_RE = re.compile(r"^\s*size\s*=\s*(\d+)\s*$")
_LONG_ITEM_RE = re.compile(r"^\s*item\s*\[\s*\d+\s*\]\s*:")
_LONG_NAME_RE = re.compile(r'^\s*name\s*=\s*"(.*)"\s*$')
_LONG_SIZE_RE = re.compile(r"^\s*(intervals|points)\s*:\s*size\s*=\s*(\d+)")
_LONG_ENTRY_RE = re.compile(r"^\s*(?:text|mark)\s*=")
_LONG_LAYOUT_RE = re.compile(r"^\s*item\s*\[\s*\]\s*:", re.MULTILINE)


def _tiers(n: int) -> str:
    return f"{n} tier{'' if n == 1 else 's'}"


def _truncation(text: str) -> tuple[str, str | None, int | None] | None:
    """``(message, tier name, first missing interval)`` when a TextGrid ends before the tiers
    and intervals it declares (praatio fills a short-format file's missing end with one empty
    interval, and fails on a long-format one with an IndexError), else None. A file that ends
    inside a label (an odd number of quotes: Praat doubles a quote inside a label) lacks that
    label's interval."""
    unclosed = text.count('"') % 2 == 1
    if _LONG_LAYOUT_RE.search(text):
        return _long_truncation(text, unclosed)
    header = _HEADER_RE.search(text)
    tokens = _TOKEN_RE.findall(text[header.end():] if header else text)
    if unclosed and tokens and tokens[-1].startswith('"'):
        tokens.pop()  # the cut label
    if len(tokens) < 3 or tokens[2] != "<exists>":
        return None  # <absent> tiers, or not a layout this check knows
    try:
        declared = int(tokens[3])
    except (IndexError, ValueError):
        return ("the file ends before its number of tiers", None, None)
    at = 4
    for number in range(1, declared + 1):
        if at + 5 > len(tokens):
            return (f"the file declares {_tiers(declared)} and ends inside tier {number}",
                    None, None)
        kind, name = tokens[at].strip('"'), tokens[at + 1].strip('"')
        try:
            size = int(tokens[at + 4])
        except ValueError:
            return None  # not the short layout: praatio's own message
        width = 3 if kind == _INTERVAL_TIER else 2
        found = min(size, (len(tokens) - at - 5) // width)
        if found < size:
            what = "intervals" if width == 3 else "points"
            return (f"the file ends after {found} of the tier's {size} {what}", name, found + 1)
        at += 5 + width * size
    return None


def _long_truncation(text: str, unclosed: bool) -> tuple[str, str | None, int | None] | None:
    """:func:`_truncation` of a long-format TextGrid (one ``key = value`` a line);
    ``unclosed``: the file ends inside its last label."""
    declared = None
    tiers: list[list] = []  # [name, declared entries, entries with their text]
    for line in text.splitlines():
        if _LONG_ITEM_RE.match(line):
            tiers.append([None, None, 0])
        elif not tiers:
            if declared is None and (m := _LONG_TIERS_RE.match(line)):
                declared = int(m.group(1))
        elif tiers[-1][0] is None and (m := _LONG_NAME_RE.match(line)):
            tiers[-1][0] = m.group(1)
        elif tiers[-1][1] is None and (m := _LONG_SIZE_RE.match(line)):
            tiers[-1][1] = (m.group(1), int(m.group(2)))
        elif _LONG_ENTRY_RE.match(line):
            tiers[-1][2] += 1
    if unclosed and tiers and tiers[-1][2]:
        tiers[-1][2] -= 1  # the last label is cut
    for name, size, found in tiers:
        if size is not None and found < size[1]:
            return (f"the file ends after {found} of the tier's {size[1]} {size[0]}", name,
                    found + 1)
    if declared is not None and len(tiers) < declared:
        return (f"the file declares {_tiers(declared)} and holds {len(tiers)}", None, None)
    return None


_ITEM_RE = re.compile(r"^\s*item\s*\[(\d+)\]")
_INTERVAL_RE = re.compile(r"^\s*intervals\s*\[(\d+)\]")
_NEGATIVE_RE = re.compile(r"^\s*(?:xmin|xmax)\s*=\s*-\s*([0-9.eE+-]+)")


def _negative_time_in_long_format(text: str) -> tuple[int, int | None] | None:
    """(tier number, interval number) of the first negative time in a long-format TextGrid.

    praatio's long-format parser drops the minus sign, so the check is made on the text.
    """
    if "item [" not in text and "item[" not in text:
        return None
    item, interval = 0, None
    for line in text.splitlines():
        if m := _ITEM_RE.match(line):
            item, interval = int(m.group(1)), None
        elif m := _INTERVAL_RE.match(line):
            interval = int(m.group(1))
        elif (m := _NEGATIVE_RE.match(line)) and item:
            try:
                value = float(m.group(1))
            except ValueError:
                continue
            if value > 0:
                return item, interval
    return None


def _intervals(tier: dict, source: str) -> list[PhoneInterval]:
    intervals = []
    for number, (start, end, label) in enumerate(tier["entries"], start=1):
        try:
            t0, t1 = float(start), float(end)
        except (TypeError, ValueError):
            raise AlignmentError(f"the times {start!r}, {end!r} are not numbers", source,
                                 tier["name"], number) from None
        intervals.append(PhoneInterval(str(label), t0, t1, number))
    return intervals


def _tier_list(tiers: list[dict]) -> str:
    return ", ".join(f"{t['name']!r} ({'interval' if t['class'] == _INTERVAL_TIER else 'point'})"
                     for t in tiers) or "none"


def _matches(name: str, wanted: str) -> bool:
    name = name.strip().lower()
    return name == wanted or re.fullmatch(rf".+\s-\s{wanted}", name) is not None


def speakers(tiers: list[dict]) -> list[str]:
    """Speakers of an MFA multi-speaker TextGrid: the NAME of each ``NAME - phones`` tier."""
    found = []
    for tier in tiers:
        m = re.fullmatch(rf"(.+?)\s-\s{PHONE_TIER}", tier["name"].strip(), re.IGNORECASE)
        if m and tier["class"] == _INTERVAL_TIER:
            found.append(m.group(1))
    return found


def _choose_phone_tier(interval_tiers: list[dict], tiers: list[dict], wanted: str | None,
                       source: str, speaker: str | None = None) -> dict:
    if wanted is not None:
        found = [t for t in interval_tiers if t["name"].strip().lower() == wanted.lower()]
        if not found:
            raise AlignmentError(f"no interval tier named {wanted!r}; the file has the tiers "
                                 f"{_tier_list(tiers)}", source, wanted)
        return found[0]
    names = speakers(interval_tiers)
    if speaker is not None:
        tier_name = f"{speaker.strip()} - {PHONE_TIER}".lower()
        found = [t for t in interval_tiers if t["name"].strip().lower() == tier_name]
        if not found:
            listed = ", ".join(repr(n) for n in names) or "none (no 'NAME - phones' tiers)"
            raise AlignmentError(f"no speaker {speaker!r}; the speakers are {listed}", source)
        return found[0]
    named = [t for t in interval_tiers if _matches(t["name"], PHONE_TIER)]
    if len(named) == 1:
        return named[0]
    if len(named) > 1:
        raise AlignmentError(
            f"several speakers ({', '.join(repr(n) for n in names)}); one utterance has one "
            "speaker: choose one with --speaker NAME (Python: speaker=NAME), or a tier with "
            "--tier NAME", source, PHONE_TIER)
    if len(interval_tiers) == 1:
        return interval_tiers[0]
    raise AlignmentError(
        f"no tier named {PHONE_TIER!r} and not exactly one interval tier (the file has "
        f"{_tier_list(tiers)}); rename the tier with the phone labels to {PHONE_TIER!r}, or "
        "choose it with --tier NAME (Python: phone_tier=NAME)",
        source, PHONE_TIER)


def _choose_word_tier(interval_tiers: list[dict], phone_tier: dict, wanted: str | None,
                      source: str) -> dict | None:
    others = [t for t in interval_tiers if t is not phone_tier]
    if wanted is not None:
        found = [t for t in others if t["name"].strip().lower() == wanted.lower()]
        if not found:
            raise AlignmentError(f"no interval tier named {wanted!r}; the file has the tiers "
                                 f"{_tier_list(interval_tiers)}", source, wanted)
        return found[0]
    phone_name = phone_tier["name"].strip().lower()
    if phone_name.endswith(f"- {PHONE_TIER}"):  # MFA multi-speaker: "NAME - phones"
        speaker = phone_name[: -len(PHONE_TIER)]
        same = [t for t in others if t["name"].strip().lower() == f"{speaker}{WORD_TIER}"]
        if same:
            return same[0]
    named = [t for t in others if _matches(t["name"], WORD_TIER)]
    return named[0] if len(named) == 1 else None


__all__ = ["PHONE_TIER", "WORD_TIER", "TextGridFormat", "speakers", "write_textgrid"]
