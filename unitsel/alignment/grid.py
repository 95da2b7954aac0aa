"""GRID ``.align`` files: word-level alignments in 1/25000 s (DESIGN.md §3).

Each line is ``START END WORD`` with integer times in units of 1/25000 s (so frame index =
time / 1000 at 25 fps) and ``sil`` or ``sp`` for silence::

    0 17750 sil
    17750 22500 bin
    22500 27000 blue

Reading: each word becomes its phones (:func:`unitsel.text.english.pronounce`, with GRID's
letter names: its letter words are spoken as letter names, "z" as "zed"), and the word's interval
is divided among its phones in proportion to their mean durations
(:meth:`unitsel.text.durations.DurationModel.split`), so the first phone starts and the last phone
ends exactly at the file's word times. Silence intervals become ``sil`` units; adjacent silences
(``sil`` then ``sp``) merge into one, and a gap between intervals (or before the first) is
silence too. Writing goes the other way at word level: one line per word of
``Utterance.words`` and a ``sil`` line for every gap, so a file read and written again gives the
same words at the same times (an ``sp`` comes back as ``sil``).
"""

from __future__ import annotations

from pathlib import Path

from unitsel.alignment.base import AlignmentFormat
from unitsel.errors import AlignmentError, PronunciationError
from unitsel.text.durations import DurationModel
from unitsel.text.english import GRID_LETTER_NAMES, pronounce
from unitsel.text.inventory import SIL, Language, get_language
from unitsel.text.phone_labels import is_silence
from unitsel.text.utterance import TimedUnit, Utterance, Word

#: Time units per second in GRID alignments.
TICKS_PER_SECOND = 25000


class GridAlignFormat(AlignmentFormat):
    """The GRID corpus's word alignments (``.align``).

    Parameters
    ----------
    duration_model : DurationModel, optional
        Splits each word's interval among its phones; the English defaults if not given (a
        corpus's fitted model gives better phone boundaries).
    """

    name = "grid"
    suffixes = (".align",)
    language = "en"

    def __init__(self, duration_model: DurationModel | None = None):
        self.duration_model = duration_model

    def read(self, path: Path, language: str) -> Utterance:
        """Read a GRID ``.align`` file into an English :class:`Utterance`.

        Raises
        ------
        AlignmentError
            For a language other than ``"en"``, an unreadable or empty file, or a bad line
            (the message names the file and the line number), and for words with no
            pronunciation (all of them, with their lines).
        """
        path = Path(path)
        if language != "en":
            raise AlignmentError(
                f"GRID alignments are English: read them with language 'en', not {language!r}",
                path=str(path),
            )
        intervals = _parse(path)
        model = self.duration_model or DurationModel("en")
        inventory = get_language("en")

        unknown: list[str] = []
        pronunciations: list[list[str] | None] = []
        for line_no, _, _, label in intervals:
            if is_silence(label):
                pronunciations.append(None)
                continue
            try:
                pronunciations.append(pronounce(label, GRID_LETTER_NAMES))
            except PronunciationError:
                unknown.append(f"{label!r} (line {line_no})")
                pronunciations.append(None)
        if unknown:
            raise AlignmentError(
                f"no English pronunciation for {', '.join(unknown)}: check the spelling of the "
                "words in the file",
                path=str(path),
            )

        units: list[TimedUnit] = []
        words: list[Word] = []
        cursor = 0
        for (_, start, end, label), phones in zip(intervals, pronunciations, strict=True):
            if start > cursor:  # a gap is silence
                _add_silence(units, inventory, cursor, start)
            if phones is None:
                _add_silence(units, inventory, start, end)
            else:
                t0, t1 = start / TICKS_PER_SECOND, end / TICKS_PER_SECOND
                index = len(words)
                words.append(Word(label, t0, t1, " ".join(phones)))
                for phone, (a, b) in zip(phones, model.split(phones, t0, t1), strict=True):
                    units.append(Utterance.make_unit(inventory, phone, a, b, word=index))
            cursor = end
        return Utterance("en", tuple(units), tuple(words), source=str(path))

    def write(self, utterance: Utterance, path: Path) -> None:
        """Write the words of ``utterance`` as a GRID ``.align`` file, with ``sil`` lines for
        the gaps between them (and before/after them, to the utterance's first/last unit).

        Raises
        ------
        AlignmentError
            When the utterance is not English, has no words, or has words that are empty,
            contain spaces, have no duration or overlap.
        """
        path = Path(path)
        if utterance.language != "en":
            raise AlignmentError(
                f"GRID alignments are English; this utterance is {utterance.language!r}",
                path=str(path),
            )
        if not utterance.words:
            raise AlignmentError(
                "the utterance has no word times, and a GRID .align file is word level; write "
                "it in a phone-level format (TextGrid, HTK .lab or JSON) instead",
                path=str(path),
            )
        lines: list[str] = []
        first = min(utterance.start, utterance.words[0].start) if utterance.units else 0.0
        cursor = max(0, _ticks(first))
        for n, word in enumerate(utterance.words, start=1):
            start, end = _ticks(word.start), _ticks(word.end)
            if not word.text or any(ch.isspace() for ch in word.text):
                raise AlignmentError(
                    f"word {n} ({word.text!r}) must be one non-empty token without spaces to "
                    "be written as a GRID line",
                    path=str(path),
                )
            if end <= start:
                raise AlignmentError(
                    f"word {n} ({word.text!r}) has no duration ({word.start:.3f}–"
                    f"{word.end:.3f} s)",
                    path=str(path),
                )
            if start < cursor:
                raise AlignmentError(
                    f"word {n} ({word.text!r}) starts at {word.start:.3f} s, before the previous "
                    "interval ends; words must be in order and not overlap",
                    path=str(path),
                )
            if start > cursor:
                lines.append(f"{cursor} {start} {SIL}")
            lines.append(f"{start} {end} {word.text}")
            cursor = end
        last = _ticks(utterance.end)
        if last > cursor:
            lines.append(f"{cursor} {last} {SIL}")
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _ticks(seconds: float) -> int:
    return round(seconds * TICKS_PER_SECOND)


def _add_silence(units: list[TimedUnit], inventory: Language, start: int, end: int) -> None:
    """Append a ``sil`` unit for ``[start, end]`` ticks, merging with a preceding ``sil``."""
    if end <= start:
        return
    t0, t1 = start / TICKS_PER_SECOND, end / TICKS_PER_SECOND
    if units and units[-1].label == SIL and abs(units[-1].end - t0) < 1e-9:
        t0 = units.pop().start
    units.append(Utterance.make_unit(inventory, SIL, t0, t1))


def _parse(path: Path) -> list[tuple[int, int, int, str]]:
    """``(line number, start, end, label)`` of every interval, checked for shape and order."""
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise AlignmentError(f"cannot read the file: {error.strerror or error}",
                             path=str(path)) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise AlignmentError(
            f"not a text file (byte {error.start} is not UTF-8); a GRID .align file is plain "
            "text with 'START END WORD' lines",
            path=str(path),
        ) from None

    def fail(line_no: int, message: str) -> AlignmentError:
        return AlignmentError(f"line {line_no}: {message}", path=str(path))

    intervals: list[tuple[int, int, int, str]] = []
    previous_end = 0
    for line_no, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 3:
            raise fail(line_no, f"expected three fields 'START END WORD', found {len(fields)} "
                                f"in {line.strip()!r}")
        try:
            start, end = int(fields[0]), int(fields[1])
        except ValueError:
            raise fail(line_no, f"times must be whole numbers of 1/25000 s, found "
                                f"{fields[0]!r} and {fields[1]!r}") from None
        label = fields[2]
        if start < 0 or end < 0:
            raise fail(line_no, f"negative time in {line.strip()!r}")
        if end < start:
            raise fail(line_no, f"ends ({end}) before it starts ({start})")
        if end == start and not is_silence(label):
            raise fail(line_no, f"the word {label!r} has no duration ({start} to {end})")
        if intervals and start < previous_end:
            raise fail(line_no, f"starts at {start}, before the previous interval ends "
                                f"({previous_end}); intervals must be in order and not overlap")
        intervals.append((line_no, start, end, label))
        previous_end = end
    if not intervals:
        raise AlignmentError("the file has no intervals: expected 'START END WORD' lines",
                             path=str(path))
    return intervals


__all__ = ["TICKS_PER_SECOND", "GridAlignFormat"]
