"""Alignment readers and writers: timed phone labels in, :class:`~unitsel.Utterance` out
(DESIGN.md §3, §11).

One module per format, each an :class:`~unitsel.alignment.base.AlignmentFormat`:

========  ==============  ==========================================================
name      suffix          module
========  ==============  ==========================================================
textgrid  ``.TextGrid``   :mod:`unitsel.alignment.textgrid` (Praat; MFA, charsiu)
htk       ``.lab``        :mod:`unitsel.alignment.htk` (HTK label files, 100 ns)
json      ``.json``       :mod:`unitsel.alignment.json_format` (the documented form)
grid      ``.align``      :mod:`unitsel.alignment.grid` (GRID corpus, word level)
========  ==============  ==========================================================

Phone intervals are checked and mapped to units by :mod:`unitsel.alignment.intervals`, with the
phone-set mappings of :mod:`unitsel.text.phones_zh` and :mod:`unitsel.text.phones_en`. Adding a
format is adding one module and listing an instance in :data:`FORMATS`.
"""

from __future__ import annotations

from pathlib import Path

from unitsel.alignment.base import AlignmentFormat
from unitsel.alignment.grid import GridAlignFormat
from unitsel.alignment.htk import HtkLabFormat
from unitsel.alignment.intervals import too_long
from unitsel.alignment.json_format import JsonFormat
from unitsel.alignment.textgrid import TextGridFormat, write_textgrid
from unitsel.errors import AlignmentError
from unitsel.text.inventory import LANGUAGES
from unitsel.text.phone_labels import is_silence
from unitsel.text.utterance import MAX_UTTERANCE_SECONDS, Utterance

#: Every known format, in the order used when sniffing a file's content.
FORMATS: tuple[AlignmentFormat, ...] = (TextGridFormat(), HtkLabFormat(), JsonFormat(),
                                        GridAlignFormat())

_SNIFF_BYTES = 4096
#: Suffixes of recordings, which a user may give as the alignment by mistake.
MEDIA_SUFFIXES = frozenset({".mpg", ".mpeg", ".mp4", ".m4v", ".mov", ".mkv", ".avi", ".webm",
                            ".wav", ".mp3", ".flac", ".m4a", ".ogg", ".aac"})


def format_names() -> list[str]:
    """Names of the known formats (``textgrid``, ``htk``, ``json``, ``grid``)."""
    return [f.name for f in FORMATS]


def _known() -> str:
    return ", ".join(f"{f.name} ({' '.join(f.suffixes)})" for f in FORMATS)


def get_format(name: str) -> AlignmentFormat:
    """The format called ``name`` (case-insensitive).

    Raises
    ------
    AlignmentError
        For an unknown name, listing the known formats.
    """
    for fmt in FORMATS:
        if fmt.name == name.strip().lower():
            return fmt
    raise AlignmentError(f"unknown alignment format {name!r}; known formats: {_known()}")


def _by_suffix(path: Path) -> AlignmentFormat | None:
    suffix = path.suffix.lower()
    return next((f for f in FORMATS if suffix in f.suffixes), None)


def alignment_language(path: str | Path | None) -> str | None:
    """The language an alignment file must be in, known from its suffix alone (``.align``:
    GRID, English), else None (and for no file). The commands take it as the input's language
    when none is given, before the corpus's: a GRID alignment given to a Mandarin corpus is
    refused as English input, not read as Mandarin."""
    fmt = _by_suffix(Path(path)) if path is not None else None
    return fmt.language if fmt is not None else None


def read_alignment(path: str | Path, language: str, format: str | None = None, *,
                   speaker: str | None = None, tier: str | None = None) -> Utterance:
    """Read an alignment file into an :class:`~unitsel.Utterance`.

    Parameters
    ----------
    path : str or Path
    language : {"zh", "en"}
    format : str, optional
        A name from :func:`format_names`; otherwise chosen by the file's suffix, else by its
        content.
    speaker : str, optional
        TextGrid only: the speaker of an MFA multi-speaker file (its ``SPEAKER - phones`` tier).
    tier : str, optional
        TextGrid only: the name of the phone tier.

    Raises
    ------
    AlignmentError
        For a missing or unreadable file, an unknown format or language, or a malformed
        file; the message names the file (and the known formats where that helps).
    """
    path = Path(path)
    source = str(path)
    if language not in LANGUAGES:
        raise AlignmentError(f"unknown language {language!r}: use one of "
                             f"{', '.join(LANGUAGES)}", source)
    if format is not None:
        try:
            fmt = get_format(format)
        except AlignmentError as error:
            raise AlignmentError(str(error), source) from None
    else:
        fmt = None
    if not path.exists():
        raise AlignmentError(f"no such file; check the path (alignment formats: {_known()})",
                             source)
    if path.is_dir():
        raise AlignmentError("this is a folder; give an alignment file", source)
    if fmt is None:
        fmt = _by_suffix(path)
    if fmt is None:
        try:
            with path.open("rb") as handle:
                head = handle.read(_SNIFF_BYTES)
        except OSError as error:
            raise AlignmentError(f"cannot read the file: {error.strerror or error}",
                                 source) from None
        fmt = next((f for f in FORMATS if f.sniff(path, head)), None)
    if fmt is None and path.suffix.lower() in MEDIA_SUFFIXES:
        raise AlignmentError(f"this is a recording ({path.suffix}), not an alignment: give the "
                             f"recording's alignment file instead ({_known()}; corpus-tools "
                             "align makes one)", source)
    if fmt is None:
        raise AlignmentError(f"cannot tell the alignment format from the suffix "
                             f"{path.suffix or '(none)'!r} or the content; known formats: "
                             f"{_known()}; rename the file with one of these suffixes (in "
                             "Python, or pass format=NAME)", source)
    if speaker is not None or tier is not None:
        if not isinstance(fmt, TextGridFormat):
            raise AlignmentError(f"--speaker and --tier choose tiers of a TextGrid; this is a "
                                 f"{fmt.name} file, which has one speaker and no tiers", source)
        fmt = TextGridFormat(phone_tier=tier, word_tier=fmt.word_tier, phone_set=fmt.phone_set,
                             speaker=speaker)
    try:
        utterance = fmt.read(path, language)
    except AlignmentError as error:
        raise _with_language_hint(error, fmt, path, language) from None
    if len(utterance) and utterance.end > MAX_UTTERANCE_SECONDS:  # e.g. a tier's xmax = 1e9
        last = utterance.units[-1]
        raise AlignmentError(too_long(
            f"the alignment ends at {utterance.end:g} s (its last unit {last.label!r} runs "
            f"from {last.start:g} s; for a TextGrid, check the tier's and the file's xmax)"),
            source)
    return utterance


def _with_language_hint(error: AlignmentError, fmt: AlignmentFormat, path: Path,
                        language: str) -> AlignmentError:
    """``error`` (the file cannot be read in ``language``) with the language it reads in, if
    another one does: a Mandarin TextGrid given with an English corpus says so. A format of one
    language (GRID's) says that itself."""
    if fmt.language is not None:
        return error
    for other in LANGUAGES:
        if other == language:
            continue
        try:
            fmt.read(path, other)
        except ValueError:  # AlignmentError, or a front-end error of that language
            continue
        name, here = LANGUAGES[other].name, LANGUAGES[language].name
        hinted = AlignmentError(
            f"{error}. The file reads as {name}, not {here}: give --lang {other} "
            f"(lang={other!r} in Python and in batch jobs), and for synthesis a corpus of "
            f"{name} speech")
        hinted.path, hinted.tier, hinted.interval = error.path, error.tier, error.interval
        return hinted
    return error


def write_alignment(utterance: Utterance, path: str | Path, format: str | None = None) -> None:
    """Write ``utterance`` to ``path`` in ``format`` (by name), else by the file's suffix.

    Raises
    ------
    AlignmentError
        For an unknown format or suffix, a read-only format, or an utterance the format cannot
        hold; the message names the file.
    """
    path = Path(path)
    source = str(path)
    if format is not None:
        try:
            fmt = get_format(format)
        except AlignmentError as error:
            raise AlignmentError(str(error), source) from None
    else:
        fmt = _by_suffix(path)
        if fmt is None:
            raise AlignmentError(f"cannot tell the alignment format from the suffix "
                                 f"{path.suffix or '(none)'!r}; known formats: {_known()}",
                                 source)
    try:
        fmt.write(utterance, path)
    except NotImplementedError:
        writable = ", ".join(f.name for f in FORMATS if type(f).write is not AlignmentFormat.write)
        raise AlignmentError(f"the {fmt.name} format can only be read; write one of: {writable}",
                             source) from None


__all__ = [
    "FORMATS",
    "MEDIA_SUFFIXES",
    "AlignmentFormat",
    "GridAlignFormat",
    "HtkLabFormat",
    "JsonFormat",
    "TextGridFormat",
    "alignment_language",
    "format_names",
    "get_format",
    "is_silence",
    "read_alignment",
    "write_alignment",
    "write_textgrid",
]
