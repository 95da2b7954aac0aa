"""The aligner's transcript input, and units retimed into an alignment (DESIGN.md §3, §8).

:func:`read_transcript` takes a text file or the text itself (the rule is in its docstring).
The units themselves come from the front end (:func:`unitsel.speech.espeak.target_units`, and
espeak-ng's timed speech); :func:`retime` gives a template's units and words new boundaries,
:func:`tidy_bounds` makes boundaries an alignment's (sorted, tiling the audio, every unit at
least :data:`MIN_UNIT_SECONDS`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from unitsel.errors import TextError
from unitsel.speech import enforce_min_durations
from unitsel.text.utterance import TimedUnit, Utterance, Word

LetterNames = Mapping[str, Sequence[str]]
"""English pronunciations of one-letter words (e.g.
:data:`unitsel.text.english.GRID_LETTER_NAMES`)."""

#: Shortest unit of an alignment (s).
MIN_UNIT_SECONDS = 0.010

_PATHLIKE_SUFFIXES = frozenset({".txt", ".text", ".lab", ".trn", ".transcript", ".md"})


def read_transcript(transcript: str | Path) -> tuple[str, str | None]:
    """The transcript's text and the file it came from (None when ``transcript`` is the text).

    A :class:`~pathlib.Path`, or a string naming an existing file, is read (UTF-8, or UTF-16
    with a byte-order mark); a string without spaces that has a path separator or a
    ``.txt``-like suffix must name a file; any other string is the text itself.

    Raises
    ------
    TextError
        For a missing, unreadable or empty transcript file.
    """
    if isinstance(transcript, Path):
        path = transcript
    else:
        text = str(transcript)
        short = len(text) < 4096 and "\n" not in text
        looks_like_path = short and not any(c.isspace() for c in text) and (
            "/" in text or "\\" in text or Path(text).suffix.lower() in _PATHLIKE_SUFFIXES)
        try:
            exists = short and bool(text.strip()) and Path(text).is_file()
        except (OSError, ValueError):
            exists = False
        if not (exists or looks_like_path):
            return text, None
        path = Path(text)
    if not path.is_file():
        raise TextError(f"{path}: no such transcript file; give the file's path, or the "
                        "transcript's text itself")
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise TextError(f"{path}: cannot read the transcript ({error.strerror or error})"
                        ) from None
    try:
        utf16 = raw.startswith((b"\xff\xfe", b"\xfe\xff"))
        text = raw.decode("utf-16") if utf16 else raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise TextError(f"{path}: the transcript is not UTF-8 (or UTF-16) text; save it as "
                        "UTF-8") from None
    if not text.strip():
        raise TextError(f"{path}: the transcript file is empty")
    return text, str(path)


def retime(template: Utterance, bounds: np.ndarray, source: str | None) -> Utterance:
    """``template``'s units and words with unit k spanning ``bounds[k]..bounds[k + 1]``.

    Parameters
    ----------
    template : Utterance
        The units and words (their times are replaced).
    bounds : ndarray, shape (len(template.units) + 1,)
        Unit boundaries in seconds.
    source : str or None
        The new utterance's ``source``.

    Returns
    -------
    Utterance
        Each word from the start of its first unit to the end of its last.
    """
    units = tuple(TimedUnit(u.label, u.kind, u.viseme, float(a), float(b), u.tone, u.word)
                  for u, a, b in zip(template.units, bounds[:-1], bounds[1:], strict=True))
    words = []
    for w, word in enumerate(template.words):
        mine = [u for u in units if u.word == w]
        start, end = (mine[0].start, mine[-1].end) if mine else (0.0, 0.0)
        words.append(Word(word.text, start, end, word.pronunciation))
    return Utterance(template.language, units, tuple(words), source)


def tidy_bounds(bounds: np.ndarray, total: float) -> np.ndarray:
    """Boundaries made an alignment's: rounded to the microsecond, sorted into ``[0, total]``,
    the first 0 and the last ``total``, every unit at least :data:`MIN_UNIT_SECONDS`.

    Parameters
    ----------
    bounds : array_like, shape (n_units + 1,)
        Seconds.
    total : float
        The audio's length (s).

    Returns
    -------
    ndarray, shape (n_units + 1,)
    """
    bounds = np.clip(np.maximum.accumulate(np.round(np.asarray(bounds, float), 6)), 0.0, total)
    bounds[0], bounds[-1] = 0.0, total
    return enforce_min_durations(bounds, MIN_UNIT_SECONDS)


__all__ = ["MIN_UNIT_SECONDS", "LetterNames", "read_transcript", "retime", "tidy_bounds"]
