"""The unitsel JSON form of an utterance (``.json``) (DESIGN.md §3).

This is the form that :meth:`unitsel.Utterance.to_dict` produces, that ``unitsel units
--format json`` prints, and that every alignment input can be converted to. One object, UTF-8::

    {
      "format": "unitsel-utterance",
      "version": 1,
      "language": "zh",
      "units": [
        {"label": "sil", "start": 0.0, "end": 0.5},
        {"label": "j", "start": 0.5, "end": 0.59, "word": 0},
        {"label": "ing", "start": 0.59, "end": 0.8, "tone": 1, "word": 0},
        {"label": "sil", "start": 0.8, "end": 1.1}
      ],
      "words": [
        {"text": "经", "start": 0.5, "end": 0.8, "pronunciation": "jing1"}
      ]
    }

Fields
    ``format``
        Always ``"unitsel-utterance"``.
    ``version``
        ``1``.
    ``language``
        ``"zh"`` (Mandarin initials and finals) or ``"en"`` (ARPAbet); optional, the language
        asked for when reading otherwise. A file whose language differs from the one asked
        for is an error.
    ``units``
        The timed units in time order, at least one. Each has ``label`` — a unit of the
        language's inventory (``unitsel.text.inventory``: Mandarin ``zh``, ``iii``,
        ``uei``, ``v`` for ü, ``ii`` for the -i after z/c/s, ``iii`` after zh/ch/sh/r; English
        ``AH`` without stress digits; ``sil`` for silence) — and ``start`` and ``end`` in
        seconds (numbers, ``0 <= start <= end``; a unit starts no earlier than the previous one
        ends, up to 1 µs). Optional: ``tone``, 1–5 (5 = neutral), only on Mandarin finals;
        ``word``, the index (from 0) into ``words`` of the word the unit belongs to. Derived
        from the labels, written by ``unitsel units --format json`` (times then rounded to the
        microsecond) and checked when present: ``kind`` (``initial``, ``final``, ...),
        ``viseme`` (the static viseme class id), ``viseme_name`` and ``context``, the labels at
        ``"-2"``, ``"-1"``, ``"+1"``, ``"+2"`` (``sil`` past the edges).
    ``words``
        Optional list of words (for Mandarin, a word or a character), each with ``text``,
        ``start``, ``end`` (seconds, ``start <= end``) and an optional ``pronunciation``
        string (``"ni3 hao3"``, ``"HH AH0 L OW1"``).

No other keys are allowed (a misspelt key is an error, not silently ignored). Reading checks
everything and raises :class:`~unitsel.errors.AlignmentError` naming the file and the unit or
word (index from 0, as in the file) at fault. Writing produces exactly this form (indented), so
reading a written file gives the same utterance.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from unitsel.alignment.base import AlignmentFormat
from unitsel.alignment.intervals import TIME_TOLERANCE
from unitsel.errors import AlignmentError
from unitsel.text.inventory import LANGUAGES, UnitKind, get_language
from unitsel.text.utterance import TimedUnit, Utterance, Word

FORMAT_NAME = "unitsel-utterance"
VERSION = 1

_TOP_KEYS = {"format", "version", "language", "units", "words"}
_UNIT_KEYS = {"label", "start", "end", "tone", "word"}
#: Unit keys derived from the labels (``Utterance.to_dict(details=True)``), checked on reading.
_DERIVED_KEYS = {"kind", "viseme", "viseme_name", "context"}
_WORD_KEYS = {"text", "start", "end", "pronunciation"}


class JsonFormat(AlignmentFormat):
    """The documented unitsel JSON form (see the module docstring)."""

    name = "json"
    suffixes = (".json",)

    def sniff(self, path: Path, head: bytes) -> bool:
        if path.suffix.lower() in self.suffixes:
            return True
        return head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{") and FORMAT_NAME.encode() in head

    def read(self, path: Path, language: str) -> Utterance:
        """Read and validate a unitsel JSON utterance.

        Raises
        ------
        AlignmentError
            For a file that is not JSON, or any field that does not follow the documented form,
            naming the unit or word index.
        """
        path = Path(path)
        source = str(path)
        inventory = get_language(language)
        try:
            data = json.loads(path.read_bytes().decode("utf-8-sig"))
        except OSError as error:
            raise AlignmentError(f"cannot read the file: {error.strerror or error}",
                                 source) from None
        except UnicodeDecodeError as error:
            raise AlignmentError(f"not UTF-8 text (byte {error.start})", source) from None
        except json.JSONDecodeError as error:
            raise AlignmentError(f"not valid JSON: {error.msg} at line {error.lineno}, column "
                                 f"{error.colno}", source) from None
        return utterance_from_dict(data, inventory.code, source)

    def write(self, utterance: Utterance, path: Path) -> None:
        """Write ``utterance`` in the documented form (UTF-8, indented)."""
        path = Path(path)
        text = json.dumps(utterance.to_dict(), ensure_ascii=False, indent=1)
        try:
            path.write_text(text + "\n", encoding="utf-8")
        except OSError as error:
            raise AlignmentError(f"cannot write the file: {error.strerror or error}",
                                 str(path)) from None


def utterance_from_dict(data: Any, language: str, source: str | None = None) -> Utterance:
    """Validate the documented JSON form (already parsed) and build the :class:`Utterance`.

    Raises
    ------
    AlignmentError
        Naming ``source`` and the unit or word index at fault.
    """

    def fail(message: str) -> AlignmentError:
        return AlignmentError(message, source)

    if not isinstance(data, dict):
        raise fail(f"expected a JSON object with \"format\": \"{FORMAT_NAME}\", found "
                   f"{type(data).__name__}")
    extra = set(data) - _TOP_KEYS
    if extra:
        raise fail(f"unknown key(s) {', '.join(sorted(map(repr, extra)))}; allowed: "
                   f"{', '.join(sorted(_TOP_KEYS))}")
    if data.get("format") != FORMAT_NAME:
        raise fail(f"\"format\" must be \"{FORMAT_NAME}\", found {data.get('format')!r}")
    if data.get("version") != VERSION or isinstance(data.get("version"), bool):
        raise fail(f"\"version\" must be {VERSION}, found {data.get('version')!r}; this unitsel "
                   "reads version 1")
    file_language = data.get("language", language)
    if file_language not in LANGUAGES:
        raise fail(f"\"language\" must be one of {', '.join(map(repr, LANGUAGES))}, found "
                   f"{file_language!r}")
    if file_language != language:
        raise fail(f"the file is in language {file_language!r} but {language!r} was asked for; "
                   f"read it with language {file_language!r}")
    inventory = get_language(language)

    raw_words = data.get("words", [])
    if not isinstance(raw_words, list):
        raise fail("\"words\" must be a list")
    words: list[Word] = []
    for n, item in enumerate(raw_words):
        where = f"word {n}"
        if not isinstance(item, dict):
            raise fail(f"{where} must be an object with \"text\", \"start\", \"end\"")
        extra = set(item) - _WORD_KEYS
        if extra:
            raise fail(f"{where}: unknown key(s) {', '.join(sorted(map(repr, extra)))}; allowed: "
                       f"{', '.join(sorted(_WORD_KEYS))}")
        text = item.get("text")
        if not isinstance(text, str):
            raise fail(f"{where}: \"text\" must be a string, found {text!r}")
        start, end = _times(item, where, fail)
        pronunciation = item.get("pronunciation", "")
        if not isinstance(pronunciation, str):
            raise fail(f"{where}: \"pronunciation\" must be a string, found {pronunciation!r}")
        words.append(Word(text, start, end, pronunciation))

    raw_units = data.get("units")
    if not isinstance(raw_units, list) or not raw_units:
        raise fail("\"units\" must be a non-empty list of {\"label\", \"start\", \"end\"} objects")
    units: list[TimedUnit] = []
    previous_end = None
    for n, item in enumerate(raw_units):
        where = f"unit {n}"
        if not isinstance(item, dict):
            raise fail(f"{where} must be an object with \"label\", \"start\", \"end\"")
        extra = set(item) - _UNIT_KEYS - _DERIVED_KEYS
        if extra:
            raise fail(f"{where}: unknown key(s) {', '.join(sorted(map(repr, extra)))}; allowed: "
                       f"{', '.join(sorted(_UNIT_KEYS | _DERIVED_KEYS))}")
        label = item.get("label")
        if not isinstance(label, str) or label not in inventory:
            raise fail(f"{where}: {label!r} is not a unit of the {inventory.name} inventory "
                       f"(for example {', '.join(inventory.labels()[:6])}, ...)")
        start, end = _times(item, where, fail)
        if previous_end is not None and start < previous_end - TIME_TOLERANCE:
            raise fail(f"{where} ({label}) starts at {start:g} s, before unit {n - 1} ends "
                       f"({previous_end:g} s); units must be in time order and not overlap")
        previous_end = end
        info = inventory.info(label)
        tone = item.get("tone")
        if tone is not None:
            if info.kind is not UnitKind.FINAL:
                raise fail(f"{where}: a tone is only allowed on a Mandarin final, not on "
                           f"{label!r} ({info.kind.value})")
            if isinstance(tone, bool) or not isinstance(tone, int) or not 1 <= tone <= 5:
                raise fail(f"{where}: \"tone\" must be 1–5 (5 = neutral), found {tone!r}")
        word = item.get("word")
        if word is not None and (isinstance(word, bool) or not isinstance(word, int)
                                 or not 0 <= word < len(words)):
            raise fail(f"{where}: \"word\" must be an index into \"words\" (0–{len(words) - 1}), "
                       f"found {word!r}" if words else
                       f"{where}: \"word\" is {word!r} but the file has no \"words\"")
        units.append(TimedUnit(label, info.kind, info.viseme, start, end, tone, word))
    utterance = Utterance(inventory.code, tuple(units), tuple(words), source)
    _check_derived(utterance, raw_units, fail)
    return utterance


def _check_derived(utterance: Utterance, raw_units: list, fail) -> None:
    """The derived unit keys (``kind``, ``viseme``, ``viseme_name``, ``context``), where given,
    must say what the labels say."""
    if not any(_DERIVED_KEYS & set(item) for item in raw_units):
        return
    derived = utterance.to_dict(details=True)["units"]
    for n, (item, got) in enumerate(zip(raw_units, derived, strict=True)):
        for key in sorted(_DERIVED_KEYS & set(item)):
            if item[key] != got[key]:
                raise fail(f"unit {n} ({got['label']}): \"{key}\" is {item[key]!r} but the "
                           f"labels give {got[key]!r}; these keys are derived from the labels: "
                           "correct them or leave them out")


def _times(item: dict, where: str, fail) -> tuple[float, float]:
    values = []
    for key in ("start", "end"):
        value = item.get(key)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not number or not math.isfinite(value):
            raise fail(f"{where}: \"{key}\" must be a number of seconds, found {value!r}")
        values.append(float(value))
    start, end = values
    if start < 0:
        raise fail(f"{where}: negative start time {start:g} s")
    if end < start:
        raise fail(f"{where}: ends ({end:g} s) before it starts ({start:g} s)")
    return start, end


__all__ = ["FORMAT_NAME", "VERSION", "JsonFormat", "utterance_from_dict"]
